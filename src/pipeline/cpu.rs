use super::MAX_FEATURE_POINTS;
use super::{FrameConfig, FrameOutput};
use crate::error::{Error, Result};
use crate::frame::Rgba8;
use crate::stages::blur::{self, BlurConfig};
use crate::stages::warp::{self, WarpConfig};
use crate::stages::{canny, edge_list, gray, histogram, hough, lane_features};

/// The CPU twin of [`super::GpuFramePipeline`]: same stages, same results.
#[derive(Clone, Debug)]
pub struct CpuFramePipeline {
    config: FrameConfig,
    kernel: BlurConfig,
}

impl CpuFramePipeline {
    pub fn new(config: FrameConfig) -> Result<Self> {
        let kernel = config.validate()?;
        Ok(Self { config, kernel })
    }

    /// Processes one frame; `warp` replaces the homography from this frame on.
    pub fn process(
        &mut self,
        index: u64,
        frame: &Rgba8,
        warp: Option<&WarpConfig>,
    ) -> Result<FrameOutput> {
        check_frame(&self.config, frame)?;
        if let Some(w) = warp {
            self.config.update_warp(w)?;
        }
        let gray = gray::cpu::gray(frame);
        let bev = warp::cpu::warp_gray(&gray, &self.config.warp)?;
        let blurred = blur::cpu::blur_with_kernel(&bev, &self.kernel);
        let mut out = FrameOutput::empty(index);
        if let Some(e) = &self.config.edges {
            let edges = canny::cpu::canny(&blurred, &e.canny)?;
            let points = edge_list::cpu::edge_points(&edges, e.roi.as_ref())?;
            out.edge_count = points.len() as u32;
            let grid = hough::HoughGrid::new(edges.width, edges.height, &e.hough)?;
            let accum = hough::cpu::accumulate(&grid, &points);
            out.lines = hough::cpu::lines(&grid, &accum, e.hough.threshold, e.hough.max_lines);
            out.histogram = histogram::cpu::column_histogram(&edges, &e.histogram)?;
        }
        if self.config.read_back_bev {
            out.bev = Some(blurred);
        }
        if self.config.warps_rgba() {
            let bev_rgba = warp::cpu::warp_rgba(frame, &self.config.warp)?;
            if let Some(features) = &self.config.lanes {
                let mask = lane_features::cpu::lane_features(&bev_rgba, features)?;
                let points = edge_list::cpu::edge_points(&mask, None)?;
                out.lane_point_count = points.len() as u32;
                if points.len() <= MAX_FEATURE_POINTS {
                    out.lane_points = points;
                }
            }
            if self.config.read_back_bev_rgba {
                out.bev_rgba = Some(bev_rgba);
            }
        }
        Ok(out)
    }
}

pub(super) fn check_frame(config: &FrameConfig, frame: &Rgba8) -> Result<()> {
    if (frame.width, frame.height) != (config.src_width, config.src_height) {
        return Err(Error::SizeMismatch {
            expected_width: config.src_width,
            expected_height: config.src_height,
            width: frame.width,
            height: frame.height,
        });
    }
    Ok(())
}

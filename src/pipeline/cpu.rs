use super::{FrameOutput, FrameSetup};
use crate::error::{Error, Result};
use crate::frame::Rgba8;
use crate::stages::blur::{self, Kernel};
use crate::stages::warp::{self, WarpSpec};
use crate::stages::{canny, edge_list, gray, histogram, hough};

/// The CPU twin of [`super::GpuFramePipeline`]: same stages, same results.
pub struct CpuFramePipeline {
    setup: FrameSetup,
    kernel: Kernel,
}

impl CpuFramePipeline {
    pub fn new(setup: FrameSetup) -> Result<Self> {
        let kernel = setup.validate()?;
        Ok(Self { setup, kernel })
    }

    /// Processes one frame; `warp` replaces the homography from this frame on.
    pub fn process(
        &mut self,
        index: u64,
        frame: &Rgba8,
        warp: Option<&WarpSpec>,
    ) -> Result<FrameOutput> {
        check_frame(&self.setup, frame)?;
        if let Some(w) = warp {
            self.setup.update_warp(w)?;
        }
        let gray = gray::cpu::gray(frame);
        let bev = warp::cpu::warp_gray(&gray, &self.setup.warp)?;
        let blurred = blur::cpu::blur_with_kernel(&bev, &self.kernel);
        let mut out = FrameOutput {
            index,
            bev: None,
            lines: Vec::new(),
            histogram: Vec::new(),
            edge_count: 0,
        };
        if let Some(e) = &self.setup.edges {
            let edges = canny::cpu::canny(&blurred, &e.canny)?;
            out.edge_count = edge_list::cpu::edge_points(&edges, None)?.len() as u32;
            out.lines = hough::cpu::hough_lines(&edges, &e.hough)?;
            out.histogram = histogram::cpu::column_histogram(&edges, &e.histogram)?;
        }
        if self.setup.read_back_bev {
            out.bev = Some(blurred);
        }
        Ok(out)
    }
}

pub(super) fn check_frame(setup: &FrameSetup, frame: &Rgba8) -> Result<()> {
    if (frame.width, frame.height) != (setup.src_width, setup.src_height) {
        return Err(Error::SizeMismatch {
            expected_width: setup.src_width,
            expected_height: setup.src_height,
            width: frame.width,
            height: frame.height,
        });
    }
    Ok(())
}

use super::MAX_FEATURE_POINTS;
use super::{FrameConfig, FrameOutput};
use crate::error::{Error, Result};
use crate::frame::{Gray8, Rgba8};
use crate::stages::bands::Threads;
use crate::stages::blur::{self, BlurConfig};
use crate::stages::warp::{self, WarpConfig};
use crate::stages::{canny, edge_list, gray, histogram, hough, lane_features};

/// The CPU twin of [`super::GpuFramePipeline`]: same stages, same results. Every per-frame
/// buffer is made once, with the pipeline, so a frame allocates only its outputs.
#[derive(Debug)]
pub struct CpuFramePipeline {
    config: FrameConfig,
    kernel: BlurConfig,
    buffers: FrameBuffers,
    /// The warp's source positions, once a frame has repeated its predecessor's warp (a fixed
    /// camera): later frames with that warp skip the position arithmetic.
    map: Option<warp::cpu::WarpMap>,
    /// When to build and drop `map` (the GPU pipeline's run map follows the same policy).
    map_policy: warp::MapPolicy,
    /// How the banded stages (gray, the warps, the blur, Canny's Sobel + NMS, the Hough vote,
    /// the lane features) spread a frame: on the calling thread (the default, for frames already side by side on
    /// the cores), or in row bands on rayon's pool, one frame at a time on every core.
    threads: Threads,
}

/// The frame's intermediate images and the stages' working memory.
#[derive(Debug)]
struct FrameBuffers {
    gray: Gray8,
    bev: Gray8,
    blurred: Gray8,
    edges: Gray8,
    bev_rgba: Rgba8,
    edge_points: Vec<u32>,
    canny: canny::cpu::CannyScratch,
    hough: hough::cpu::HoughScratch,
    features: lane_features::cpu::LaneFeatureScratch,
}

impl FrameBuffers {
    fn new(config: &FrameConfig) -> Result<Self> {
        let (w, h) = (config.warp.out_width, config.warp.out_height);
        Ok(Self {
            gray: Gray8::new(config.src_width, config.src_height)?,
            bev: Gray8::new(w, h)?,
            blurred: Gray8::new(w, h)?,
            edges: Gray8::new(w, h)?,
            bev_rgba: Rgba8::new(w, h)?,
            edge_points: Vec::new(),
            canny: Default::default(),
            hough: Default::default(),
            features: Default::default(),
        })
    }
}

impl Clone for CpuFramePipeline {
    /// A pipeline with the same configuration and its own buffers (no warp map yet).
    fn clone(&self) -> Self {
        Self {
            config: self.config.clone(),
            kernel: self.kernel.clone(),
            buffers: FrameBuffers::new(&self.config)
                .expect("the configuration was validated when the pipeline was built"),
            map: None,
            map_policy: Default::default(),
            threads: self.threads,
        }
    }
}

impl CpuFramePipeline {
    pub fn new(config: FrameConfig) -> Result<Self> {
        let kernel = config.validate()?;
        let buffers = FrameBuffers::new(&config)?;
        Ok(Self {
            config,
            kernel,
            buffers,
            map: None,
            map_policy: Default::default(),
            threads: Threads::One,
        })
    }

    /// The same pipeline with its banded stages on `threads` ([`Threads::Pool`]: one frame at a
    /// time in row bands on every core, for the lowest latency a frame; the bytes are those of
    /// one thread). The edge list and the histogram stay on the calling thread. Frames side by
    /// side on the cores (`drive_threads::CpuFrameWindow`, `run --threads`) keep
    /// [`Threads::One`].
    pub fn with_threads(mut self, threads: Threads) -> Self {
        self.threads = threads;
        self
    }

    /// How the banded stages spread a frame.
    pub fn threads(&self) -> Threads {
        self.threads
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
        // On the pool, the whole frame runs on one of its threads: each banded stage then takes
        // bands on the caller too, rather than handing every stage over and sleeping (about
        // 0.1 ms a stage: `Threads::Pool`).
        let threads = self.threads;
        threads.run_caller(|| self.process_on(index, frame, threads))
    }

    fn process_on(&mut self, index: u64, frame: &Rgba8, threads: Threads) -> Result<FrameOutput> {
        let b = &mut self.buffers;
        gray::cpu::gray_into(frame, &mut b.gray, threads)?;
        let uniform = self.config.warp.uniform(frame.width, frame.height, false)?;
        let plan = self.map_policy.plan(uniform);
        if plan.build {
            self.map = Some(warp::cpu::WarpMap::new(&uniform));
        } else if !plan.by_map {
            self.map = None;
        }
        // One position pass (or none, with the map) for both bird's-eye frames.
        match (&self.map, self.config.warps_rgba()) {
            (Some(map), true) => warp::cpu::warp_gray_and_rgba_mapped_into(
                &b.gray,
                frame,
                map,
                &mut b.bev,
                &mut b.bev_rgba,
                threads,
            )?,
            (Some(map), false) => {
                warp::cpu::warp_gray_mapped_into(&b.gray, map, &mut b.bev, threads)?
            }
            (None, true) => warp::cpu::warp_gray_and_rgba_into(
                &b.gray,
                frame,
                &uniform,
                &mut b.bev,
                &mut b.bev_rgba,
                threads,
            )?,
            (None, false) => warp::cpu::warp_gray_into(&b.gray, &uniform, &mut b.bev, threads)?,
        }
        blur::cpu::blur_into(&b.bev, &self.kernel, &mut b.blurred, threads)?;
        let mut out = FrameOutput::empty(index);
        if let Some(e) = &self.config.edges {
            canny::cpu::canny_into(&b.blurred, &e.canny, &mut b.edges, &mut b.canny, threads)?;
            edge_list::cpu::edge_points_into(&b.edges, e.roi.as_ref(), &mut b.edge_points)?;
            out.edge_count = b.edge_points.len() as u32;
            let grid = hough::HoughGrid::new(b.edges.width, b.edges.height, &e.hough)?;
            let accum = hough::cpu::accumulate_with(&grid, &b.edge_points, &mut b.hough, threads);
            out.lines = hough::cpu::lines(&grid, accum, e.hough.threshold, e.hough.max_lines);
            out.histogram = histogram::cpu::column_histogram(&b.edges, &e.histogram)?;
        }
        if self.config.read_back_bev {
            out.bev = Some(b.blurred.clone());
        }
        if let Some(features) = &self.config.lanes {
            let mut points = Vec::new();
            lane_features::cpu::lane_feature_points_in_bands_into(
                &b.bev_rgba,
                features,
                &mut points,
                &mut b.features,
                threads,
            )?;
            out.lane_point_count = points.len() as u32;
            if points.len() <= MAX_FEATURE_POINTS {
                out.lane_points = points;
            }
        }
        if self.config.read_back_bev_rgba {
            out.bev_rgba = Some(b.bev_rgba.clone());
        }
        Ok(out)
    }
}

pub(super) fn check_frame(config: &FrameConfig, frame: &Rgba8) -> Result<()> {
    frame.check()?;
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

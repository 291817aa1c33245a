//! Orchestration: the per-frame pipeline and the one-shot operations, on either backend.
//!
//! A frame goes RGBA -> gray -> (undistort +) bird's-eye warp -> blur, then optionally
//! Canny -> edge list -> Hough peaks and the column histogram of the edges (see
//! `docs/architecture.md` for one frame's timeline). [`FramePipeline`] is the entry point: built
//! from a [`Backend`], it runs [`GpuFramePipeline`] (every pipeline and buffer created once,
//! frames resident on the device, several in flight, one wait per frame) or its twin
//! [`CpuFramePipeline`] (the same stages on the host, the same results). The one-shot
//! operations (`gray`, `blur`, `warp`, `edges`, `lines`) are methods of [`Backend`] in `ops`.

mod backend;
pub mod cpu;
pub mod drive;
pub mod drive_threads;
pub mod drive_video;
pub mod edges;
pub mod fallback;
pub mod gpu;
pub mod gpu_queues;
pub mod job;
mod ops;
pub mod view;

pub use backend::{Backend, BackendChoice};
pub use cpu::CpuFramePipeline;
pub use gpu::{DeviceTimes, GpuFramePipeline, GpuPipelineStats, DEVICE_STAGES};
pub use ops::LinesConfig;

use crate::error::Result;
use crate::frame::{check_size, Gray8, Rgba8};
use crate::stages::blur::BlurConfig;
use crate::stages::canny::CannyConfig;
use crate::stages::edge_list::Roi;
use crate::stages::histogram::HistogramConfig;
use crate::stages::hough::{HoughConfig, HoughLine};
use crate::stages::lane_features::LaneFeatureConfig;

pub use crate::lanes::MAX_FEATURE_POINTS;
use crate::stages::warp::WarpConfig;

/// The edges-and-lines stages run on the blurred bird's-eye frame.
#[derive(Clone, Debug)]
pub struct EdgeConfig {
    pub canny: CannyConfig,
    pub hough: HoughConfig,
    pub histogram: HistogramConfig,
    /// Only edges inside it are listed, voted and counted.
    pub roi: Option<Roi>,
}

impl EdgeConfig {
    /// Canny(50, 150), Hough (1 px, 1 degree, 100 votes, the 64 strongest lines) and the
    /// histogram of the lower half: the lane search's usual start.
    pub fn lanes(bev_height: u32) -> Self {
        Self {
            canny: CannyConfig::default(),
            hough: HoughConfig {
                max_lines: 64,
                ..HoughConfig::default()
            },
            histogram: HistogramConfig::lower_half(bev_height),
            roi: None,
        }
    }
}

/// What every frame of a batch goes through.
#[derive(Clone, Debug)]
pub struct FrameConfig {
    /// Input frame size: every frame of a batch must have it.
    pub src_width: u32,
    pub src_height: u32,
    /// The bird's-eye warp (and the lens to undistort with); per-frame updates may change
    /// the homography but not the output size.
    pub warp: WarpConfig,
    /// Gaussian blur of the bird's-eye frame (ksize 1: none).
    pub blur_ksize: u32,
    pub blur_sigma: f64,
    /// Read back the (blurred) bird's-eye frame of every frame.
    pub read_back_bev: bool,
    /// Edges, lines and histogram of the bird's-eye frame (small results, always read back).
    pub edges: Option<EdgeConfig>,
    /// Lane-marking features of the colour bird's-eye frame, compacted to at most
    /// [`MAX_FEATURE_POINTS`] points for the lane finder (always read back).
    pub lanes: Option<LaneFeatureConfig>,
    /// Read back the colour bird's-eye frame of every frame (for overlays).
    pub read_back_bev_rgba: bool,
}

impl FrameConfig {
    /// Takes a per-frame warp update (e.g. from the IMU): same output size, valid matrix.
    pub fn update_warp(&mut self, warp: &WarpConfig) -> Result<()> {
        if (warp.out_width, warp.out_height) != (self.warp.out_width, self.warp.out_height) {
            return Err(crate::error::Error::param(
                "warp update",
                "cannot change the output size",
            ));
        }
        warp.uniform(self.src_width, self.src_height, false)?;
        self.warp = warp.clone();
        Ok(())
    }

    pub fn validate(&self) -> Result<BlurConfig> {
        check_size(self.src_width, self.src_height)?;
        self.warp.uniform(self.src_width, self.src_height, false)?;
        if let Some(e) = &self.edges {
            e.canny.integer_thresholds()?;
            e.histogram.check(self.warp.out_height)?;
            if let Some(roi) = &e.roi {
                roi.check(self.warp.out_width, self.warp.out_height)?;
            }
            crate::stages::hough::HoughGrid::new(
                self.warp.out_width,
                self.warp.out_height,
                &e.hough,
            )?;
        }
        if let Some(l) = &self.lanes {
            l.check()?;
        }
        BlurConfig::gaussian(self.blur_ksize, self.blur_sigma)
    }

    /// Whether the colour bird's-eye frame is warped at all.
    pub(crate) fn warps_rgba(&self) -> bool {
        self.lanes.is_some() || self.read_back_bev_rgba
    }
}

/// What comes back for one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameOutput {
    /// The caller's frame number.
    pub index: u64,
    /// The blurred bird's-eye frame, when `read_back_bev` is set.
    pub bev: Option<Gray8>,
    /// Hough lines of the bird's-eye edges, strongest first (with `edges`).
    pub lines: Vec<HoughLine>,
    /// Edge pixels per bird's-eye column over the histogram's rows (with `edges`).
    pub histogram: Vec<u32>,
    /// Edge pixels in the bird's-eye frame (with `edges`).
    pub edge_count: u32,
    /// Lane-feature pixels of the bird's-eye frame, packed `x | y << 16`, in raster order (with
    /// `lanes`); empty when there were more than [`MAX_FEATURE_POINTS`].
    pub lane_points: Vec<u32>,
    /// How many lane-feature pixels the frame had (may exceed [`MAX_FEATURE_POINTS`]).
    pub lane_point_count: u32,
    /// The colour bird's-eye frame, when `read_back_bev_rgba` is set.
    pub bev_rgba: Option<Rgba8>,
}

impl FrameOutput {
    pub(crate) fn empty(index: u64) -> Self {
        Self {
            index,
            bev: None,
            lines: Vec::new(),
            histogram: Vec::new(),
            edge_count: 0,
            lane_points: Vec::new(),
            lane_point_count: 0,
            bev_rgba: None,
        }
    }

    /// The bird's-eye columns of the histogram's strongest peak in the left and in the right
    /// half (the lane search's starting points), `None` where a half has no edge.
    pub fn lane_bases(&self) -> [Option<usize>; 2] {
        lane_bases(&self.histogram)
    }
}

/// The strongest column of each half of a column histogram (ties: the leftmost).
pub fn lane_bases(histogram: &[u32]) -> [Option<usize>; 2] {
    let strongest = |range: std::ops::Range<usize>| {
        range
            .filter(|&x| histogram[x] > 0)
            .max_by_key(|&x| (histogram[x], std::cmp::Reverse(x)))
    };
    let half = histogram.len() / 2;
    [strongest(0..half), strongest(half..histogram.len())]
}

/// The frame pipeline on the backend it was built for.
#[derive(Debug)]
#[allow(clippy::large_enum_variant)] // one per run, never in a collection
pub enum FramePipeline {
    Cpu(CpuFramePipeline),
    /// The CPU twins with frames across cores (outputs in order, the same bytes).
    CpuFrames(drive_threads::CpuFrameWindow),
    Gpu(Box<GpuFramePipeline>),
    /// Frames across several device queues on one adapter (outputs in order, the same bytes).
    GpuQueues(Box<gpu_queues::GpuQueues>),
}

impl FramePipeline {
    /// `in_flight`: frames on the device at once (the CPU path runs one at a time).
    pub fn new(backend: &Backend, config: FrameConfig, in_flight: usize) -> Result<Self> {
        Ok(match backend {
            Backend::Cpu => FramePipeline::Cpu(CpuFramePipeline::new(config)?),
            Backend::Gpu(ctx) => {
                FramePipeline::Gpu(Box::new(GpuFramePipeline::new(ctx, config, in_flight)?))
            }
        })
    }

    /// `queues` device queues on the GPU, each with `in_flight` frames in flight (one queue is
    /// [`new`](Self::new)'s pipeline; the CPU path takes no queues and runs one frame at a time).
    pub fn with_queues(
        backend: &Backend,
        config: FrameConfig,
        queues: usize,
        in_flight: usize,
    ) -> Result<Self> {
        match backend {
            Backend::Gpu(ctx) if queues != 1 => Ok(FramePipeline::GpuQueues(Box::new(
                gpu_queues::GpuQueues::new(ctx, config, queues, in_flight)?,
            ))),
            _ => Self::new(backend, config, in_flight),
        }
    }

    /// Queues frame `index` (with a new homography from this frame on, if given) and returns
    /// the outputs that are complete now, in submission order.
    pub fn submit(
        &mut self,
        index: u64,
        frame: &Rgba8,
        warp: Option<&WarpConfig>,
    ) -> Result<Vec<FrameOutput>> {
        match self {
            FramePipeline::Cpu(cpu) => Ok(vec![cpu.process(index, frame, warp)?]),
            FramePipeline::CpuFrames(cpu) => cpu.submit(index, frame, warp),
            FramePipeline::Gpu(gpu) => Ok(gpu.submit(index, frame, warp)?.into_iter().collect()),
            FramePipeline::GpuQueues(gpu) => gpu.submit(index, frame, warp),
        }
    }

    /// The outputs of every frame still in flight, in submission order.
    pub fn finish(&mut self) -> Result<Vec<FrameOutput>> {
        match self {
            FramePipeline::Cpu(_) => Ok(Vec::new()),
            FramePipeline::CpuFrames(cpu) => cpu.finish(),
            FramePipeline::Gpu(gpu) => gpu.finish(),
            FramePipeline::GpuQueues(gpu) => gpu.finish(),
        }
    }

    /// The GPU's counters (every queue's together), as of the last [`finish`](Self::finish)
    /// where there are several queues; `None` on the CPU.
    pub fn gpu_stats(&self) -> Option<gpu::GpuPipelineStats> {
        match self {
            FramePipeline::Gpu(g) => Some(g.stats()),
            FramePipeline::GpuQueues(g) => Some(g.stats()),
            FramePipeline::Cpu(_) | FramePipeline::CpuFrames(_) => None,
        }
    }

    /// The device's time of each stage pass summed over the frames (each frame's on its own
    /// queue), where the adapter has timestamps; as [`gpu_stats`](Self::gpu_stats), of the last
    /// `finish` with several queues.
    pub fn device_times(&self) -> Option<gpu::DeviceTimes> {
        match self {
            FramePipeline::Gpu(g) => g.device_times().cloned(),
            FramePipeline::GpuQueues(g) => g.device_times(),
            FramePipeline::Cpu(_) | FramePipeline::CpuFrames(_) => None,
        }
    }

    /// Bytes the GPU reads back per frame; `None` on the CPU.
    pub fn readback_bytes(&self) -> Option<u64> {
        match self {
            FramePipeline::Gpu(g) => Some(g.readback_bytes()),
            FramePipeline::GpuQueues(g) => Some(g.readback_bytes()),
            FramePipeline::Cpu(_) | FramePipeline::CpuFrames(_) => None,
        }
    }

    /// One frame, synchronously.
    pub fn process(
        &mut self,
        index: u64,
        frame: &Rgba8,
        warp: Option<&WarpConfig>,
    ) -> Result<FrameOutput> {
        match self {
            FramePipeline::Cpu(cpu) => cpu.process(index, frame, warp),
            FramePipeline::CpuFrames(cpu) => cpu.process(index, frame, warp),
            FramePipeline::Gpu(gpu) => gpu.process(index, frame, warp),
            FramePipeline::GpuQueues(gpu) => gpu.process(index, frame, warp),
        }
    }
}

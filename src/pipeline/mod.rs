//! The per-frame pipeline: RGBA frame -> gray -> (undistort +) bird's-eye warp -> blur, then
//! optionally Canny -> edge list -> Hough peaks and the column histogram of the edges.
//!
//! [`GpuFramePipeline`] builds every pipeline and buffer once, keeps each frame on the device
//! from stage to stage, writes only the per-frame uniforms (the warp's homography, e.g. from the
//! IMU), keeps several frames in flight, and reads back a full image only when asked.
//! [`CpuFramePipeline`] is its twin: the same stages on the host, the same results.

pub mod cpu;
pub mod gpu;

pub use cpu::CpuFramePipeline;
pub use gpu::GpuFramePipeline;

use crate::error::Result;
use crate::frame::{check_size, Gray8};
use crate::stages::blur::Kernel;
use crate::stages::canny::CannyParams;
use crate::stages::histogram::HistogramParams;
use crate::stages::hough::{HoughLine, HoughParams};
use crate::stages::warp::WarpSpec;

/// The edges-and-lines stages run on the blurred bird's-eye frame.
#[derive(Clone, Debug)]
pub struct EdgeSetup {
    pub canny: CannyParams,
    pub hough: HoughParams,
    pub histogram: HistogramParams,
}

impl EdgeSetup {
    /// Canny(50, 150), Hough (1 px, 1 degree, 100 votes, the 64 strongest lines) and the
    /// histogram of the lower half: the lane search's usual start.
    pub fn lanes(bev_height: u32) -> Self {
        Self {
            canny: CannyParams::default(),
            hough: HoughParams {
                max_lines: 64,
                ..HoughParams::default()
            },
            histogram: HistogramParams::lower_half(bev_height),
        }
    }
}

/// What every frame of a batch goes through.
#[derive(Clone, Debug)]
pub struct FrameSetup {
    /// Input frame size: every frame of a batch must have it.
    pub src_width: u32,
    pub src_height: u32,
    /// The bird's-eye warp (and the lens to undistort with); per-frame updates may change
    /// the homography but not the output size.
    pub warp: WarpSpec,
    /// Gaussian blur of the bird's-eye frame (ksize 1 disables it).
    pub blur_ksize: u32,
    pub blur_sigma: f64,
    /// Read back the (blurred) bird's-eye frame of every frame.
    pub read_back_bev: bool,
    /// Edges, lines and histogram of the bird's-eye frame (small results, always read back).
    pub edges: Option<EdgeSetup>,
}

impl FrameSetup {
    /// Takes a per-frame warp update (e.g. from the IMU): same output size, valid matrix.
    pub fn update_warp(&mut self, warp: &WarpSpec) -> Result<()> {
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

    pub fn validate(&self) -> Result<Kernel> {
        check_size(self.src_width, self.src_height)?;
        self.warp.uniform(self.src_width, self.src_height, false)?;
        if let Some(e) = &self.edges {
            e.canny.integer_thresholds()?;
            e.histogram.check(self.warp.out_height)?;
            crate::stages::hough::HoughGrid::new(
                self.warp.out_width,
                self.warp.out_height,
                &e.hough,
            )?;
        }
        Kernel::gaussian(self.blur_ksize, self.blur_sigma)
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
}

//! The per-frame pipeline: RGBA frame -> gray -> (undistort +) bird's-eye warp -> blur.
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
use crate::stages::warp::WarpSpec;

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
}

impl FrameSetup {
    pub fn validate(&self) -> Result<Kernel> {
        check_size(self.src_width, self.src_height)?;
        self.warp.uniform(self.src_width, self.src_height, false)?;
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
}

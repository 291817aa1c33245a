use super::{FrameOutput, FrameSetup};
use crate::error::{Error, Result};
use crate::frame::Rgba8;
use crate::stages::blur::{self, Kernel};
use crate::stages::gray;
use crate::stages::warp::{self, WarpSpec};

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
            if (w.out_width, w.out_height)
                != (self.setup.warp.out_width, self.setup.warp.out_height)
            {
                return Err(Error::param("warp update", "cannot change the output size"));
            }
            w.uniform(frame.width, frame.height, false)?;
            self.setup.warp = w.clone();
        }
        let gray = gray::cpu::gray(frame);
        let bev = warp::cpu::warp_gray(&gray, &self.setup.warp)?;
        let blurred = blur::cpu::blur_with_kernel(&bev, &self.kernel);
        Ok(FrameOutput {
            index,
            bev: self.setup.read_back_bev.then_some(blurred),
        })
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

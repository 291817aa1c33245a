//! A [`FramePipeline`] that survives the loss of its GPU: when the device is lost mid-batch
//! (a driver reset, an unplugged eGPU, `Device::destroy`), the frames that were in flight are
//! run again on the CPU twins and every later frame goes there too. The twins give the same
//! bytes as the GPU stages, so the batch's results do not change; the switch is recorded
//! ([`DeviceSwitch`]) for the summary and the frame's record.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::frame::Rgba8;
use crate::gpu::{GpuContext, GpuError};
use crate::pipeline::{Backend, FrameConfig, FrameOutput, FramePipeline};
use crate::stages::warp::WarpConfig;

/// Where a batch left the GPU for the CPU twins, and why.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DeviceSwitch {
    /// The GPU adapter that was lost.
    pub from: String,
    /// The first frame whose output came from the CPU twins.
    pub first_cpu_frame: u64,
    /// The frames that were on the GPU when it was lost, run again on the CPU.
    pub resubmitted: Vec<u64>,
    /// The device's own words.
    pub reason: String,
}

/// A frame on the GPU, kept until its output comes back.
struct InFlight {
    index: u64,
    image: Rgba8,
    warp: Option<WarpConfig>,
}

/// [`FramePipeline`] with the fallback. `submit` and `finish` behave as the pipeline's.
pub struct FallbackPipeline {
    pipeline: FramePipeline,
    config: FrameConfig,
    /// The device while the GPU is in use; `None` on the CPU (from the start or after a loss).
    gpu: Option<GpuContext>,
    in_flight: VecDeque<InFlight>,
    switch: Option<DeviceSwitch>,
    /// The switch not yet reported with a frame (taken by [`take_switch_note`]).
    unreported: bool,
}

impl std::fmt::Debug for FallbackPipeline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FallbackPipeline")
            .field("on_gpu", &self.gpu.is_some())
            .field("in_flight", &self.in_flight.len())
            .field("switch", &self.switch)
            .finish()
    }
}

/// Whether `error` (from a pipeline on `ctx`) means the device is gone. wgpu may report the
/// first failure after a loss as a validation error or a failed read-back before its lost
/// callback runs, so the context's own state is asked too.
pub fn is_device_lost(error: &Error, ctx: &GpuContext) -> bool {
    if matches!(error, Error::Gpu(GpuError::DeviceLost { .. })) {
        return true;
    }
    // wgpu runs the lost callback from its maintenance, which a poll triggers; a poll on a
    // lost device may itself fail, which changes nothing here.
    let _ = ctx.device.poll(wgpu::PollType::Poll);
    ctx.is_lost()
}

impl FallbackPipeline {
    /// `queues` device queues with `in_flight` frames each on the GPU (see
    /// [`FramePipeline::with_queues`]).
    pub fn new(
        backend: &Backend,
        config: FrameConfig,
        queues: usize,
        in_flight: usize,
    ) -> Result<Self> {
        Ok(Self {
            pipeline: FramePipeline::with_queues(backend, config.clone(), queues, in_flight)?,
            config,
            gpu: match backend {
                Backend::Gpu(ctx) => Some(ctx.clone()),
                Backend::Cpu => None,
            },
            in_flight: VecDeque::new(),
            switch: None,
            unreported: false,
        })
    }

    /// A pipeline already on the CPU (frames across cores, say): nothing to fall back from.
    pub fn on_cpu(pipeline: FramePipeline, config: FrameConfig) -> Self {
        Self {
            pipeline,
            config,
            gpu: None,
            in_flight: VecDeque::new(),
            switch: None,
            unreported: false,
        }
    }

    /// The switch to the CPU, if the device was lost.
    pub fn switch(&self) -> Option<&DeviceSwitch> {
        self.switch.as_ref()
    }

    /// A note for the record of frame `index`, once: the first frame the CPU twins produced
    /// after the loss.
    pub fn take_switch_note(&mut self, index: u64) -> Option<String> {
        let s = self.switch.as_ref()?;
        (self.unreported && index == s.first_cpu_frame).then(|| {
            self.unreported = false;
            format!(
                "the GPU ({}) was lost ({}): this frame and every later one ran on the CPU twins (frames {:?} run again)",
                s.from, s.reason, s.resubmitted
            )
        })
    }

    /// Queues a frame; returns the outputs complete now, in submission order.
    pub fn submit(
        &mut self,
        index: u64,
        frame: &Rgba8,
        warp: Option<&WarpConfig>,
    ) -> Result<Vec<FrameOutput>> {
        let Some(ctx) = self.gpu.clone() else {
            return self.pipeline.submit(index, frame, warp);
        };
        match self.pipeline.submit(index, frame, warp) {
            Ok(outputs) => {
                self.in_flight.push_back(InFlight {
                    index,
                    image: frame.clone(),
                    warp: warp.cloned(),
                });
                self.returned(&outputs);
                Ok(outputs)
            }
            Err(e) if is_device_lost(&e, &ctx) => {
                self.in_flight.push_back(InFlight {
                    index,
                    image: frame.clone(),
                    warp: warp.cloned(),
                });
                self.switch_to_cpu(&ctx, &e)
            }
            Err(e) => Err(e),
        }
    }

    /// The outputs of every frame still in flight.
    pub fn finish(&mut self) -> Result<Vec<FrameOutput>> {
        let Some(ctx) = self.gpu.clone() else {
            return self.pipeline.finish();
        };
        match self.pipeline.finish() {
            Ok(outputs) => {
                self.returned(&outputs);
                Ok(outputs)
            }
            Err(e) if is_device_lost(&e, &ctx) => self.switch_to_cpu(&ctx, &e),
            Err(e) => Err(e),
        }
    }

    /// Forgets the frames whose outputs came back.
    fn returned(&mut self, outputs: &[FrameOutput]) {
        for out in outputs {
            if let Some(k) = self.in_flight.iter().position(|f| f.index == out.index) {
                self.in_flight.remove(k);
            }
        }
    }

    /// Replaces the GPU pipeline by the CPU twins and runs the frames that were in flight.
    fn switch_to_cpu(&mut self, ctx: &GpuContext, error: &Error) -> Result<Vec<FrameOutput>> {
        let mut cpu = FramePipeline::new(&Backend::Cpu, self.config.clone(), 1)?;
        let resubmitted: Vec<u64> = self.in_flight.iter().map(|f| f.index).collect();
        let mut outputs = Vec::with_capacity(self.in_flight.len());
        // The warp in force carries over from frame to frame, as on the GPU.
        while let Some(f) = self.in_flight.pop_front() {
            outputs.extend(cpu.submit(f.index, &f.image, f.warp.as_ref())?);
        }
        self.switch = Some(DeviceSwitch {
            from: ctx.adapter.name.clone(),
            first_cpu_frame: resubmitted.first().copied().unwrap_or_default(),
            resubmitted,
            reason: error.to_string(),
        });
        self.unreported = true;
        self.pipeline = cpu;
        self.gpu = None;
        Ok(outputs)
    }
}

//! GPU driver of the Canny stage. Intermediates (gradients, state map) stay on the device.
//! Hysteresis is recorded as a fixed run of indirect dispatches with a one-invocation control
//! kernel after each: once a dispatch changes nothing the remaining ones are empty, so a frame
//! needs no host round trip. The 12-byte [`HysteresisStatus`] says whether the loop settled;
//! the rare frame that needs more dispatches is resumed by the host ([`CannyStage::record_resume`]).

use super::CannyConfig;
use crate::error::Result;
use crate::frame::Gray8;
use crate::gpu::buffers::STORAGE_USAGE;
use crate::gpu::{
    bind_group, entry, groups, storage_buffer, uniform_buffer, GpuContext, GpuError, GpuImage,
    PixelFormat, Readback,
};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    width: u32,
    height: u32,
    stride: u32,
    low: i32,
    high: i32,
    l2: u32,
    tiles_x: u32,
    tiles_y: u32,
}

/// Hysteresis dispatches recorded per frame. Real frames settle in a few (each dispatch runs
/// every 64x64 tile to its own fixed point); dispatches after the fixed point are empty.
pub const DISPATCHES_PER_FRAME: u32 = 16;
/// Safety stop for the host-resumed loop (a fixed point is reached long before on real images).
pub const MAX_DISPATCHES: u32 = 4096;
/// Bytes of the hysteresis status a frame reads back.
pub const STATUS_BYTES: u64 = 12;

/// How the hysteresis loop of one frame ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HysteresisStatus {
    /// Dispatches that ran (empty ones after the fixed point not counted).
    pub dispatches: u32,
    /// A dispatch changed nothing: the edge map is final.
    pub settled: bool,
}

impl HysteresisStatus {
    /// Decodes the 12 bytes copied by [`CannyStage::copy_status`].
    pub fn from_bytes(bytes: &[u8]) -> Self {
        let word = |i: usize| {
            bytes
                .get(4 * i..4 * i + 4)
                .map_or(0, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        };
        Self {
            dispatches: word(1),
            settled: word(2) != 0,
        }
    }
}

#[derive(Debug)]
pub struct CannyStage {
    sobel: wgpu::ComputePipeline,
    nms: wgpu::ComputePipeline,
    hysteresis: wgpu::ComputePipeline,
    start: wgpu::ComputePipeline,
    resume: wgpu::ComputePipeline,
    control: wgpu::ComputePipeline,
    finalize: wgpu::ComputePipeline,
}

/// One source/destination pair with its device-resident intermediates.
#[derive(Debug)]
pub struct CannyBinding {
    sobel: wgpu::BindGroup,
    nms: wgpu::BindGroup,
    hysteresis: wgpu::BindGroup,
    start: wgpu::BindGroup,
    resume: wgpu::BindGroup,
    control: wgpu::BindGroup,
    finalize: wgpu::BindGroup,
    word_groups: [u32; 2],
    status: wgpu::Buffer,
    args: wgpu::Buffer,
    _buffers: [wgpu::Buffer; 3],
}

impl CannyStage {
    pub fn new(ctx: &GpuContext) -> Self {
        let module = ctx.shader("canny", super::SHADER);
        Self {
            sobel: ctx.compute_pipeline("canny sobel", &module, "sobel"),
            nms: ctx.compute_pipeline("canny nms", &module, "nms"),
            hysteresis: ctx.compute_pipeline("canny hysteresis", &module, "hysteresis"),
            start: ctx.compute_pipeline("canny hysteresis start", &module, "hysteresis_start"),
            resume: ctx.compute_pipeline("canny hysteresis resume", &module, "hysteresis_resume"),
            control: ctx.compute_pipeline(
                "canny hysteresis control",
                &module,
                "hysteresis_control",
            ),
            finalize: ctx.compute_pipeline("canny finalize", &module, "finalize"),
        }
    }

    /// Binds a gray source to a gray edge-map destination of the same size.
    pub fn bind(
        &self,
        ctx: &GpuContext,
        src: &GpuImage,
        dst: &GpuImage,
        params: &CannyConfig,
    ) -> Result<CannyBinding> {
        let (low, high) = params.integer_thresholds()?;
        if src.format != PixelFormat::Gray8 || !src.same_shape(dst) {
            return Err(crate::Error::param(
                "canny images",
                "needs a gray source and destination of the same size",
            ));
        }
        let grad_size = src.width as u64 * src.height as u64 * 4;
        ctx.check_buffer_size("canny gradients", grad_size)?;
        let state_size = GpuImage::byte_len(PixelFormat::Gray8, src.width, src.height);
        let grad = storage_buffer(ctx, "canny gradients", grad_size);
        let state = storage_buffer(ctx, "canny state", state_size);
        let status = storage_buffer(ctx, "canny hysteresis status", STATUS_BYTES);
        let args = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("canny hysteresis dispatch"),
            size: 12,
            usage: STORAGE_USAGE | wgpu::BufferUsages::INDIRECT,
            mapped_at_creation: false,
        });
        let stride = src.stride_words();
        let p = Params {
            width: src.width,
            height: src.height,
            stride,
            low,
            high,
            l2: params.l2 as u32,
            tiles_x: groups(stride, 16),
            tiles_y: groups(src.height, 64),
        };
        let uniform = uniform_buffer(ctx, "canny params", &p);
        let arm = [entry(0, &uniform), entry(5, &status), entry(6, &args)];
        Ok(CannyBinding {
            sobel: bind_group(
                ctx,
                "canny sobel",
                &self.sobel,
                &[entry(0, &uniform), entry(1, &src.buffer), entry(2, &grad)],
            ),
            nms: bind_group(
                ctx,
                "canny nms",
                &self.nms,
                &[entry(0, &uniform), entry(2, &grad), entry(3, &state)],
            ),
            hysteresis: bind_group(
                ctx,
                "canny hysteresis",
                &self.hysteresis,
                &[entry(0, &uniform), entry(3, &state), entry(5, &status)],
            ),
            start: bind_group(ctx, "canny hysteresis start", &self.start, &arm),
            resume: bind_group(ctx, "canny hysteresis resume", &self.resume, &arm),
            control: bind_group(
                ctx,
                "canny hysteresis control",
                &self.control,
                &[entry(5, &status), entry(6, &args)],
            ),
            finalize: bind_group(
                ctx,
                "canny finalize",
                &self.finalize,
                &[entry(0, &uniform), entry(3, &state), entry(4, &dst.buffer)],
            ),
            word_groups: [groups(stride, 64), groups(src.height, 4)],
            status,
            args,
            _buffers: [grad, state, uniform],
        })
    }

    /// The whole stage for one frame: Sobel, NMS and thresholds, [`DISPATCHES_PER_FRAME`]
    /// hysteresis dispatches (empty after the fixed point), the edge map.
    pub fn record(&self, pass: &mut wgpu::ComputePass<'_>, b: &CannyBinding) {
        pass.set_pipeline(&self.sobel);
        pass.set_bind_group(0, &b.sobel, &[]);
        pass.dispatch_workgroups(b.word_groups[0], b.word_groups[1], 1);
        pass.set_pipeline(&self.nms);
        pass.set_bind_group(0, &b.nms, &[]);
        pass.dispatch_workgroups(b.word_groups[0], b.word_groups[1], 1);
        self.record_hysteresis(pass, b, &self.start, &b.start);
    }

    /// More hysteresis dispatches after a frame whose status did not settle, then the edge map
    /// again (the stages after Canny must be recorded again too).
    pub fn record_resume(&self, pass: &mut wgpu::ComputePass<'_>, b: &CannyBinding) {
        self.record_hysteresis(pass, b, &self.resume, &b.resume);
    }

    fn record_hysteresis(
        &self,
        pass: &mut wgpu::ComputePass<'_>,
        b: &CannyBinding,
        arm: &wgpu::ComputePipeline,
        arm_group: &wgpu::BindGroup,
    ) {
        pass.set_pipeline(arm);
        pass.set_bind_group(0, arm_group, &[]);
        pass.dispatch_workgroups(1, 1, 1);
        for _ in 0..DISPATCHES_PER_FRAME {
            pass.set_pipeline(&self.hysteresis);
            pass.set_bind_group(0, &b.hysteresis, &[]);
            pass.dispatch_workgroups_indirect(&b.args, 0);
            pass.set_pipeline(&self.control);
            pass.set_bind_group(0, &b.control, &[]);
            pass.dispatch_workgroups(1, 1, 1);
        }
        pass.set_pipeline(&self.finalize);
        pass.set_bind_group(0, &b.finalize, &[]);
        pass.dispatch_workgroups(b.word_groups[0], b.word_groups[1], 1);
    }

    /// Copies the hysteresis status ([`STATUS_BYTES`]) into `readback` at `offset`.
    pub fn copy_status(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        b: &CannyBinding,
        readback: &Readback,
        offset: u64,
    ) {
        readback.copy(encoder, &b.status, 0, offset, STATUS_BYTES);
    }

    /// Runs the stage on its own (after whatever was submitted before it) until the edge map
    /// is final: one submission, and more only for a frame that needs over
    /// [`DISPATCHES_PER_FRAME`] dispatches.
    pub fn run(&self, ctx: &GpuContext, b: &CannyBinding) -> Result<HysteresisStatus> {
        let mut readback = Readback::new(ctx, "canny status", STATUS_BYTES);
        let mut resume = false;
        loop {
            let mut encoder = ctx.encoder("canny");
            {
                let mut pass = encoder.begin_compute_pass(&Default::default());
                if resume {
                    self.record_resume(&mut pass, b);
                } else {
                    self.record(&mut pass, b);
                }
            }
            self.copy_status(&mut encoder, b, &readback, 0);
            readback.request(ctx.queue.submit([encoder.finish()]));
            let status = readback.read(ctx, HysteresisStatus::from_bytes)?;
            if status.settled {
                return Ok(status);
            }
            if status.dispatches >= MAX_DISPATCHES {
                return Err(GpuError::HysteresisDiverged {
                    rounds: status.dispatches,
                }
                .into());
            }
            resume = true;
        }
    }
}

/// One-shot convenience: upload, Canny, download.
pub fn canny(ctx: &GpuContext, img: &Gray8, params: &CannyConfig) -> Result<Gray8> {
    let stage = CannyStage::new(ctx);
    let src = GpuImage::upload_gray(ctx, "canny src", img)?;
    let dst = GpuImage::new(ctx, "canny dst", PixelFormat::Gray8, img.width, img.height)?;
    let binding = stage.bind(ctx, &src, &dst, params)?;
    stage.run(ctx, &binding)?;
    dst.download_gray(ctx)
}

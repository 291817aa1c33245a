//! GPU driver of the Canny stage. Intermediates (gradients, state map) stay on the device;
//! hysteresis runs to its fixed point with a 4-byte change counter read back per round.

use super::CannyParams;
use crate::error::Result;
use crate::frame::Gray8;
use crate::gpu::buffers::{map_and_read, uniform_buffer, STORAGE_USAGE};
use crate::gpu::{groups, GpuContext, GpuError, GpuImage, PixelFormat};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    width: u32,
    height: u32,
    stride: u32,
    low: i32,
    high: i32,
    l2: u32,
    _pad: [u32; 2],
}

/// Hysteresis dispatches recorded per round trip; the last one of a round is the one whose
/// change count decides whether another round is needed.
pub const DISPATCHES_PER_ROUND: u32 = 4;
/// Safety stop (a fixed point is reached long before on real images).
pub const MAX_ROUNDS: u32 = 4096;

pub struct CannyStage {
    sobel: wgpu::ComputePipeline,
    nms: wgpu::ComputePipeline,
    hysteresis: wgpu::ComputePipeline,
    finalize: wgpu::ComputePipeline,
}

/// One source/destination pair with its device-resident intermediates.
pub struct CannyBinding {
    sobel: wgpu::BindGroup,
    nms: wgpu::BindGroup,
    hysteresis: wgpu::BindGroup,
    finalize: wgpu::BindGroup,
    pixel_groups: [u32; 2],
    word_groups: [u32; 2],
    tile_groups: [u32; 2],
    changed: wgpu::Buffer,
    staging: wgpu::Buffer,
    _buffers: [wgpu::Buffer; 2],
}

fn entry(binding: u32, buffer: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry {
        binding,
        resource: buffer.as_entire_binding(),
    }
}

impl CannyStage {
    pub fn new(ctx: &GpuContext) -> Self {
        let module = ctx.shader("canny", super::SHADER);
        Self {
            sobel: ctx.compute_pipeline("canny sobel", &module, "sobel"),
            nms: ctx.compute_pipeline("canny nms", &module, "nms"),
            hysteresis: ctx.compute_pipeline("canny hysteresis", &module, "hysteresis"),
            finalize: ctx.compute_pipeline("canny finalize", &module, "finalize"),
        }
    }

    /// Binds a gray source to a gray edge-map destination of the same size.
    pub fn bind(
        &self,
        ctx: &GpuContext,
        src: &GpuImage,
        dst: &GpuImage,
        params: &CannyParams,
    ) -> Result<CannyBinding> {
        let (low, high) = params.integer_thresholds()?;
        if src.format != PixelFormat::Gray8 || !src.same_shape(dst) {
            return Err(GpuError::Validation(
                "canny: needs gray source and destination of the same size".into(),
            )
            .into());
        }
        let grad_size = src.width as u64 * src.height as u64 * 4;
        ctx.check_buffer_size("canny gradients", grad_size)?;
        let state_size = GpuImage::byte_len(PixelFormat::Gray8, src.width, src.height);
        let make = |label, size| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: STORAGE_USAGE,
                mapped_at_creation: false,
            })
        };
        let grad = make("canny gradients", grad_size);
        let state = make("canny state", state_size);
        let changed = make("canny changed", 4);
        let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("canny changed readback"),
            size: 4,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let p = Params {
            width: src.width,
            height: src.height,
            stride: src.stride_words(),
            low,
            high,
            l2: params.l2 as u32,
            _pad: [0; 2],
        };
        let uniform = uniform_buffer(ctx, "canny params", &p);
        let group = |label, pipeline: &wgpu::ComputePipeline, entries: &[wgpu::BindGroupEntry]| {
            ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout: &pipeline.get_bind_group_layout(0),
                entries,
            })
        };
        Ok(CannyBinding {
            sobel: group(
                "canny sobel",
                &self.sobel,
                &[entry(0, &uniform), entry(1, &src.buffer), entry(2, &grad)],
            ),
            nms: group(
                "canny nms",
                &self.nms,
                &[entry(0, &uniform), entry(2, &grad), entry(3, &state)],
            ),
            hysteresis: group(
                "canny hysteresis",
                &self.hysteresis,
                &[entry(0, &uniform), entry(3, &state), entry(5, &changed)],
            ),
            finalize: group(
                "canny finalize",
                &self.finalize,
                &[entry(0, &uniform), entry(3, &state), entry(4, &dst.buffer)],
            ),
            pixel_groups: [groups(src.width, 64), groups(src.height, 4)],
            word_groups: [groups(p.stride, 64), groups(src.height, 4)],
            tile_groups: [groups(p.stride, 16), groups(src.height, 64)],
            changed,
            staging,
            _buffers: [grad, state],
        })
    }

    /// Sobel, NMS and thresholds: the state map before hysteresis.
    pub fn record_candidates(&self, pass: &mut wgpu::ComputePass<'_>, b: &CannyBinding) {
        pass.set_pipeline(&self.sobel);
        pass.set_bind_group(0, &b.sobel, &[]);
        pass.dispatch_workgroups(b.pixel_groups[0], b.pixel_groups[1], 1);
        pass.set_pipeline(&self.nms);
        pass.set_bind_group(0, &b.nms, &[]);
        pass.dispatch_workgroups(b.word_groups[0], b.word_groups[1], 1);
    }

    /// `n` hysteresis propagation dispatches.
    pub fn record_hysteresis(&self, pass: &mut wgpu::ComputePass<'_>, b: &CannyBinding, n: u32) {
        pass.set_pipeline(&self.hysteresis);
        pass.set_bind_group(0, &b.hysteresis, &[]);
        for _ in 0..n {
            pass.dispatch_workgroups(b.tile_groups[0], b.tile_groups[1], 1);
        }
    }

    pub fn record_finalize(&self, pass: &mut wgpu::ComputePass<'_>, b: &CannyBinding) {
        pass.set_pipeline(&self.finalize);
        pass.set_bind_group(0, &b.finalize, &[]);
        pass.dispatch_workgroups(b.word_groups[0], b.word_groups[1], 1);
    }

    /// Runs the whole stage (after whatever was submitted before it): candidates, hysteresis
    /// rounds until the last dispatch of a round changes nothing, then the edge map. Returns
    /// the number of rounds (each reads back 4 bytes).
    pub fn run(&self, ctx: &GpuContext, b: &CannyBinding) -> Result<u32> {
        ctx.run_pass("canny candidates", |pass| self.record_candidates(pass, b));
        let mut rounds = 0;
        loop {
            rounds += 1;
            let mut encoder = ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("canny hysteresis"),
                });
            {
                let mut pass = encoder.begin_compute_pass(&Default::default());
                self.record_hysteresis(&mut pass, b, DISPATCHES_PER_ROUND - 1);
            }
            encoder.clear_buffer(&b.changed, 0, None);
            {
                let mut pass = encoder.begin_compute_pass(&Default::default());
                self.record_hysteresis(&mut pass, b, 1);
            }
            encoder.copy_buffer_to_buffer(&b.changed, 0, &b.staging, 0, 4);
            ctx.queue.submit([encoder.finish()]);
            let bytes = map_and_read(ctx, &b.staging)?;
            let changes = crate::stages::words::first_u32(&bytes);
            if changes == 0 {
                break;
            }
            if rounds >= MAX_ROUNDS {
                return Err(GpuError::Validation(format!(
                    "canny hysteresis did not settle in {MAX_ROUNDS} rounds"
                ))
                .into());
            }
        }
        ctx.run_pass("canny finalize", |pass| self.record_finalize(pass, b));
        Ok(rounds)
    }
}

/// One-shot convenience: upload, Canny, download.
pub fn canny(ctx: &GpuContext, img: &Gray8, params: &CannyParams) -> Result<Gray8> {
    let stage = CannyStage::new(ctx);
    let src = GpuImage::upload_gray(ctx, "canny src", img)?;
    let dst = GpuImage::new(ctx, "canny dst", PixelFormat::Gray8, img.width, img.height)?;
    let binding = stage.bind(ctx, &src, &dst, params)?;
    stage.run(ctx, &binding)?;
    Ok(dst.download_gray(ctx)?)
}

//! GPU driver of the column histogram: `width` counts stay on the device until read.

use super::HistogramConfig;
use crate::error::Result;
use crate::frame::Gray8;
use crate::gpu::buffers::read_buffer;
use crate::gpu::{
    bind_group, entry, groups, storage_buffer, uniform_buffer, GpuContext, GpuImage, PixelFormat,
    Readback,
};
use crate::stages::words::u32s;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    width: u32,
    stride: u32,
    y0: u32,
    y1: u32,
    threshold: u32,
    _pad: [u32; 3],
}

#[derive(Debug)]
pub struct HistogramStage {
    pipeline: wgpu::ComputePipeline,
}

#[derive(Debug)]
pub struct HistogramBinding {
    bind_group: wgpu::BindGroup,
    workgroups: u32,
    pub counts: wgpu::Buffer,
    width: u32,
}

impl HistogramStage {
    pub fn new(ctx: &GpuContext) -> Self {
        let module = ctx.shader("histogram", super::SHADER);
        Self {
            pipeline: ctx.compute_pipeline("histogram", &module, "main"),
        }
    }

    pub fn bind(
        &self,
        ctx: &GpuContext,
        src: &GpuImage,
        params: &HistogramConfig,
    ) -> Result<HistogramBinding> {
        if src.format != PixelFormat::Gray8 {
            return Err(crate::Error::param("histogram image", "needs a gray image"));
        }
        params.check(src.height)?;
        let p = Params {
            width: src.width,
            stride: src.stride_words(),
            y0: params.y0,
            y1: params.y1,
            threshold: params.threshold as u32,
            _pad: [0; 3],
        };
        let uniform = uniform_buffer(ctx, "histogram params", &p);
        let counts = storage_buffer(ctx, "histogram counts", src.width as u64 * 4);
        let bind_group = bind_group(
            ctx,
            "histogram",
            &self.pipeline,
            &[entry(0, &uniform), entry(1, &src.buffer), entry(2, &counts)],
        );
        Ok(HistogramBinding {
            bind_group,
            workgroups: groups(src.width.div_ceil(4), 16),
            counts,
            width: src.width,
        })
    }

    pub fn record(&self, pass: &mut wgpu::ComputePass<'_>, binding: &HistogramBinding) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &binding.bind_group, &[]);
        pass.dispatch_workgroups(binding.workgroups, 1, 1);
    }
}

impl HistogramBinding {
    pub fn readback_bytes(&self) -> u64 {
        self.width as u64 * 4
    }

    /// Copies the counts into `readback` at `offset` (in the frame's own submission).
    pub fn copy_counts(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        readback: &Readback,
        offset: u64,
    ) {
        readback.copy(encoder, &self.counts, 0, offset, self.readback_bytes());
    }

    pub fn read(&self, ctx: &GpuContext) -> Result<Vec<u32>> {
        Ok(u32s(&read_buffer(
            ctx,
            &self.counts,
            0,
            self.readback_bytes(),
        )?))
    }
}

/// One-shot convenience: upload, count, read the `width` counts.
pub fn column_histogram(
    ctx: &GpuContext,
    img: &Gray8,
    params: &HistogramConfig,
) -> Result<Vec<u32>> {
    params.check(img.height)?;
    let stage = HistogramStage::new(ctx);
    let src = GpuImage::upload_gray(ctx, "histogram src", img)?;
    let binding = stage.bind(ctx, &src, params)?;
    ctx.run_pass("histogram", |pass| stage.record(pass, &binding));
    binding.read(ctx)
}

use super::{WarpConfig, WarpUniform};
use crate::error::Result;
use crate::frame::{Gray8, Rgba8};
use crate::gpu::{bind_group, entry, groups, uniform_buffer, GpuContext, GpuImage, PixelFormat};

/// GPU driver of the warp stage. A [`WarpBinding`] owns the uniform buffer, so each frame's
/// new homography (IMU update) is one `write_buffer` of [`WarpUniform`], not a new pipeline.
#[derive(Debug)]
pub struct WarpStage {
    gray: wgpu::ComputePipeline,
    rgba: wgpu::ComputePipeline,
}

#[derive(Debug)]
pub struct WarpBinding {
    bind_group: wgpu::BindGroup,
    uniform: wgpu::Buffer,
    format: PixelFormat,
    src_size: [u32; 2],
    dst_size: [u32; 2],
    workgroups: [u32; 2],
}

impl WarpStage {
    pub fn new(ctx: &GpuContext) -> Self {
        let module = ctx.shader("warp", super::SHADER);
        Self {
            gray: ctx.compute_pipeline("warp gray", &module, "warp_gray"),
            rgba: ctx.compute_pipeline("warp rgba", &module, "warp_rgba"),
        }
    }

    /// Binds `src` to `dst` (same format; any sizes) with an initial spec whose output size
    /// must be `dst`'s.
    pub fn bind(
        &self,
        ctx: &GpuContext,
        src: &GpuImage,
        dst: &GpuImage,
        spec: &WarpConfig,
    ) -> Result<WarpBinding> {
        if src.format != dst.format {
            return Err(crate::Error::param(
                "warp images",
                "source and destination formats differ",
            ));
        }
        let rgba = src.format == PixelFormat::Rgba8;
        let uniform_value = spec.uniform(src.width, src.height, rgba)?;
        if uniform_value.dst_width != dst.width || uniform_value.dst_height != dst.height {
            return Err(crate::Error::param(
                "warp images",
                format!(
                    "output {}x{} bound to a {}x{} buffer",
                    spec.out_width, spec.out_height, dst.width, dst.height
                ),
            ));
        }
        let uniform = uniform_buffer(ctx, "warp params", &uniform_value);
        let pipeline = if rgba { &self.rgba } else { &self.gray };
        let bind_group = bind_group(
            ctx,
            "warp",
            pipeline,
            &[
                entry(0, &uniform),
                entry(1, &src.buffer),
                entry(2, &dst.buffer),
            ],
        );
        let workgroups = if rgba {
            [groups(dst.width, 16), groups(dst.height, 16)]
        } else {
            [groups(dst.stride_words(), 64), groups(dst.height, 4)]
        };
        Ok(WarpBinding {
            bind_group,
            uniform,
            format: src.format,
            src_size: [src.width, src.height],
            dst_size: [dst.width, dst.height],
            workgroups,
        })
    }

    pub fn record(&self, pass: &mut wgpu::ComputePass<'_>, binding: &WarpBinding) {
        let pipeline = match binding.format {
            PixelFormat::Rgba8 => &self.rgba,
            PixelFormat::Gray8 => &self.gray,
        };
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, &binding.bind_group, &[]);
        pass.dispatch_workgroups(binding.workgroups[0], binding.workgroups[1], 1);
    }
}

impl WarpBinding {
    /// Replaces the homography (and lens, border) for the next frames: one uniform write.
    pub fn update(&self, ctx: &GpuContext, spec: &WarpConfig) -> Result<()> {
        if [spec.out_width, spec.out_height] != self.dst_size {
            return Err(crate::Error::param(
                "warp update",
                "a per-frame update cannot change the output size",
            ));
        }
        let value: WarpUniform = spec.uniform(
            self.src_size[0],
            self.src_size[1],
            self.format == PixelFormat::Rgba8,
        )?;
        ctx.queue
            .write_buffer(&self.uniform, 0, bytemuck::bytes_of(&value));
        Ok(())
    }
}

/// One-shot gray warp: upload, warp, download.
pub fn warp_gray(ctx: &GpuContext, img: &Gray8, spec: &WarpConfig) -> Result<Gray8> {
    spec.uniform(img.width, img.height, false)?;
    let stage = WarpStage::new(ctx);
    let src = GpuImage::upload_gray(ctx, "warp src", img)?;
    let dst = GpuImage::new(
        ctx,
        "warp dst",
        PixelFormat::Gray8,
        spec.out_width,
        spec.out_height,
    )?;
    let binding = stage.bind(ctx, &src, &dst, spec)?;
    ctx.run_pass("warp", |pass| stage.record(pass, &binding));
    dst.download_gray(ctx)
}

/// One-shot RGBA warp: upload, warp, download.
pub fn warp_rgba(ctx: &GpuContext, img: &Rgba8, spec: &WarpConfig) -> Result<Rgba8> {
    spec.uniform(img.width, img.height, true)?;
    let stage = WarpStage::new(ctx);
    let src = GpuImage::upload_rgba(ctx, "warp src", img)?;
    let dst = GpuImage::new(
        ctx,
        "warp dst",
        PixelFormat::Rgba8,
        spec.out_width,
        spec.out_height,
    )?;
    let binding = stage.bind(ctx, &src, &dst, spec)?;
    ctx.run_pass("warp", |pass| stage.record(pass, &binding));
    dst.download_rgba(ctx)
}

use super::{WarpConfig, WarpUniform};
use crate::error::Result;
use crate::frame::{Gray8, Rgba8};
use crate::gpu::{bind_group, entry, groups, uniform_buffer, GpuContext, GpuImage, PixelFormat};
use std::sync::atomic::{AtomicBool, Ordering};

/// Runs of four output pixels one invocation warps: `RUNS` in shaders/warp.wgsl.
const RUNS_PER_INVOCATION: u32 = 4;

/// GPU driver of the warp stage. A [`WarpBinding`] owns the uniform buffer, so each frame's
/// new homography (IMU update) is one `write_buffer` of [`WarpUniform`], not a new pipeline.
#[derive(Debug)]
pub struct WarpStage {
    gray: wgpu::ComputePipeline,
    rgba: wgpu::ComputePipeline,
    // The same kernels with the lens undistortion compiled in: lavapipe runs both sides of a
    // branch, so the plain warps have their own kernels without it.
    gray_lens: wgpu::ComputePipeline,
    rgba_lens: wgpu::ComputePipeline,
}

#[derive(Debug)]
pub struct WarpBinding {
    /// For the plain kernel and the lens one.
    bind_groups: [wgpu::BindGroup; 2],
    uniform: wgpu::Buffer,
    format: PixelFormat,
    /// Whether the current spec has a lens (set by `bind` and `update`; `record` picks the
    /// kernel by it).
    lens: AtomicBool,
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
            gray_lens: ctx.compute_pipeline("warp gray lens", &module, "warp_gray_lens"),
            rgba_lens: ctx.compute_pipeline("warp rgba lens", &module, "warp_rgba_lens"),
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
        // A pipeline's own layout serves that pipeline only: one bind group a kernel.
        let (plain, lens) = if rgba {
            (&self.rgba, &self.rgba_lens)
        } else {
            (&self.gray, &self.gray_lens)
        };
        let group = |pipeline| {
            bind_group(
                ctx,
                "warp",
                pipeline,
                &[
                    entry(0, &uniform),
                    entry(1, &src.buffer),
                    entry(2, &dst.buffer),
                ],
            )
        };
        let bind_groups = [group(plain), group(lens)];
        // Runs of four output pixels of a row (a gray run is one word): RUNS_PER_INVOCATION an
        // invocation, workgroups of 16 x 16 invocations (shaders/warp.wgsl).
        let workgroups = [
            groups(dst.width.div_ceil(4), 16 * RUNS_PER_INVOCATION),
            groups(dst.height, 16),
        ];
        Ok(WarpBinding {
            bind_groups,
            uniform,
            format: src.format,
            lens: AtomicBool::new(uniform_value.use_lens != 0),
            src_size: [src.width, src.height],
            dst_size: [dst.width, dst.height],
            workgroups,
        })
    }

    pub fn record(&self, pass: &mut wgpu::ComputePass<'_>, binding: &WarpBinding) {
        let lens = binding.lens.load(Ordering::Relaxed);
        let pipeline = match (binding.format, lens) {
            (PixelFormat::Rgba8, false) => &self.rgba,
            (PixelFormat::Rgba8, true) => &self.rgba_lens,
            (PixelFormat::Gray8, false) => &self.gray,
            (PixelFormat::Gray8, true) => &self.gray_lens,
        };
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, &binding.bind_groups[lens as usize], &[]);
        pass.dispatch_workgroups(binding.workgroups[0], binding.workgroups[1], 1);
    }
}

impl WarpBinding {
    /// Replaces the homography (and lens, border) for the next frames: one uniform write
    /// (frames recorded after it run the kernel that matches the new lens).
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
        self.lens.store(value.use_lens != 0, Ordering::Relaxed);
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

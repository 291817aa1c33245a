use super::BlurConfig;
use crate::error::Result;
use crate::frame::Gray8;
use crate::gpu::{
    bind_group, entry, groups, storage_buffer, uniform_buffer, GpuContext, GpuImage, PixelFormat,
};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    width: u32,
    height: u32,
    stride: u32,
    radius: u32,
    taps: [u32; 16],
}

/// GPU driver of the blur stage: kernels of radius up to 2 (the pipeline's 5x5) in one pass
/// that keeps the horizontal sums in registers; larger ones in two passes (horizontal,
/// vertical) through an intermediate buffer of exact 16-bit sums that never leaves the device.
#[derive(Debug)]
pub struct BlurStage {
    fused: wgpu::ComputePipeline,
    /// `fused` for taps that are all multiples of 16 (the 3x3 and 5x5 of OpenCV's sigma 0),
    /// its uniform holding them over 16: the vertical sums then fit 16-bit halves and run two
    /// pixels a word (shaders/blur.wgsl, `fused_factored`). The same output.
    fused_factored: wgpu::ComputePipeline,
    /// Whether the fused kernel moves two words a load and a store inside the row
    /// (shaders/blur_int64.wgsl): it binds the source and output again as pairs, 4 and 5.
    pairs: bool,
    horizontal: wgpu::ComputePipeline,
    vertical: wgpu::ComputePipeline,
}

#[derive(Debug)]
pub struct BlurBinding {
    passes: BlurPasses,
    _uniform: wgpu::Buffer,
}

#[derive(Debug)]
enum BlurPasses {
    Fused {
        factored: bool,
        group: wgpu::BindGroup,
        workgroups: [u32; 2],
    },
    Separate {
        horizontal: wgpu::BindGroup,
        vertical: wgpu::BindGroup,
        workgroups: [u32; 2],
        _sums: wgpu::Buffer,
    },
}

/// Largest radius of the one-pass kernel (its five rows of sums live in registers).
const FUSED_MAX_RADIUS: u32 = 2;
/// Rows of the tile one invocation of the one-pass kernel covers.
const FUSED_TILE: u32 = 64;
/// Words a fused tile is wide (`TILE_WORDS` in the shader).
const FUSED_WORDS: u32 = 4;
/// What every tap must be a multiple of for `fused_factored`: the taps sum to 256, so over 16
/// they sum to 16 and a vertical sum is at most 255 * 16 * 16, which fits 16 bits.
const FACTOR: u32 = 16;

impl BlurStage {
    pub fn new(ctx: &GpuContext) -> Self {
        let (module, pairs) = ctx.stage_shader("blur", super::SHADER, super::SHADER_INT64);
        Self {
            fused: ctx.compute_pipeline("blur fused", &module, "fused"),
            fused_factored: ctx.compute_pipeline("blur fused factored", &module, "fused_factored"),
            pairs,
            horizontal: ctx.compute_pipeline("blur horizontal", &module, "horizontal"),
            vertical: ctx.compute_pipeline("blur vertical", &module, "vertical"),
        }
    }

    /// Whether the fused kernel moves two words a load and a store (shaders/blur_int64.wgsl).
    pub fn loads_pairs(&self) -> bool {
        self.pairs
    }

    /// Binds a gray source to a gray destination of the same size with one kernel.
    pub fn bind(
        &self,
        ctx: &GpuContext,
        src: &GpuImage,
        dst: &GpuImage,
        kernel: &BlurConfig,
    ) -> Result<BlurBinding> {
        if src.format != PixelFormat::Gray8 || !src.same_shape(dst) {
            return Err(crate::Error::param(
                "blur images",
                "needs a gray source and destination of the same size",
            ));
        }
        let radius = kernel.radius() as u32;
        let fused = radius <= FUSED_MAX_RADIUS;
        let factored = runs_factored(kernel);
        let mut taps = [0u32; 16];
        for (tap, k) in taps.iter_mut().zip(kernel.taps()) {
            *tap = if factored { k / FACTOR } else { *k };
        }
        let params = Params {
            width: src.width,
            height: src.height,
            stride: src.stride_words(),
            radius,
            taps,
        };
        let uniform = uniform_buffer(ctx, "blur params", &params);
        let passes = if fused {
            BlurPasses::Fused {
                factored,
                group: bind_group(
                    ctx,
                    "blur fused",
                    self.fused_pipeline(factored),
                    &[
                        entry(0, &uniform),
                        entry(1, &src.buffer),
                        entry(3, &dst.buffer),
                        entry(4, &src.buffer),
                        entry(5, &dst.buffer),
                    ][..if self.pairs { 5 } else { 3 }],
                ),
                // Workgroups of 8 x 4 tiles.
                workgroups: [
                    groups(groups(params.stride, FUSED_WORDS), 8),
                    groups(groups(src.height, FUSED_TILE), 4),
                ],
            }
        } else {
            let sums_size = 2 * GpuImage::byte_len(PixelFormat::Gray8, src.width, src.height);
            ctx.check_buffer_size("blur intermediate", sums_size)?;
            let sums = storage_buffer(ctx, "blur sums", sums_size);
            BlurPasses::Separate {
                horizontal: bind_group(
                    ctx,
                    "blur horizontal",
                    &self.horizontal,
                    &[entry(0, &uniform), entry(1, &src.buffer), entry(2, &sums)],
                ),
                vertical: bind_group(
                    ctx,
                    "blur vertical",
                    &self.vertical,
                    &[entry(0, &uniform), entry(2, &sums), entry(3, &dst.buffer)],
                ),
                workgroups: [groups(params.stride, 64), groups(src.height, 4)],
                _sums: sums,
            }
        };
        Ok(BlurBinding {
            passes,
            _uniform: uniform,
        })
    }

    /// The fused kernel on the taps over 16 (`factored`) or on the taps themselves.
    fn fused_pipeline(&self, factored: bool) -> &wgpu::ComputePipeline {
        if factored {
            &self.fused_factored
        } else {
            &self.fused
        }
    }

    pub fn record(&self, pass: &mut wgpu::ComputePass<'_>, binding: &BlurBinding) {
        match &binding.passes {
            BlurPasses::Fused {
                factored,
                group,
                workgroups,
            } => {
                pass.set_pipeline(self.fused_pipeline(*factored));
                pass.set_bind_group(0, group, &[]);
                pass.dispatch_workgroups(workgroups[0], workgroups[1], 1);
            }
            BlurPasses::Separate {
                horizontal,
                vertical,
                workgroups: [gx, gy],
                ..
            } => {
                pass.set_pipeline(&self.horizontal);
                pass.set_bind_group(0, horizontal, &[]);
                pass.dispatch_workgroups(*gx, *gy, 1);
                pass.set_pipeline(&self.vertical);
                pass.set_bind_group(0, vertical, &[]);
                pass.dispatch_workgroups(*gx, *gy, 1);
            }
        }
    }
}

/// Whether [`BlurStage`] runs `kernel` by the fused kernel on taps over 16
/// (`fused_factored`: a radius of at most 2, every tap a multiple of 16); else by `fused` on
/// the taps themselves, or in two passes for a larger radius. Each gives the same output.
pub fn runs_factored(kernel: &BlurConfig) -> bool {
    kernel.radius() as u32 <= FUSED_MAX_RADIUS && kernel.taps().iter().all(|t| t % FACTOR == 0)
}

/// One-shot convenience: upload, blur, download.
pub fn gaussian_blur(ctx: &GpuContext, img: &Gray8, ksize: u32, sigma: f64) -> Result<Gray8> {
    let kernel = BlurConfig::gaussian(ksize, sigma)?;
    let stage = BlurStage::new(ctx);
    let src = GpuImage::upload_gray(ctx, "blur src", img)?;
    let dst = GpuImage::new(ctx, "blur dst", PixelFormat::Gray8, img.width, img.height)?;
    let binding = stage.bind(ctx, &src, &dst, &kernel)?;
    ctx.run_pass("blur", |pass| stage.record(pass, &binding));
    dst.download_gray(ctx)
}

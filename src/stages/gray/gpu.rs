use crate::error::Result;
use crate::gpu::{bind_group, entry, groups, uniform_buffer, GpuContext, GpuImage, PixelFormat};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    width: u32,
    height: u32,
    out_stride: u32,
    _pad: u32,
}

/// What one invocation writes (shaders/gray.wgsl): `ALIGNED_VECS` vec4s of output words for
/// widths that are whole vec4s, `WORDS` words for the others.
const ALIGNED_VECS: u32 = 16;
const WORDS: u32 = 4;

/// GPU driver of the gray stage: the pipeline is built once; a [`GrayBinding`] ties it to one
/// source/destination pair and is reused for every frame that flows through those buffers.
#[derive(Debug)]
pub struct GrayStage {
    /// Any width.
    pipeline: wgpu::ComputePipeline,
    /// Widths that are whole vec4s: the frame as one flat run.
    aligned: wgpu::ComputePipeline,
    /// Whether `aligned` moves its words as `u64` (shaders/gray_int64.wgsl, on a device with
    /// 64-bit integers): its source and output are bindings 4 and 5, not 1 and 3.
    pairs: bool,
}

#[derive(Debug)]
pub struct GrayBinding {
    bind_group: wgpu::BindGroup,
    aligned: bool,
    workgroups: [u32; 2],
}

impl GrayStage {
    pub fn new(ctx: &GpuContext) -> Self {
        let (module, pairs) = ctx.stage_shader("gray", super::SHADER, super::SHADER_INT64);
        Self {
            pipeline: ctx.compute_pipeline("gray", &module, "main"),
            aligned: ctx.compute_pipeline("gray", &module, "aligned"),
            pairs,
        }
    }

    /// Whether widths that are whole vec4s run the 64-bit-load kernel (shaders/gray_int64.wgsl).
    pub fn loads_pairs(&self) -> bool {
        self.pairs
    }

    /// Binds an RGBA source to a gray destination of the same size.
    pub fn bind(&self, ctx: &GpuContext, src: &GpuImage, dst: &GpuImage) -> Result<GrayBinding> {
        if src.format != PixelFormat::Rgba8
            || dst.format != PixelFormat::Gray8
            || src.width != dst.width
            || src.height != dst.height
        {
            return Err(crate::Error::param(
                "gray images",
                "needs an RGBA source and a gray destination of the same size",
            ));
        }
        let params = Params {
            width: src.width,
            height: src.height,
            out_stride: dst.stride_words(),
            _pad: 0,
        };
        let uniform = uniform_buffer(ctx, "gray params", &params);
        let aligned = src.width.is_multiple_of(4);
        let bind_group = bind_group(
            ctx,
            "gray",
            if aligned {
                &self.aligned
            } else {
                &self.pipeline
            },
            &[
                entry(0, &uniform),
                entry(if aligned && self.pairs { 4 } else { 1 }, &src.buffer),
                if aligned {
                    entry(if self.pairs { 5 } else { 3 }, &dst.buffer)
                } else {
                    entry(2, &dst.buffer)
                },
            ],
        );
        let workgroups = if aligned {
            let vectors = (params.out_stride * params.height).div_ceil(4);
            let total = groups(vectors, 64 * ALIGNED_VECS);
            let x = total.min(ctx.limits.max_compute_workgroups_per_dimension);
            [x, total.div_ceil(x.max(1))]
        } else {
            [
                groups(params.out_stride.div_ceil(WORDS), 16),
                groups(src.height, 16),
            ]
        };
        Ok(GrayBinding {
            bind_group,
            aligned,
            workgroups,
        })
    }

    pub fn record(&self, pass: &mut wgpu::ComputePass<'_>, binding: &GrayBinding) {
        pass.set_pipeline(if binding.aligned {
            &self.aligned
        } else {
            &self.pipeline
        });
        pass.set_bind_group(0, &binding.bind_group, &[]);
        pass.dispatch_workgroups(binding.workgroups[0], binding.workgroups[1], 1);
    }
}

/// One-shot convenience: upload, convert, download.
pub fn gray(ctx: &GpuContext, img: &crate::frame::Rgba8) -> Result<crate::frame::Gray8> {
    let stage = GrayStage::new(ctx);
    let src = GpuImage::upload_rgba(ctx, "gray src", img)?;
    let dst = GpuImage::new(ctx, "gray dst", PixelFormat::Gray8, img.width, img.height)?;
    let binding = stage.bind(ctx, &src, &dst)?;
    ctx.run_pass("gray", |pass| stage.record(pass, &binding));
    dst.download_gray(ctx)
}

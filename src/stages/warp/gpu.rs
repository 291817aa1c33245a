use super::{WarpConfig, WarpUniform};
use crate::error::Result;
use crate::frame::{Gray8, Rgba8};
use crate::gpu::{bind_group, entry, groups, uniform_buffer, GpuContext, GpuImage, PixelFormat};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;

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
    // Both views of a frame from one set of source positions and loads (`bind_both`).
    both: wgpu::ComputePipeline,
    both_lens: wgpu::ComputePipeline,
    // The gray view and the colour one's lane-marking paint (`bind_paint`).
    paint: wgpu::ComputePipeline,
    paint_lens: wgpu::ComputePipeline,
    /// The run map's kernels, compiled when a binding first takes a run map.
    mapped: OnceLock<MappedPipelines>,
}

/// The kernels of the run map (shaders/warp.wgsl): its build, and the colour warps that read it.
#[derive(Debug)]
struct MappedPipelines {
    /// Without the lens, with it.
    build: [wgpu::ComputePipeline; 2],
    both: wgpu::ComputePipeline,
    paint: wgpu::ComputePipeline,
}

/// What a [`WarpBinding`] warps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum WarpKind {
    Gray,
    Rgba,
    /// An RGBA frame to a gray and an RGBA view of one size (the gray taps the RGBA ones' luma).
    Both,
    /// An RGBA frame to a gray view and the paint channels of the RGBA one.
    Paint,
}

#[derive(Debug)]
pub struct WarpBinding {
    /// For the plain kernel and the lens one.
    bind_groups: [wgpu::BindGroup; 2],
    uniform: wgpu::Buffer,
    kind: WarpKind,
    /// Whether the current spec has a lens (set by `bind` and `update`; `record` picks the
    /// kernel by it).
    lens: AtomicBool,
    src_size: [u32; 2],
    dst_size: [u32; 2],
    workgroups: [u32; 2],
    /// The buffers at their bindings, for the run map's bind groups.
    images: Vec<(u32, wgpu::Buffer)>,
    /// With a run map attached: its build's bind groups (without the lens, with it) and the
    /// mapped kernel's.
    mapped: Option<MappedGroups>,
}

#[derive(Debug)]
struct MappedGroups {
    build: [wgpu::BindGroup; 2],
    warp: wgpu::BindGroup,
}

/// Bytes of the run map of a `width` x `height` view (shaders/warp.wgsl): three words a run of
/// four pixels.
pub fn run_map_bytes(width: u32, height: u32) -> u64 {
    3 * GpuImage::byte_len(PixelFormat::Gray8, width, height)
}

impl WarpStage {
    pub fn new(ctx: &GpuContext) -> Self {
        let module = ctx.shader("warp", super::SHADER);
        Self {
            gray: ctx.compute_pipeline("warp gray", &module, "warp_gray"),
            rgba: ctx.compute_pipeline("warp rgba", &module, "warp_rgba"),
            gray_lens: ctx.compute_pipeline("warp gray lens", &module, "warp_gray_lens"),
            rgba_lens: ctx.compute_pipeline("warp rgba lens", &module, "warp_rgba_lens"),
            both: ctx.compute_pipeline("warp gray and rgba", &module, "warp_both"),
            both_lens: ctx.compute_pipeline("warp gray and rgba lens", &module, "warp_both_lens"),
            paint: ctx.compute_pipeline("warp gray and paint", &module, "warp_paint"),
            paint_lens: ctx.compute_pipeline(
                "warp gray and paint lens",
                &module,
                "warp_paint_lens",
            ),
            mapped: OnceLock::new(),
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
        if src.format == PixelFormat::Rgba8 {
            let images = [(3, &src.buffer), (4, &dst.buffer)];
            self.bind_kind(ctx, WarpKind::Rgba, [src, dst], &images, spec)
        } else {
            let images = [(1, &src.buffer), (2, &dst.buffer)];
            self.bind_kind(ctx, WarpKind::Gray, [src, dst], &images, spec)
        }
    }

    /// Binds an RGBA frame to a gray and an RGBA view of one size: one dispatch warps both,
    /// each run's source positions and loads shared, the gray taps the luma of the RGBA ones.
    /// The views are the bytes [`Self::bind`] gives for the frame's gray image (the gray stage's
    /// output) and for the frame.
    pub fn bind_both(
        &self,
        ctx: &GpuContext,
        rgba_src: &GpuImage,
        (gray_dst, rgba_dst): (&GpuImage, &GpuImage),
        spec: &WarpConfig,
    ) -> Result<WarpBinding> {
        let formats_ok = gray_dst.format == PixelFormat::Gray8
            && rgba_src.format == PixelFormat::Rgba8
            && rgba_dst.format == PixelFormat::Rgba8;
        if !formats_ok || [gray_dst.width, gray_dst.height] != [rgba_dst.width, rgba_dst.height] {
            return Err(crate::Error::param(
                "warp images",
                "warping both views needs an RGBA source, and a gray and an RGBA destination of \
                 one size",
            ));
        }
        self.bind_kind(
            ctx,
            WarpKind::Both,
            [rgba_src, rgba_dst],
            &[
                (2, &gray_dst.buffer),
                (3, &rgba_src.buffer),
                (4, &rgba_dst.buffer),
            ],
            spec,
        )
    }

    /// Binds an RGBA frame to a gray view and to `paint`, the lane-marking paint channels of its
    /// RGBA view (shaders/paint.wgsl: for each word of the gray view, its four pixels' white
    /// word and yellow word): the gray bytes [`Self::bind_both`] gives, and what
    /// `LaneFeatureStage::bind_paint_list` reads, with three stores a run of four pixels
    /// instead of five. `paint` holds [`paint_bytes`] of the gray view.
    pub fn bind_paint(
        &self,
        ctx: &GpuContext,
        rgba_src: &GpuImage,
        gray_dst: &GpuImage,
        paint: &wgpu::Buffer,
        spec: &WarpConfig,
    ) -> Result<WarpBinding> {
        if gray_dst.format != PixelFormat::Gray8
            || rgba_src.format != PixelFormat::Rgba8
            || paint.size() < paint_bytes(gray_dst.width, gray_dst.height)
        {
            return Err(crate::Error::param(
                "warp images",
                "warping the paint needs an RGBA source, a gray destination and a paint buffer \
                 of twice its size",
            ));
        }
        self.bind_kind(
            ctx,
            WarpKind::Paint,
            [rgba_src, gray_dst],
            &[(2, &gray_dst.buffer), (3, &rgba_src.buffer), (5, paint)],
            spec,
        )
    }

    /// `[src, dst]`: the source and a destination, whose size the other shares; `images`: the
    /// buffers at their bindings in shaders/warp.wgsl.
    fn bind_kind(
        &self,
        ctx: &GpuContext,
        kind: WarpKind,
        [src, dst]: [&GpuImage; 2],
        images: &[(u32, &wgpu::Buffer)],
        spec: &WarpConfig,
    ) -> Result<WarpBinding> {
        // Gray row strides (words) unless only RGBA is warped; the RGBA blend reads the widths.
        let uniform_value = spec.uniform(src.width, src.height, kind == WarpKind::Rgba)?;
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
        let group = |lens| {
            let mut entries = vec![entry(0, &uniform)];
            entries.extend(images.iter().map(|(b, buffer)| entry(*b, buffer)));
            bind_group(ctx, "warp", self.pipeline(kind, lens), &entries)
        };
        let bind_groups = [group(false), group(true)];
        // Runs of four output pixels of a row (a gray run is one word): RUNS_PER_INVOCATION an
        // invocation, workgroups of 16 x 16 invocations (shaders/warp.wgsl).
        let workgroups = [
            groups(dst.width.div_ceil(4), 16 * RUNS_PER_INVOCATION),
            groups(dst.height, 16),
        ];
        Ok(WarpBinding {
            bind_groups,
            uniform,
            kind,
            lens: AtomicBool::new(uniform_value.use_lens != 0),
            src_size: [src.width, src.height],
            dst_size: [dst.width, dst.height],
            workgroups,
            images: images
                .iter()
                .map(|(b, buffer)| (*b, (*buffer).clone()))
                .collect(),
            mapped: None,
        })
    }

    /// Gives a colour warp (`bind_both`, `bind_paint`) a run map: `map` holds
    /// [`run_map_bytes`] of the view. [`Self::record_run_map`] fills it from the binding's
    /// current uniform; until the uniform changes, [`Self::record_mapped`] then warps by it,
    /// the same bytes as [`Self::record`] without the source positions' arithmetic. Frames
    /// recorded in order on one queue see the map their encoder's earlier passes built.
    pub fn attach_run_map(
        &self,
        ctx: &GpuContext,
        binding: &mut WarpBinding,
        map: &wgpu::Buffer,
    ) -> Result<()> {
        let [w, h] = binding.dst_size;
        if !matches!(binding.kind, WarpKind::Both | WarpKind::Paint)
            || map.size() < run_map_bytes(w, h)
        {
            return Err(crate::Error::param(
                "warp run map",
                "a run map serves the colour warps (both views, or gray and paint) and holds \
                 three words a run of the view",
            ));
        }
        let module = ctx.shader("warp", super::SHADER);
        let kernels = self.mapped.get_or_init(|| MappedPipelines {
            build: [
                ctx.compute_pipeline("warp run map", &module, "warp_run_map"),
                ctx.compute_pipeline("warp run map lens", &module, "warp_run_map_lens"),
            ],
            both: ctx.compute_pipeline("warp both by the run map", &module, "warp_both_mapped"),
            paint: ctx.compute_pipeline("warp paint by the run map", &module, "warp_paint_mapped"),
        });
        let build = |k: usize| {
            bind_group(
                ctx,
                "warp run map",
                &kernels.build[k],
                &[entry(0, &binding.uniform), entry(6, map)],
            )
        };
        let mut entries = vec![entry(0, &binding.uniform)];
        entries.extend(binding.images.iter().map(|(b, buffer)| entry(*b, buffer)));
        entries.push(entry(7, map));
        let warp = bind_group(
            ctx,
            "warp by the run map",
            kernels.warp(binding.kind),
            &entries,
        );
        binding.mapped = Some(MappedGroups {
            build: [build(0), build(1)],
            warp,
        });
        Ok(())
    }

    /// Fills the binding's run map from its current uniform (nothing without a run map).
    pub fn record_run_map(&self, pass: &mut wgpu::ComputePass<'_>, binding: &WarpBinding) {
        if let (Some(groups), Some(kernels)) = (&binding.mapped, self.mapped.get()) {
            let lens = binding.lens.load(Ordering::Relaxed) as usize;
            pass.set_pipeline(&kernels.build[lens]);
            pass.set_bind_group(0, &groups.build[lens], &[]);
            pass.dispatch_workgroups(binding.workgroups[0], binding.workgroups[1], 1);
        }
    }

    /// Warps by the binding's run map, which must hold the runs of its current uniform
    /// ([`Self::record`] without a run map).
    pub fn record_mapped(&self, pass: &mut wgpu::ComputePass<'_>, binding: &WarpBinding) {
        match (&binding.mapped, self.mapped.get()) {
            (Some(groups), Some(kernels)) => {
                pass.set_pipeline(kernels.warp(binding.kind));
                pass.set_bind_group(0, &groups.warp, &[]);
                pass.dispatch_workgroups(binding.workgroups[0], binding.workgroups[1], 1);
            }
            _ => self.record(pass, binding),
        }
    }

    fn pipeline(&self, kind: WarpKind, lens: bool) -> &wgpu::ComputePipeline {
        match (kind, lens) {
            (WarpKind::Gray, false) => &self.gray,
            (WarpKind::Gray, true) => &self.gray_lens,
            (WarpKind::Rgba, false) => &self.rgba,
            (WarpKind::Rgba, true) => &self.rgba_lens,
            (WarpKind::Both, false) => &self.both,
            (WarpKind::Both, true) => &self.both_lens,
            (WarpKind::Paint, false) => &self.paint,
            (WarpKind::Paint, true) => &self.paint_lens,
        }
    }

    pub fn record(&self, pass: &mut wgpu::ComputePass<'_>, binding: &WarpBinding) {
        let lens = binding.lens.load(Ordering::Relaxed);
        pass.set_pipeline(self.pipeline(binding.kind, lens));
        pass.set_bind_group(0, &binding.bind_groups[lens as usize], &[]);
        pass.dispatch_workgroups(binding.workgroups[0], binding.workgroups[1], 1);
    }
}

impl MappedPipelines {
    /// The mapped kernel of a colour warp.
    fn warp(&self, kind: WarpKind) -> &wgpu::ComputePipeline {
        if kind == WarpKind::Paint {
            &self.paint
        } else {
            &self.both
        }
    }
}

/// Bytes of the paint channels of a `width` x `height` view (`bind_paint`): two words for each
/// word of its gray image.
pub fn paint_bytes(width: u32, height: u32) -> u64 {
    2 * GpuImage::byte_len(PixelFormat::Gray8, width, height)
}

impl WarpBinding {
    /// Replaces the homography (and lens, border) for the next frames: one uniform write
    /// (frames recorded after it run the kernel that matches the new lens).
    /// Returns the uniform written (a run map built from it serves while it stays the same).
    pub fn update(&self, ctx: &GpuContext, spec: &WarpConfig) -> Result<WarpUniform> {
        if [spec.out_width, spec.out_height] != self.dst_size {
            return Err(crate::Error::param(
                "warp update",
                "a per-frame update cannot change the output size",
            ));
        }
        let value: WarpUniform = spec.uniform(
            self.src_size[0],
            self.src_size[1],
            self.kind == WarpKind::Rgba,
        )?;
        ctx.queue
            .write_buffer(&self.uniform, 0, bytemuck::bytes_of(&value));
        self.lens.store(value.use_lens != 0, Ordering::Relaxed);
        Ok(value)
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

/// One-shot warp of a frame's two views in one dispatch (as the frame pipeline runs them):
/// upload the frame, warp, download both. The same bytes as [`warp_gray`] of the frame's gray
/// image and [`warp_rgba`] of the frame.
pub fn warp_both(ctx: &GpuContext, rgba: &Rgba8, spec: &WarpConfig) -> Result<(Gray8, Rgba8)> {
    both_views(ctx, rgba, spec, false)
}

/// [`warp_both`] by a run map: the map built from the spec, then both views warped by it (as
/// the frame pipeline does while the camera stays fixed). The same bytes as [`warp_both`].
pub fn warp_both_by_run_map(
    ctx: &GpuContext,
    rgba: &Rgba8,
    spec: &WarpConfig,
) -> Result<(Gray8, Rgba8)> {
    both_views(ctx, rgba, spec, true)
}

fn both_views(
    ctx: &GpuContext,
    rgba: &Rgba8,
    spec: &WarpConfig,
    by_run_map: bool,
) -> Result<(Gray8, Rgba8)> {
    spec.uniform(rgba.width, rgba.height, false)?;
    let stage = WarpStage::new(ctx);
    let rgba_src = GpuImage::upload_rgba(ctx, "warp rgba src", rgba)?;
    let (w, h) = (spec.out_width, spec.out_height);
    let gray_dst = GpuImage::new(ctx, "warp gray dst", PixelFormat::Gray8, w, h)?;
    let rgba_dst = GpuImage::new(ctx, "warp rgba dst", PixelFormat::Rgba8, w, h)?;
    let mut binding = stage.bind_both(ctx, &rgba_src, (&gray_dst, &rgba_dst), spec)?;
    if by_run_map {
        let bytes = run_map_bytes(w, h);
        ctx.check_buffer_size("warp run map", bytes)?;
        let map = crate::gpu::storage_buffer(ctx, "warp run map", bytes);
        stage.attach_run_map(ctx, &mut binding, &map)?;
        ctx.run_pass("warp both by the run map", |pass| {
            stage.record_run_map(pass, &binding);
            stage.record_mapped(pass, &binding);
        });
    } else {
        ctx.run_pass("warp both", |pass| stage.record(pass, &binding));
    }
    Ok((gray_dst.download_gray(ctx)?, rgba_dst.download_rgba(ctx)?))
}

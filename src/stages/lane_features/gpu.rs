//! GPU driver of the lane-feature stage.

use super::LaneFeatureConfig;
use crate::error::Result;
use crate::frame::{Gray8, Rgba8};
use crate::gpu::{
    bind_group, entry, groups, storage_buffer, uniform_buffer, GpuContext, GpuImage, PixelFormat,
};
use crate::stages::edge_list::gpu::PointList;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    width: u32,
    height: u32,
    out_stride: u32,
    gap: u32,
    win: u32,
    white_min: u32,
    white_margin: u32,
    yellow_min: u32,
    yellow_margin: u32,
    thin: u32,
    segment: u32,
    capacity: u32,
    write_mask: u32,
}

/// Pixels of a row one workgroup covers (the shader's `MAX_SEGMENT`: its feature bits and
/// their halo fill one word per invocation).
const MAX_SEGMENT_PX: u32 = 1856;

/// GPU driver of the lane-feature stage: the pipeline is built once; a [`LaneFeatureBinding`]
/// ties it to one RGBA source, one gray destination and one configuration, and is reused for
/// every frame that flows through those buffers.
#[derive(Debug)]
pub struct LaneFeatureStage {
    pipeline: wgpu::ComputePipeline,
    /// The same features from the warp's paint channels (`bind_paint_list`).
    from_paint: wgpu::ComputePipeline,
}

#[derive(Debug)]
pub struct LaneFeatureBinding {
    bind_group: wgpu::BindGroup,
    /// Whether it reads the warp's paint channels (`from_paint`) rather than an RGBA view.
    from_paint: bool,
    workgroups: [u32; 2],
    /// The list the shader binds: the feature pixels where `listing`, else a 1-point stand-in
    /// that it never writes.
    list: PointList,
    listing: bool,
}

impl LaneFeatureBinding {
    /// The feature pixels, listed by the same dispatch ([`LaneFeatureStage::bind_listing`]).
    pub fn points(&self) -> Option<&PointList> {
        self.listing.then_some(&self.list)
    }
}

impl LaneFeatureStage {
    pub fn new(ctx: &GpuContext) -> Self {
        let module = ctx.shader("lane_features", super::SHADER);
        Self {
            pipeline: ctx.compute_pipeline("lane_features", &module, "main"),
            from_paint: ctx.compute_pipeline("lane_features from paint", &module, "from_paint"),
        }
    }

    /// Binds an RGBA bird's-eye source to a gray mask of the same size.
    pub fn bind(
        &self,
        ctx: &GpuContext,
        src: &GpuImage,
        dst: &GpuImage,
        config: &LaneFeatureConfig,
    ) -> Result<LaneFeatureBinding> {
        let stand_in = PointList::new(ctx, "lane_features no list", 1)?;
        self.bind_with(ctx, src, Some(dst), config, stand_in, false)
    }

    /// Like [`Self::bind`], and the dispatch also lists the feature pixels (the mask's non-zero
    /// pixels, as `edge_list` would) into a list that stores up to `capacity` of them.
    pub fn bind_listing(
        &self,
        ctx: &GpuContext,
        src: &GpuImage,
        dst: &GpuImage,
        config: &LaneFeatureConfig,
        capacity: u32,
    ) -> Result<LaneFeatureBinding> {
        let list = PointList::new(ctx, "lane feature points", capacity)?;
        self.bind_with(ctx, src, Some(dst), config, list, true)
    }

    /// Lists the feature pixels of an RGBA bird's-eye source as [`Self::bind_listing`] does,
    /// without writing the mask: the frame pipeline reads only the list (on lavapipe the mask's
    /// stores were 2 million of a frame's 220 million kernel instructions).
    pub fn bind_list_only(
        &self,
        ctx: &GpuContext,
        src: &GpuImage,
        config: &LaneFeatureConfig,
        capacity: u32,
    ) -> Result<LaneFeatureBinding> {
        let list = PointList::new(ctx, "lane feature points", capacity)?;
        self.bind_with(ctx, src, None, config, list, true)
    }

    /// Lists the feature pixels of a `width` x `height` bird's-eye view from its paint channels,
    /// as the warp's `bind_paint` writes them (`warp::gpu::paint_bytes`), without a mask: the
    /// frame pipeline's binding where the colour view is not read back. The same list as
    /// [`Self::bind_list_only`] of the RGBA view.
    pub fn bind_paint_list(
        &self,
        ctx: &GpuContext,
        paint: &wgpu::Buffer,
        (width, height): (u32, u32),
        config: &LaneFeatureConfig,
        capacity: u32,
    ) -> Result<LaneFeatureBinding> {
        config.check()?;
        if paint.size() < crate::stages::warp::gpu::paint_bytes(width, height) {
            return Err(crate::Error::param(
                "lane_features paint",
                "the paint buffer is smaller than two words a word of the view",
            ));
        }
        let list = PointList::new(ctx, "lane feature points", capacity)?;
        let params = self.params(width, height, config, list.capacity, false);
        let uniform = uniform_buffer(ctx, "lane_features params", &params);
        let stand_in = storage_buffer(ctx, "lane_features no mask", 4);
        let bind_group = bind_group(
            ctx,
            "lane_features from paint",
            &self.from_paint,
            &[
                entry(0, &uniform),
                entry(2, &stand_in),
                entry(3, &list.count),
                entry(4, &list.points),
                entry(5, paint),
            ],
        );
        Ok(LaneFeatureBinding {
            bind_group,
            from_paint: true,
            workgroups: [groups(width, params.segment), height],
            list,
            listing: true,
        })
    }

    fn params(
        &self,
        width: u32,
        height: u32,
        config: &LaneFeatureConfig,
        capacity: u32,
        write_mask: bool,
    ) -> Params {
        Params {
            width,
            height,
            out_stride: PixelFormat::Gray8.stride_words(width),
            gap: config.stripe_max_px,
            win: config.side_window_px,
            white_min: config.white.min as u32,
            white_margin: config.white.margin as u32,
            yellow_min: config.yellow.min as u32,
            yellow_margin: config.yellow.margin as u32,
            thin: config.thin as u32,
            // The whole row in one workgroup where it fits (no halo loaded twice), in whole
            // words of feature bits.
            segment: width.next_multiple_of(32).min(MAX_SEGMENT_PX),
            capacity,
            write_mask: write_mask as u32,
        }
    }

    /// `dst`: the mask, or none (a stand-in buffer the shader does not write).
    fn bind_with(
        &self,
        ctx: &GpuContext,
        src: &GpuImage,
        dst: Option<&GpuImage>,
        config: &LaneFeatureConfig,
        list: PointList,
        listing: bool,
    ) -> Result<LaneFeatureBinding> {
        config.check()?;
        let mask_fits = dst.is_none_or(|d| {
            d.format == PixelFormat::Gray8 && src.width == d.width && src.height == d.height
        });
        if src.format != PixelFormat::Rgba8 || !mask_fits {
            return Err(crate::Error::param(
                "lane_features images",
                "needs an RGBA source and a gray destination of the same size",
            ));
        }
        let capacity = if listing { list.capacity } else { 0 };
        let params = self.params(src.width, src.height, config, capacity, dst.is_some());
        let stand_in;
        let dst_buffer = match dst {
            Some(d) => &d.buffer,
            None => {
                stand_in = storage_buffer(ctx, "lane_features no mask", 4);
                &stand_in
            }
        };
        let uniform = uniform_buffer(ctx, "lane_features params", &params);
        let bind_group = bind_group(
            ctx,
            "lane_features",
            &self.pipeline,
            &[
                entry(0, &uniform),
                entry(1, &src.buffer),
                entry(2, dst_buffer),
                entry(3, &list.count),
                entry(4, &list.points),
            ],
        );
        Ok(LaneFeatureBinding {
            bind_group,
            from_paint: false,
            workgroups: [groups(src.width, params.segment), src.height],
            list,
            listing,
        })
    }

    pub fn record(&self, pass: &mut wgpu::ComputePass<'_>, binding: &LaneFeatureBinding) {
        pass.set_pipeline(if binding.from_paint {
            &self.from_paint
        } else {
            &self.pipeline
        });
        pass.set_bind_group(0, &binding.bind_group, &[]);
        pass.dispatch_workgroups(binding.workgroups[0], binding.workgroups[1], 1);
    }
}

/// One-shot convenience: upload, find features, download.
pub fn lane_features(ctx: &GpuContext, img: &Rgba8, config: &LaneFeatureConfig) -> Result<Gray8> {
    let stage = LaneFeatureStage::new(ctx);
    let src = GpuImage::upload_rgba(ctx, "lane_features src", img)?;
    let dst = GpuImage::new(
        ctx,
        "lane_features dst",
        PixelFormat::Gray8,
        img.width,
        img.height,
    )?;
    let binding = stage.bind(ctx, &src, &dst, config)?;
    ctx.run_pass("lane_features", |pass| stage.record(pass, &binding));
    dst.download_gray(ctx)
}

//! GPU driver of the Canny stage. Intermediates (the candidate and strong bit planes of the
//! 32x32-pixel tiles) stay on the device.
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
use crate::stages::edge_list::gpu::EdgeListBinding;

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
/// every 32x32 tile to its own fixed point); dispatches after the fixed point are empty.
pub const DISPATCHES_PER_FRAME: u32 = 16;
/// Safety stop for the host-resumed loop (a fixed point is reached long before on real images).
pub const MAX_DISPATCHES: u32 = 4096;
/// Tile side in pixels: a tile row is one word of each bit plane.
const TILE: u32 = 32;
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
    detect: wgpu::ComputePipeline,
    hysteresis: wgpu::ComputePipeline,
    start: wgpu::ComputePipeline,
    resume: wgpu::ComputePipeline,
    control: wgpu::ComputePipeline,
    finalize: wgpu::ComputePipeline,
    finalize_list: wgpu::ComputePipeline,
    /// Whether the finalize kernels store the edge map two words at a time
    /// (shaders/canny_int64.wgsl): they bind it again as pairs, binding 9.
    pairs: bool,
}

/// One source/destination pair with its device-resident intermediates.
#[derive(Debug)]
pub struct CannyBinding {
    detect: wgpu::BindGroup,
    hysteresis: wgpu::BindGroup,
    start: wgpu::BindGroup,
    resume: wgpu::BindGroup,
    control: wgpu::BindGroup,
    finalize: wgpu::BindGroup,
    /// `finalize_list`'s group, where [`CannyStage::list_edges`] gave the binding an edge list.
    finalize_list: Option<wgpu::BindGroup>,
    tile_groups: [u32; 2],
    finalize_groups: [u32; 2],
    status: wgpu::Buffer,
    args: wgpu::Buffer,
    /// The edge map's buffer (for [`CannyStage::list_edges`]).
    dst: wgpu::Buffer,
    /// The strong plane and the uniform (for [`CannyStage::list_edges`] too).
    strong: wgpu::Buffer,
    uniform: wgpu::Buffer,
    _buffers: [wgpu::Buffer; 3],
}

impl CannyStage {
    pub fn new(ctx: &GpuContext) -> Self {
        let (module, pairs) = ctx.stage_shader("canny", super::SHADER, super::SHADER_INT64);
        Self {
            detect: ctx.compute_pipeline("canny detect", &module, "detect"),
            hysteresis: ctx.compute_pipeline("canny hysteresis", &module, "hysteresis"),
            start: ctx.compute_pipeline("canny hysteresis start", &module, "hysteresis_start"),
            resume: ctx.compute_pipeline("canny hysteresis resume", &module, "hysteresis_resume"),
            control: ctx.compute_pipeline(
                "canny hysteresis control",
                &module,
                "hysteresis_control",
            ),
            finalize: ctx.compute_pipeline("canny finalize", &module, "finalize"),
            finalize_list: ctx.compute_pipeline("canny finalize list", &module, "finalize_list"),
            pairs,
        }
    }

    /// Whether the finalize kernels store the edge map two words at a time
    /// (shaders/canny_int64.wgsl).
    pub fn stores_pairs(&self) -> bool {
        self.pairs
    }

    /// Makes `binding` list its edges into `list` as it writes the edge map (the frame
    /// pipeline's edge chain): the list then holds what [`EdgeListStage::record`] over the same
    /// map would give, in its own order, and that pass is left out. `list` must be bound to
    /// this binding's destination.
    ///
    /// [`EdgeListStage::record`]: crate::stages::edge_list::gpu::EdgeListStage::record
    pub fn list_edges(&self, ctx: &GpuContext, binding: &mut CannyBinding, list: &EdgeListBinding) {
        binding.finalize_list = Some(bind_group(
            ctx,
            "canny finalize list",
            &self.finalize_list,
            &[
                entry(0, &binding.uniform),
                entry(3, &binding.strong),
                entry(4, &binding.dst),
                entry(10, &list.uniform),
                entry(11, &list.mask),
                entry(12, &list.list.count),
                entry(13, &list.list.points),
                entry(9, &binding.dst),
            ][..if self.pairs { 8 } else { 7 }],
        ));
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
        let stride = src.stride_words();
        let (tiles_x, tiles_y) = (groups(src.width, TILE), groups(src.height, TILE));
        let plane_size = tiles_x as u64 * tiles_y as u64 * TILE as u64 * 4;
        ctx.check_buffer_size("canny bit planes", plane_size)?;
        let cand = storage_buffer(ctx, "canny candidates", plane_size);
        let strong = storage_buffer(ctx, "canny strong", plane_size);
        let tiles = tiles_x as u64 * tiles_y as u64;
        let cols = storage_buffer(ctx, "canny tile columns", tiles * 8);
        // Two tile counts, then per tile: two lists, two marks, an open flag (see the shader).
        let work = storage_buffer(ctx, "canny tile lists", (2 + 5 * tiles) * 4);
        let status = storage_buffer(ctx, "canny hysteresis status", STATUS_BYTES);
        let args = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("canny hysteresis dispatch"),
            size: 12,
            usage: STORAGE_USAGE | wgpu::BufferUsages::INDIRECT,
            mapped_at_creation: false,
        });
        let tile_groups = [groups(tiles_x, 8), groups(tiles_y, 4)];
        let p = Params {
            width: src.width,
            height: src.height,
            stride,
            low,
            high,
            l2: params.l2 as u32,
            tiles_x,
            tiles_y,
        };
        let uniform = uniform_buffer(ctx, "canny params", &p);
        let arm = [
            entry(0, &uniform),
            entry(5, &status),
            entry(6, &args),
            entry(8, &work),
        ];
        Ok(CannyBinding {
            detect: bind_group(
                ctx,
                "canny detect",
                &self.detect,
                &[
                    entry(0, &uniform),
                    entry(1, &src.buffer),
                    entry(2, &cand),
                    entry(3, &strong),
                    entry(7, &cols),
                    entry(8, &work),
                ],
            ),
            hysteresis: bind_group(
                ctx,
                "canny hysteresis",
                &self.hysteresis,
                &[
                    entry(0, &uniform),
                    entry(2, &cand),
                    entry(3, &strong),
                    entry(5, &status),
                    entry(7, &cols),
                    entry(8, &work),
                ],
            ),
            start: bind_group(ctx, "canny hysteresis start", &self.start, &arm),
            resume: bind_group(ctx, "canny hysteresis resume", &self.resume, &arm[1..]),
            control: bind_group(
                ctx,
                "canny hysteresis control",
                &self.control,
                &[entry(5, &status), entry(6, &args), entry(8, &work)],
            ),
            finalize: bind_group(
                ctx,
                "canny finalize",
                &self.finalize,
                &[
                    entry(0, &uniform),
                    entry(3, &strong),
                    entry(4, &dst.buffer),
                    entry(9, &dst.buffer),
                ][..if self.pairs { 4 } else { 3 }],
            ),
            tile_groups,
            finalize_groups: [groups(tiles_x, 8), groups(src.height, 8)],
            status,
            args,
            finalize_list: None,
            dst: dst.buffer.clone(),
            strong,
            uniform,
            _buffers: [cand, cols, work],
        })
    }

    /// The whole stage for one frame: Sobel, NMS and thresholds, [`DISPATCHES_PER_FRAME`]
    /// hysteresis dispatches (empty after the fixed point), the edge map.
    pub fn record(&self, pass: &mut wgpu::ComputePass<'_>, b: &CannyBinding) {
        self.record_passes(pass, b, 1);
    }

    /// [`Self::record`] with `passes` times [`DISPATCHES_PER_FRAME`] hysteresis dispatches, for
    /// a frame run again because one pass did not settle: each control dispatch sizes the next
    /// from the tiles the last one listed, so the rounds chain as a pass and its resumes do.
    pub fn record_passes(&self, pass: &mut wgpu::ComputePass<'_>, b: &CannyBinding, passes: u32) {
        pass.set_pipeline(&self.detect);
        pass.set_bind_group(0, &b.detect, &[]);
        pass.dispatch_workgroups(b.tile_groups[0], b.tile_groups[1], 1);
        self.record_hysteresis(pass, b, &self.start, &b.start, passes);
    }

    /// More hysteresis dispatches after a frame whose status did not settle, then the edge map
    /// again (the stages after Canny must be recorded again too).
    pub fn record_resume(&self, pass: &mut wgpu::ComputePass<'_>, b: &CannyBinding) {
        self.record_hysteresis(pass, b, &self.resume, &b.resume, 1);
    }

    fn record_hysteresis(
        &self,
        pass: &mut wgpu::ComputePass<'_>,
        b: &CannyBinding,
        arm: &wgpu::ComputePipeline,
        arm_group: &wgpu::BindGroup,
        passes: u32,
    ) {
        pass.set_pipeline(arm);
        pass.set_bind_group(0, arm_group, &[]);
        pass.dispatch_workgroups(1, 1, 1);
        for _ in 0..passes * DISPATCHES_PER_FRAME {
            pass.set_pipeline(&self.hysteresis);
            pass.set_bind_group(0, &b.hysteresis, &[]);
            pass.dispatch_workgroups_indirect(&b.args, 0);
            pass.set_pipeline(&self.control);
            pass.set_bind_group(0, &b.control, &[]);
            pass.dispatch_workgroups(1, 1, 1);
        }
        match &b.finalize_list {
            Some(group) => {
                pass.set_pipeline(&self.finalize_list);
                pass.set_bind_group(0, group, &[]);
            }
            None => {
                pass.set_pipeline(&self.finalize);
                pass.set_bind_group(0, &b.finalize, &[]);
            }
        }
        pass.dispatch_workgroups(b.finalize_groups[0], b.finalize_groups[1], 1);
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

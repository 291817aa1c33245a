//! GPU driver of edge compaction. The list and its counter stay on the device for the Hough
//! stage; [`EdgeListBinding::download`] reads them back (sorted, to compare with the CPU).

use super::Roi;
use crate::error::Result;
use crate::frame::Gray8;
use crate::gpu::buffers::{read_buffer, storage_buffer_with};
use crate::gpu::{
    bind_group, entry, groups, storage_buffer, uniform_buffer, GpuContext, GpuImage, PixelFormat,
    Readback,
};
use crate::stages::words::{first_u32, u32s};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    width: u32,
    height: u32,
    stride: u32,
    capacity: u32,
    n_rects: u32,
    has_mask: u32,
    _pad: [u32; 2],
    rects: [[u32; 4]; super::MAX_RECTS],
}

#[derive(Debug)]
pub struct EdgeListStage {
    pipeline: wgpu::ComputePipeline,
}

/// A list of pixels `x | y << 16` that a kernel appends to in any order: `count` counts every
/// pixel appended, `points` stores the first `capacity` of them.
#[derive(Debug)]
pub struct PointList {
    pub points: wgpu::Buffer,
    pub count: wgpu::Buffer,
    pub capacity: u32,
}

/// The compacted list of one edge image (capacity `width * height` unless given).
#[derive(Debug)]
pub struct EdgeListBinding {
    bind_group: wgpu::BindGroup,
    workgroups: [u32; 2],
    pub list: PointList,
    /// The uniform and the region mask (a 4-byte stand-in without one), which Canny's
    /// `finalize_list` binds too.
    pub(crate) uniform: wgpu::Buffer,
    pub(crate) mask: wgpu::Buffer,
}

impl EdgeListStage {
    pub fn new(ctx: &GpuContext) -> Self {
        let module = ctx.shader("edge_list", super::SHADER);
        Self {
            pipeline: ctx.compute_pipeline("edge_list", &module, "main"),
        }
    }

    /// Binds a gray edge map (and an optional region of interest) to a new list that can hold
    /// every pixel.
    pub fn bind(
        &self,
        ctx: &GpuContext,
        edges: &GpuImage,
        roi: Option<&Roi>,
    ) -> Result<EdgeListBinding> {
        self.bind_with_capacity(ctx, edges, roi, edges.width * edges.height)
    }

    /// Like [`Self::bind`], with room for `capacity` points: the count still counts them all,
    /// so a caller sees an overflow, but only the first `capacity` appended are stored.
    pub fn bind_with_capacity(
        &self,
        ctx: &GpuContext,
        edges: &GpuImage,
        roi: Option<&Roi>,
        capacity: u32,
    ) -> Result<EdgeListBinding> {
        if edges.format != PixelFormat::Gray8 {
            return Err(crate::Error::param(
                "edge list image",
                "needs a gray edge map",
            ));
        }
        if let Some(r) = roi {
            r.check(edges.width, edges.height)?;
        }
        let capacity = capacity.clamp(1, edges.width * edges.height);
        let mut p = Params {
            width: edges.width,
            height: edges.height,
            stride: edges.stride_words(),
            capacity,
            n_rects: 0,
            has_mask: 0,
            _pad: [0; 2],
            rects: [[0; 4]; super::MAX_RECTS],
        };
        let mask = match roi.and_then(|r| r.mask.as_ref()) {
            Some(m) => {
                p.has_mask = 1;
                GpuImage::upload_gray(ctx, "edge_list roi mask", m)?.buffer
            }
            None => storage_buffer(ctx, "edge_list no mask", 4),
        };
        if let Some(r) = roi {
            p.n_rects = r.rects.len() as u32;
            for (dst, r) in p.rects.iter_mut().zip(&r.rects) {
                *dst = [r.x0, r.y0, r.x1, r.y1];
            }
        }
        let list = PointList::new(ctx, "edge list", capacity)?;
        let uniform = uniform_buffer(ctx, "edge_list params", &p);
        let bind_group = bind_group(
            ctx,
            "edge_list",
            &self.pipeline,
            &[
                entry(0, &uniform),
                entry(1, &edges.buffer),
                entry(2, &mask),
                entry(3, &list.count),
                entry(4, &list.points),
            ],
        );
        Ok(EdgeListBinding {
            bind_group,
            workgroups: [groups(p.stride, 64), groups(edges.height, 4)],
            list,
            uniform,
            mask,
        })
    }

    /// Clears the counter (outside any pass) so the binding can be reused for a new frame.
    pub fn reset(&self, encoder: &mut wgpu::CommandEncoder, binding: &EdgeListBinding) {
        binding.list.reset(encoder);
    }

    pub fn record(&self, pass: &mut wgpu::ComputePass<'_>, binding: &EdgeListBinding) {
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &binding.bind_group, &[]);
        pass.dispatch_workgroups(binding.workgroups[0], binding.workgroups[1], 1);
    }

    /// Clears the counter and compacts (one submission).
    pub fn run(&self, ctx: &GpuContext, binding: &EdgeListBinding) {
        let mut encoder = ctx.encoder("edge_list");
        self.reset(&mut encoder, binding);
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            self.record(&mut pass, binding);
        }
        ctx.queue.submit([encoder.finish()]);
    }
}

impl PointList {
    /// An empty list with room for `capacity` points (at least one).
    pub fn new(ctx: &GpuContext, label: &'static str, capacity: u32) -> Result<Self> {
        let capacity = capacity.max(1);
        ctx.check_buffer_size(label, capacity as u64 * 4)?;
        Ok(Self {
            // Also a uniform: the Hough vote of a software adapter reads the list's first points
            // through a uniform binding (hough.wgsl's `vote_rows_head`).
            points: storage_buffer_with(
                ctx,
                label,
                capacity as u64 * 4,
                wgpu::BufferUsages::UNIFORM,
            ),
            count: storage_buffer(ctx, &format!("{label} count"), 4),
            capacity,
        })
    }

    /// Clears the counter (outside any pass) so the list can be reused for a new frame.
    pub fn reset(&self, encoder: &mut wgpu::CommandEncoder) {
        encoder.clear_buffer(&self.count, 0, None);
    }

    /// Copies the count and the whole point buffer (`4 + 4 * capacity` bytes) into `readback`
    /// at `offset`; [`parse_points`] decodes them.
    pub fn copy_points(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        readback: &Readback,
        offset: u64,
    ) {
        readback.copy(encoder, &self.count, 0, offset, 4);
        readback.copy(
            encoder,
            &self.points,
            0,
            offset + 4,
            self.capacity as u64 * 4,
        );
    }

    /// Bytes [`Self::copy_points`] copies.
    pub fn points_bytes(&self) -> u64 {
        4 + self.capacity as u64 * 4
    }

    /// Copies the 4-byte count into `readback` at `offset` (in the frame's own submission).
    pub fn copy_count(&self, encoder: &mut wgpu::CommandEncoder, readback: &Readback, offset: u64) {
        readback.copy(encoder, &self.count, 0, offset, 4);
    }

    /// The number of listed pixels (4 bytes read back).
    pub fn read_count(&self, ctx: &GpuContext) -> Result<u32> {
        Ok(first_u32(&read_buffer(ctx, &self.count, 0, 4)?))
    }

    /// The listed pixels in raster order (the GPU appends in any order).
    pub fn download(&self, ctx: &GpuContext) -> Result<Vec<u32>> {
        let n = self.read_count(ctx)?.min(self.capacity);
        if n == 0 {
            return Ok(Vec::new());
        }
        let mut points = u32s(&read_buffer(ctx, &self.points, 0, n as u64 * 4)?);
        points.sort_unstable_by_key(|&p| (p >> 16, p & 0xffff));
        Ok(points)
    }
}

/// The total count and the stored points (at most the capacity) in raster order, from the bytes
/// [`PointList::copy_points`] copied (the GPU appends in any order).
pub fn parse_points(bytes: &[u8], capacity: u32) -> (u32, Vec<u32>) {
    let words = u32s(bytes);
    let total = words.first().copied().unwrap_or(0);
    let stored = (total.min(capacity) as usize).min(words.len().saturating_sub(1));
    let mut points = words[1..1 + stored].to_vec();
    points.sort_unstable_by_key(|&p| (p >> 16, p & 0xffff));
    (total, points)
}

/// One-shot convenience: upload an edge map, compact, download (raster order).
pub fn edge_points(ctx: &GpuContext, edges: &Gray8, roi: Option<&Roi>) -> Result<Vec<u32>> {
    let stage = EdgeListStage::new(ctx);
    let img = GpuImage::upload_gray(ctx, "edge_list src", edges)?;
    let binding = stage.bind(ctx, &img, roi)?;
    stage.run(ctx, &binding);
    binding.list.download(ctx)
}

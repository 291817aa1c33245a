//! Segments with the edge compaction on the GPU: the list is read back (sorted to raster
//! order, the order OpenCV draws from) and the sequential search runs on the CPU.

use super::{Segment, SegmentConfig};
use crate::error::Result;
use crate::frame::Gray8;
use crate::gpu::{GpuContext, GpuImage};
use crate::stages::edge_list::gpu::{EdgeListBinding, EdgeListStage};

/// Segments from a device-resident edge list (reads back 4 bytes a pixel).
pub fn segments_from_list(
    ctx: &GpuContext,
    list: &EdgeListBinding,
    width: u32,
    height: u32,
    params: &SegmentConfig,
) -> Result<Vec<Segment>> {
    params.check()?;
    let points = list.list.download(ctx)?;
    super::cpu::segments_from_points(width, height, &points, params)
}

/// One-shot convenience: upload an edge map, compact on the GPU, search on the CPU.
pub fn segments(ctx: &GpuContext, edges: &Gray8, params: &SegmentConfig) -> Result<Vec<Segment>> {
    params.check()?;
    let stage = EdgeListStage::new(ctx);
    let img = GpuImage::upload_gray(ctx, "segments edges", edges)?;
    let list = stage.bind(ctx, &img, None)?;
    stage.run(ctx, &list);
    segments_from_list(ctx, &list, edges.width, edges.height, params)
}

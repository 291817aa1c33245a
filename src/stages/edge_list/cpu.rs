//! CPU twin of edge compaction: raster order.

use super::{pack, Roi};
use crate::error::Result;
use crate::frame::Gray8;

/// Every non-zero pixel of `edges` (inside `roi`, if given), packed `x | y << 16`.
pub fn edge_points(edges: &Gray8, roi: Option<&Roi>) -> Result<Vec<u32>> {
    if let Some(r) = roi {
        r.check(edges.width, edges.height)?;
    }
    let w = edges.width as usize;
    let mut out = Vec::new();
    for (y, row) in edges.data.chunks_exact(w).enumerate() {
        for (x, &v) in row.iter().enumerate() {
            if v != 0 && roi.is_none_or(|r| r.contains(x as u32, y as u32)) {
                out.push(pack(x as u32, y as u32));
            }
        }
    }
    Ok(out)
}

//! CPU twin of edge compaction: raster order.

use super::{pack, Roi};
use crate::error::Result;
use crate::frame::Gray8;

/// Every non-zero pixel of `edges` (inside `roi`, if given), packed `x | y << 16`.
pub fn edge_points(edges: &Gray8, roi: Option<&Roi>) -> Result<Vec<u32>> {
    let mut out = Vec::new();
    edge_points_into(edges, roi, &mut out)?;
    Ok(out)
}

/// [`edge_points`] into `out` (cleared first), reusing its memory.
pub fn edge_points_into(edges: &Gray8, roi: Option<&Roi>, out: &mut Vec<u32>) -> Result<()> {
    if let Some(r) = roi {
        r.check(edges.width, edges.height)?;
    }
    let w = edges.width as usize;
    out.clear();
    for (y, row) in edges.data.chunks_exact(w).enumerate() {
        // Edge maps are sparse: skip eight empty pixels at a time.
        let mut x0 = 0;
        for chunk in row.chunks(8) {
            if chunk.iter().any(|&v| v != 0) {
                for (dx, &v) in chunk.iter().enumerate() {
                    let x = (x0 + dx) as u32;
                    if v != 0 && roi.is_none_or(|r| r.contains(x, y as u32)) {
                        out.push(pack(x, y as u32));
                    }
                }
            }
            x0 += chunk.len();
        }
    }
    Ok(())
}

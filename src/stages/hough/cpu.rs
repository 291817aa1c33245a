//! CPU twin of the Hough stage: voting angle by angle (one accumulator row stays in cache
//! while every point votes in it), then OpenCV's local-maximum test and sort.

use super::{HoughGrid, HoughLine, HoughParams};
use crate::error::Result;
use crate::frame::Gray8;
use crate::stages::edge_list;

/// `cv2.HoughLines(edges, rho, theta, threshold, min_theta=, max_theta=)`, strongest first.
pub fn hough_lines(edges: &Gray8, params: &HoughParams) -> Result<Vec<HoughLine>> {
    let grid = HoughGrid::new(edges.width, edges.height, params)?;
    let points = edge_list::cpu::edge_points(edges, None)?;
    let accum = accumulate(&grid, &points);
    Ok(lines(&grid, &accum, params.threshold, params.max_lines))
}

/// The vote counts of `points` (packed `x | y << 16`) in OpenCV's bordered layout.
pub fn accumulate(grid: &HoughGrid, points: &[u32]) -> Vec<u32> {
    let mut accum = vec![0u32; grid.cells()];
    let stride = grid.stride();
    let offset = grid.rho_offset();
    let numrho = grid.numrho as usize;
    let xs: Vec<f32> = points.iter().map(|&p| (p & 0xffff) as f32).collect();
    let ys: Vec<f32> = points.iter().map(|&p| (p >> 16) as f32).collect();
    let mut bins = vec![0i32; points.len()];
    for n in 0..grid.numangle as usize {
        let row = &mut accum[(n + 1) * stride + 1..(n + 2) * stride - 1];
        let (c, s) = (grid.tab_cos[n], grid.tab_sin[n]);
        // Two loops: the bins vectorise, the scatter cannot.
        for ((b, &x), &y) in bins.iter_mut().zip(&xs).zip(&ys) {
            *b = super::round_half_even(x * c + y * s) + offset;
        }
        for &r in &bins {
            // Always inside for real grids; the guard keeps degenerate sizes safe.
            if let Some(v) = row.get_mut(r as usize) {
                *v += 1;
            }
        }
        debug_assert_eq!(row.len(), numrho);
    }
    accum
}

/// Accumulator indices of the peaks, sorted by votes (descending) then index.
pub fn peaks(grid: &HoughGrid, accum: &[u32], threshold: u32) -> Vec<(usize, u32)> {
    let stride = grid.stride();
    let mut found = Vec::new();
    for n in 0..grid.numangle as usize {
        let base = (n + 1) * stride;
        for r in 0..grid.numrho as usize {
            let i = base + r + 1;
            let v = accum[i];
            if v > threshold
                && v > accum[i - 1]
                && v >= accum[i + 1]
                && v > accum[i - stride]
                && v >= accum[i + stride]
            {
                found.push((i, v));
            }
        }
    }
    found.sort_unstable_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    found
}

/// The strongest `max_lines` peaks as lines.
pub fn lines(grid: &HoughGrid, accum: &[u32], threshold: u32, max_lines: usize) -> Vec<HoughLine> {
    peaks(grid, accum, threshold)
        .into_iter()
        .take(max_lines)
        .map(|(i, v)| grid.line(i, v))
        .collect()
}

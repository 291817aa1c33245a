//! CPU twin of the Hough stage: voting angle by angle (one accumulator row stays in cache
//! while every point votes in it), then OpenCV's local-maximum test and sort.

use super::{HoughConfig, HoughGrid, HoughLine};
use crate::error::Result;
use crate::frame::Gray8;
use crate::stages::bands::Threads;
use crate::stages::edge_list;
use rayon::prelude::*;

/// `cv2.HoughLines(edges, rho, theta, threshold, min_theta=, max_theta=)`, strongest first.
pub fn hough_lines(edges: &Gray8, params: &HoughConfig) -> Result<Vec<HoughLine>> {
    hough_lines_with(edges, params, &mut HoughScratch::default(), Threads::One)
}

/// The working memory of [`hough_lines_with`], kept between frames so that a frame does not
/// allocate (and page-fault) a fresh accumulator.
#[derive(Debug, Default)]
pub struct HoughScratch {
    points: Vec<u32>,
    accum: Vec<u32>,
    xs: Vec<f32>,
    ys: Vec<f32>,
    bands: Vec<VoteBand>,
}

/// One band of angles' working rows: every point's bin at the current angle, and the second
/// copy of the accumulator row.
#[derive(Debug, Default)]
struct VoteBand {
    bins: Vec<u32>,
    spare: Vec<u32>,
}

/// [`hough_lines`] reusing `scratch`; with [`Threads::Pool`] the angles vote in bands on the
/// pool (each angle's row is its own: the same counts on every thread count).
pub fn hough_lines_with(
    edges: &Gray8,
    params: &HoughConfig,
    scratch: &mut HoughScratch,
    threads: Threads,
) -> Result<Vec<HoughLine>> {
    let grid = HoughGrid::new(edges.width, edges.height, params)?;
    let mut points = std::mem::take(&mut scratch.points);
    edge_list::cpu::edge_points_into(edges, None, &mut points)?;
    accumulate_into(&grid, &points, scratch, threads);
    scratch.points = points;
    Ok(lines(
        &grid,
        &scratch.accum,
        params.threshold,
        params.max_lines,
    ))
}

/// The vote counts of `points` (packed `x | y << 16`) in OpenCV's bordered layout.
pub fn accumulate(grid: &HoughGrid, points: &[u32]) -> Vec<u32> {
    let mut scratch = HoughScratch::default();
    accumulate_into(grid, points, &mut scratch, Threads::One);
    scratch.accum
}

/// [`accumulate`] into `scratch`'s accumulator (no allocation once it has grown to the grid).
pub fn accumulate_with<'a>(
    grid: &HoughGrid,
    points: &[u32],
    scratch: &'a mut HoughScratch,
    threads: Threads,
) -> &'a [u32] {
    accumulate_into(grid, points, scratch, threads);
    &scratch.accum
}

fn accumulate_into(grid: &HoughGrid, points: &[u32], s: &mut HoughScratch, threads: Threads) {
    s.accum.clear();
    s.accum.resize(grid.cells(), 0);
    let stride = grid.stride();
    let offset = grid.rho_offset();
    let (numangle, numrho) = (grid.numangle as usize, grid.numrho as usize);
    s.xs.clear();
    s.xs.extend(points.iter().map(|&p| (p & 0xffff) as f32));
    s.ys.clear();
    s.ys.extend(points.iter().map(|&p| (p >> 16) as f32));
    // Angles per band: all of them on one thread; on the pool a few bands per worker.
    let rows = match threads {
        Threads::One => numangle,
        Threads::Pool => numangle.div_ceil(4 * rayon::current_num_threads().max(1)),
    }
    .max(1);
    let n_bands = numangle.div_ceil(rows);
    if s.bands.len() < n_bands {
        s.bands.resize_with(n_bands, VoteBand::default);
    }
    let (xs, ys) = (&s.xs, &s.ys);
    let inner = &mut s.accum[stride..(numangle + 1) * stride];
    // Band b votes angles b * rows..; angle n's row is accumulator row n + 1, without its
    // border cells.
    let vote = |(b, (band_rows, band)): (usize, (&mut [u32], &mut VoteBand))| {
        band.bins.clear();
        band.bins.resize(points.len(), 0);
        band.spare.clear();
        band.spare.resize(numrho, 0);
        for (k, row) in band_rows.chunks_exact_mut(stride).enumerate() {
            let n = b * rows + k;
            let row = &mut row[1..stride - 1];
            vote_angle(
                (grid.tab_cos[n], grid.tab_sin[n]),
                offset,
                xs,
                ys,
                &mut band.bins,
                row,
                &mut band.spare,
            );
            debug_assert_eq!(row.len(), numrho);
        }
    };
    match threads {
        Threads::One => inner
            .chunks_mut(rows * stride)
            .zip(s.bands.iter_mut())
            .enumerate()
            .for_each(vote),
        Threads::Pool => inner
            .par_chunks_mut(rows * stride)
            .zip(s.bands.par_iter_mut())
            .enumerate()
            .for_each(vote),
    }
}

crate::simd::avx2_dispatch! {
/// One angle's votes: the bins (vectorized), then the scatter into two interleaved copies of
/// the row (neighbouring edge pixels often share a bin; alternating copies breaks the
/// store-to-load chain of repeated increments), then the copies summed.
fn vote_angle(
    angle: (f32, f32),
    offset: i32,
    xs: &[f32],
    ys: &[f32],
    bins: &mut [u32],
    row: &mut [u32],
    spare: &mut [u32],
) {
    let (c, s) = angle;
    for ((b, &x), &y) in bins.iter_mut().zip(xs).zip(ys) {
        *b = (super::round_half_even(x * c + y * s) + offset) as u32;
    }
    let len = row.len().min(spare.len());
    let (row, spare) = (&mut row[..len], &mut spare[..len]);
    let mut pairs = bins.chunks_exact(2);
    for pair in &mut pairs {
        // Always inside for real grids; the guards keep degenerate sizes safe.
        if let Some(v) = row.get_mut(pair[0] as usize) {
            *v += 1;
        }
        if let Some(v) = spare.get_mut(pair[1] as usize) {
            *v += 1;
        }
    }
    for &b in pairs.remainder() {
        if let Some(v) = row.get_mut(b as usize) {
            *v += 1;
        }
    }
    for (v, sp) in row.iter_mut().zip(spare.iter_mut()) {
        *v += *sp;
        *sp = 0;
    }
}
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

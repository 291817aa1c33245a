//! Row bands: how a CPU stage spreads one frame over cores. Every output row of the stages that
//! take a [`Threads`] depends only on the source, never on other output rows, so cutting the
//! output into bands of rows changes nothing in the result: one thread and all threads give
//! the same bytes.

use rayon::prelude::*;

/// How many cores one frame's CPU stage uses.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Threads {
    /// The calling thread only (the right choice when frames already run in parallel).
    #[default]
    One,
    /// Row bands on rayon's current pool: the global one, or the pool the caller `install`s.
    /// Called from one of the pool's threads (inside `install` or `rayon::scope`), the caller
    /// takes bands itself; called from any other thread, it hands the frame to the pool and
    /// sleeps until the bands are done, which on a 2-core VM cost about 0.1 ms a call (a gray
    /// frame took 0.23 ms so against 0.10 ms from a pool thread), as much as a small stage.
    Pool,
}

/// Rows per band: enough work per task to amortise rayon's hand-off (tens of microseconds),
/// and a few bands per core so a slow core does not hold the frame back.
pub(crate) fn band_rows(height: usize) -> usize {
    let bands = 4 * rayon::current_num_threads().max(1);
    height.div_ceil(bands).max(16)
}

/// Calls `f(first_row, band)` for consecutive bands of `row_len`-element rows of `out`, on one
/// thread or on the pool. `f` must fill its band from the source alone.
pub fn for_each_band<T: Send>(
    out: &mut [T],
    row_len: usize,
    threads: Threads,
    f: impl Fn(usize, &mut [T]) + Send + Sync,
) {
    if row_len == 0 || out.is_empty() {
        return;
    }
    let height = out.len() / row_len;
    match threads {
        Threads::One => f(0, out),
        Threads::Pool => {
            let rows = band_rows(height);
            out.par_chunks_mut(rows * row_len)
                .enumerate()
                .for_each(|(i, band)| f(i * rows, band));
        }
    }
}

/// [`for_each_band`] over two outputs of the same height cut at the same rows: `f(first_row,
/// band_a, band_b)`.
pub fn for_each_band_pair<A: Send, B: Send>(
    (a, a_row): (&mut [A], usize),
    (b, b_row): (&mut [B], usize),
    threads: Threads,
    f: impl Fn(usize, &mut [A], &mut [B]) + Send + Sync,
) {
    if a_row == 0 || b_row == 0 || a.is_empty() {
        return;
    }
    let height = a.len() / a_row;
    match threads {
        Threads::One => f(0, a, b),
        Threads::Pool => {
            let rows = band_rows(height);
            a.par_chunks_mut(rows * a_row)
                .zip(b.par_chunks_mut(rows * b_row))
                .enumerate()
                .for_each(|(i, (band_a, band_b))| f(i * rows, band_a, band_b));
        }
    }
}

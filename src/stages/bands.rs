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

impl Threads {
    /// Runs `f` on the calling thread for `One`, and on one of the pool's threads for `Pool`,
    /// so that the stages `f` calls with `Pool` take bands on the caller too (what a timing
    /// loop wants: see `Pool`).
    pub fn run_caller<R: Send>(self, f: impl FnOnce() -> R + Send) -> R {
        match self {
            Threads::One => f(),
            Threads::Pool => rayon::scope(|_| f()),
        }
    }
}

/// Bands a thread for most stages: enough work per band to amortise rayon's hand-off (tens of
/// microseconds), and a few bands per core so a slow core does not hold the frame back.
///
/// Every band is a job of its own (`with_max_len(1)`): rayon would otherwise cut the bands in
/// halves up front, and a worker that wakes late (55-90 us on a 2-core VM, a third of a blur)
/// would still get a whole half. Four alternating rounds against halves, 2 threads: blur 0.74-
/// 0.94x the time, the RGBA warp 0.58-1.0x. (Canny and HoughLines split their own bands.)
pub const BANDS_PER_THREAD: usize = 4;
/// Bands a thread for the warps, whose bands carry no halo, so finer bands cost nothing: they
/// let a worker that wakes late, or a core slower than the other (a VM's cores often are),
/// still take its share. On this project's 2-core VM, seven alternating rounds against 4 bands
/// a thread: the gray warp 0.6-0.9x the time, the RGBA warp 0.65-1.0x in all but one round.
pub const WARP_BANDS_PER_THREAD: usize = 16;

/// Rows per band at [`BANDS_PER_THREAD`].
pub(crate) fn band_rows(height: usize) -> usize {
    band_rows_split(height, BANDS_PER_THREAD)
}

fn band_rows_split(height: usize, bands_per_thread: usize) -> usize {
    let bands = bands_per_thread.max(1) * rayon::current_num_threads().max(1);
    height.div_ceil(bands).max(16)
}

/// Calls `f(first_row, band)` for consecutive bands of `row_len`-element rows of `out`, on one
/// thread or on the pool ([`BANDS_PER_THREAD`] bands a thread). `f` must fill its band from the
/// source alone.
pub fn for_each_band<T: Send>(
    out: &mut [T],
    row_len: usize,
    threads: Threads,
    f: impl Fn(usize, &mut [T]) + Send + Sync,
) {
    for_each_band_split(out, row_len, threads, BANDS_PER_THREAD, f)
}

/// [`for_each_band`] with `bands_per_thread` bands a thread on the pool.
pub fn for_each_band_split<T: Send>(
    out: &mut [T],
    row_len: usize,
    threads: Threads,
    bands_per_thread: usize,
    f: impl Fn(usize, &mut [T]) + Send + Sync,
) {
    if row_len == 0 || out.is_empty() {
        return;
    }
    let height = out.len() / row_len;
    match threads {
        Threads::One => f(0, out),
        Threads::Pool => {
            let rows = band_rows_split(height, bands_per_thread);
            out.par_chunks_mut(rows * row_len)
                .with_max_len(1)
                .enumerate()
                .for_each(|(i, band)| f(i * rows, band));
        }
    }
}

/// [`for_each_band_split`] over two outputs of the same height cut at the same rows:
/// `f(first_row, band_a, band_b)`.
pub fn for_each_band_pair<A: Send, B: Send>(
    (a, a_row): (&mut [A], usize),
    (b, b_row): (&mut [B], usize),
    threads: Threads,
    bands_per_thread: usize,
    f: impl Fn(usize, &mut [A], &mut [B]) + Send + Sync,
) {
    if a_row == 0 || b_row == 0 || a.is_empty() {
        return;
    }
    let height = a.len() / a_row;
    match threads {
        Threads::One => f(0, a, b),
        Threads::Pool => {
            let rows = band_rows_split(height, bands_per_thread);
            a.par_chunks_mut(rows * a_row)
                .zip(b.par_chunks_mut(rows * b_row))
                .with_max_len(1)
                .enumerate()
                .for_each(|(i, (band_a, band_b))| f(i * rows, band_a, band_b));
        }
    }
}

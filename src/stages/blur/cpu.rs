//! CPU twin of the blur: for each output row, the vertical pass over the source rows of a
//! column tile, then the horizontal pass over that tile, so the intermediate (one tile of
//! 16-bit sums on the stack) stays in L1 and no frame-sized buffer is written. Integer sums are
//! exact, so doing the vertical pass first gives OpenCV's (horizontal-first) result.
//!
//! When every tap is a multiple of 16 (OpenCV's fixed kernels for ksize 3 and 5 with sigma 0:
//! `16 * [1, 4, 6, 4, 1]`), both passes fit 16 bits after taking that factor out, which doubles
//! the SIMD width: `out = (g² Σ t'_i Σ t'_j src + 2^15) >> 16` with `t = g t'`, `g` a power of two.

use super::{reflect_101, BlurConfig};
use crate::error::{Error, Result};
use crate::frame::Gray8;
use crate::stages::bands::{for_each_band, Threads};

/// Output columns per tile: the tile's sums (plus the kernel's margin) live on the stack.
const TILE: usize = 1024;
const MAX_RADIUS: usize = super::MAX_KSIZE as usize / 2;

/// `cv2.GaussianBlur(src, (ksize, ksize), sigma)` on an 8-bit image.
pub fn gaussian_blur(src: &Gray8, ksize: u32, sigma: f64) -> Result<Gray8> {
    let kernel = BlurConfig::gaussian(ksize, sigma)?;
    Ok(blur_with_kernel(src, &kernel))
}

/// Blur of `src` with `kernel`, on the calling thread.
pub fn blur_with_kernel(src: &Gray8, kernel: &BlurConfig) -> Gray8 {
    let mut dst = Gray8 {
        width: src.width,
        height: src.height,
        data: vec![0; src.data.len()],
    };
    blur_rows(src, kernel, &mut dst.data, Threads::One);
    dst
}

/// Blur of `src` into `dst` (same size; no allocation), in row bands on `threads`.
pub fn blur_into(
    src: &Gray8,
    kernel: &BlurConfig,
    dst: &mut Gray8,
    threads: Threads,
) -> Result<()> {
    if (dst.width, dst.height) != (src.width, src.height) || dst.data.len() != src.data.len() {
        return Err(Error::param(
            "blur destination",
            format!(
                "{}x{} for a {}x{} source",
                dst.width, dst.height, src.width, src.height
            ),
        ));
    }
    blur_rows(src, kernel, &mut dst.data, threads);
    Ok(())
}

/// The kernel in the form the passes use.
#[derive(Clone, Copy)]
struct Taps {
    /// Taps divided by `factor` when the 16-bit path applies, else the taps themselves.
    taps: [u16; 2 * MAX_RADIUS + 1],
    len: usize,
    /// `Some((round, shift))` for the 16-bit path: `out = (sum + round) >> shift`.
    narrow: Option<(u16, u32)>,
}

impl Taps {
    fn new(kernel: &BlurConfig) -> Self {
        let mut taps = [0u16; 2 * MAX_RADIUS + 1];
        let len = kernel.taps().len().min(taps.len());
        // Largest power of two dividing every tap (taps sum to 256, so it is at most 256).
        let common = kernel.taps().iter().fold(256u32, |g, &t| {
            if t == 0 {
                g
            } else {
                g.min(1 << t.trailing_zeros())
            }
        });
        let narrow = common >= 16;
        let divisor = if narrow { common } else { 1 };
        for (d, &t) in taps.iter_mut().zip(kernel.taps()) {
            *d = (t / divisor) as u16;
        }
        let narrow = narrow.then(|| {
            // out = (g² s + 2^15) >> 16 = (s + 2^(shift-1)) >> shift, shift = 16 - 2 log2 g.
            let shift = 16 - 2 * common.trailing_zeros();
            let round = if shift == 0 { 0 } else { 1u16 << (shift - 1) };
            (round, shift)
        });
        Self { taps, len, narrow }
    }
}

fn blur_rows(src: &Gray8, kernel: &BlurConfig, out: &mut [u8], threads: Threads) {
    let taps = Taps::new(kernel);
    let w = src.width as usize;
    for_each_band(out, w, threads, |first_row, band| {
        blur_band(src, &taps, first_row, band)
    });
}

/// Fills `band` (whole rows from `first_row` on) for any kernel size: one instance per size,
/// so the tap loops unroll and the column loops vectorize.
fn blur_band(src: &Gray8, taps: &Taps, first_row: usize, band: &mut [u8]) {
    macro_rules! sized {
        ($($k:literal),*) => {
            match taps.len {
                $($k => blur_band_k::<$k>(src, taps, first_row, band),)*
                _ => unreachable!("kernel sizes are validated odd, 1..=15"),
            }
        };
    }
    sized!(1, 3, 5, 7, 9, 11, 13, 15)
}

fn blur_band_k<const K: usize>(src: &Gray8, taps: &Taps, first_row: usize, band: &mut [u8]) {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn with_avx2<const K: usize>(src: &Gray8, taps: &Taps, first_row: usize, band: &mut [u8]) {
            blur_band_body::<K>(src, taps, first_row, band)
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the running CPU supports AVX2 (checked just above).
            return unsafe { with_avx2::<K>(src, taps, first_row, band) };
        }
    }
    blur_band_body::<K>(src, taps, first_row, band)
}

#[inline(always)]
fn blur_band_body<const K: usize>(src: &Gray8, taps: &Taps, first_row: usize, band: &mut [u8]) {
    let (w, h) = (src.width as usize, src.height as usize);
    let r = K / 2;
    let t: [u16; K] = std::array::from_fn(|i| taps.taps[i]);
    let mut sums = [0u16; TILE + 2 * MAX_RADIUS];
    let mut wide = [0u32; TILE];
    for (dy, out_row) in band.chunks_exact_mut(w).enumerate() {
        let y = first_row + dy;
        let rows: [&[u8]; K] = std::array::from_fn(|j| {
            src.row(reflect_101(y as i64 + j as i64 - r as i64, h as i64) as u32)
        });
        for x0 in (0..w).step_by(TILE) {
            let x1 = (x0 + TILE).min(w);
            // Vertical sums of columns x0 - r .. x1 + r (reflected at the image edges).
            let lo = x0.saturating_sub(r);
            let hi = (x1 + r).min(w);
            let base = lo + r - x0; // where column `lo` goes in `sums`
            vertical::<K>(&rows, &t, lo, hi, &mut sums[base..base + (hi - lo)]);
            for c in (x0 as i64 - r as i64)..(lo as i64) {
                sums[(c + r as i64 - x0 as i64) as usize] = sums[reflect_101(c, w as i64) + r - x0];
            }
            for c in hi..x1 + r {
                sums[c + r - x0] = sums[reflect_101(c as i64, w as i64) + r - x0];
            }
            let n = x1 - x0;
            let out = &mut out_row[x0..x1];
            match taps.narrow {
                Some((round, shift)) => {
                    horizontal_narrow::<K>(&sums[..n + 2 * r], &t, round, shift, out)
                }
                None => horizontal_wide::<K>(&sums[..n + 2 * r], &t, &mut wide[..n], out),
            }
        }
    }
}

#[inline(always)]
fn vertical<const K: usize>(
    rows: &[&[u8]; K],
    t: &[u16; K],
    lo: usize,
    hi: usize,
    out: &mut [u16],
) {
    let rows: [&[u8]; K] = std::array::from_fn(|j| &rows[j][lo..hi]);
    for (i, o) in out.iter_mut().enumerate() {
        let mut s = 0u16;
        for (&k, row) in t.iter().zip(rows.iter()) {
            s += k * row[i] as u16;
        }
        *o = s;
    }
}

/// `out = (Σ t_i s_i + round) >> shift`, all in 16 bits (the sums fit: see the module notes).
#[inline(always)]
fn horizontal_narrow<const K: usize>(
    sums: &[u16],
    t: &[u16; K],
    round: u16,
    shift: u32,
    out: &mut [u8],
) {
    let n = out.len();
    let cols: [&[u16]; K] = std::array::from_fn(|i| &sums[i..i + n]);
    for (x, o) in out.iter_mut().enumerate() {
        let mut s = 0u16;
        for (&k, col) in t.iter().zip(cols.iter()) {
            s += k * col[x];
        }
        // s <= 65280 and round <= 128: the sum still fits 16 bits.
        *o = ((s + round) >> shift) as u8;
    }
}

/// `out = (Σ t_i s_i + 2^15) >> 16` in 32 bits.
#[inline(always)]
fn horizontal_wide<const K: usize>(sums: &[u16], t: &[u16; K], acc: &mut [u32], out: &mut [u8]) {
    let n = out.len();
    acc.fill(1 << 15);
    for (i, &k) in t.iter().enumerate() {
        let (k, col) = (k as u32, &sums[i..i + n]);
        for (a, &v) in acc.iter_mut().zip(col) {
            *a += k * v as u32;
        }
    }
    for (o, &a) in out.iter_mut().zip(acc.iter()) {
        *o = (a >> 16) as u8;
    }
}

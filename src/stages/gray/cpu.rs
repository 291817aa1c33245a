//! CPU twin of the gray stage: an AVX2 kernel (16-bit multiply-adds, 16 pixels a step) where
//! the CPU has it, the scalar formula elsewhere and for the row ends; integers throughout, so
//! every path gives the same bytes.

use super::{B_WEIGHT, G_WEIGHT, R_WEIGHT, SHIFT};
use crate::error::{Error, Result};
use crate::frame::{Gray8, Rgba8};
use crate::stages::bands::{for_each_band, Threads};

pub use crate::luma::luma;

/// Luma of `img`, on the calling thread.
pub fn gray(img: &Rgba8) -> Gray8 {
    let mut data = vec![0u8; img.width as usize * img.height as usize];
    gray_pixels(&img.data, &mut data);
    Gray8 {
        width: img.width,
        height: img.height,
        data,
    }
}

/// Luma of `img` into `dst` (same size; no allocation), in row bands on `threads`.
pub fn gray_into(img: &Rgba8, dst: &mut Gray8, threads: Threads) -> Result<()> {
    let n = img.width as usize * img.height as usize;
    if (dst.width, dst.height) != (img.width, img.height)
        || dst.data.len() != n
        || img.data.len() != 4 * n
    {
        return Err(Error::param(
            "gray destination",
            format!(
                "{}x{} for a {}x{} source",
                dst.width, dst.height, img.width, img.height
            ),
        ));
    }
    let w = img.width as usize;
    for_each_band(&mut dst.data, w, threads, |first_row, band| {
        gray_pixels(
            &img.data[4 * first_row * w..4 * (first_row * w + band.len())],
            band,
        )
    });
    Ok(())
}

/// `out[i] = luma(rgba[4i..4i + 3])`.
fn gray_pixels(rgba: &[u8], out: &mut [u8]) {
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the running CPU supports AVX2 (checked just above).
        done = unsafe { gray_avx2(rgba, out) };
    }
    for (o, p) in out[done..].iter_mut().zip(rgba[4 * done..].chunks_exact(4)) {
        *o = luma(p[0], p[1], p[2]);
    }
}

/// The first `16 * floor(n / 16)` pixels; returns how many it did.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn gray_avx2(rgba: &[u8], out: &mut [u8]) -> usize {
    use std::arch::x86_64::*;
    let n = (rgba.len() / 4).min(out.len()) / 16 * 16;
    // Per pixel, two 16-bit pairs [R, G] and [B, A] times [wr, wg] and [wb, 0]: one multiply-add
    // gives R wr + G wg and B wb, a horizontal add the sum.
    let weights =
        _mm256_set1_epi64x((R_WEIGHT as i64) | (G_WEIGHT as i64) << 16 | (B_WEIGHT as i64) << 32);
    let round = _mm256_set1_epi32(1 << (SHIFT - 1));
    let zero = _mm256_setzero_si256();
    let luma8 = |p: *const u8| {
        // SAFETY: the caller passes a pointer with 32 readable bytes.
        let v = unsafe { _mm256_loadu_si256(p as *const __m256i) };
        // Pixels 0, 1 | 4, 5 and 2, 3 | 6, 7 as 16-bit lanes.
        let lo = _mm256_madd_epi16(_mm256_unpacklo_epi8(v, zero), weights);
        let hi = _mm256_madd_epi16(_mm256_unpackhi_epi8(v, zero), weights);
        // [p0, p1, p2, p3 | p4, p5, p6, p7].
        let sum = _mm256_hadd_epi32(lo, hi);
        _mm256_srli_epi32::<{ SHIFT as i32 }>(_mm256_add_epi32(sum, round))
    };
    for i in (0..n).step_by(16) {
        // SAFETY: pixels i..i + 16 are inside `rgba` (i + 16 <= n).
        let (a, b) = unsafe {
            (
                luma8(rgba.as_ptr().add(4 * i)),
                luma8(rgba.as_ptr().add(4 * i + 32)),
            )
        };
        let words = _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_packs_epi32(a, b));
        let bytes = _mm_packus_epi16(
            _mm256_castsi256_si128(words),
            _mm256_extracti128_si256::<1>(words),
        );
        // SAFETY: out has room for pixels i..i + 16.
        unsafe { _mm_storeu_si128(out.as_mut_ptr().add(i) as *mut __m128i, bytes) };
    }
    n
}

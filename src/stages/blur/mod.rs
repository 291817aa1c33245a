//! `blur`: separable Gaussian blur, bit-exact with OpenCV's `GaussianBlur` on 8-bit images.
//!
//! OpenCV's 8-bit path is fixed point: the 1D kernel has 8 fractional bits and sums to exactly
//! 256 (its "bit-exact" kernel, rounded with error diffusion); the horizontal pass keeps the
//! exact 16-bit sums, the vertical pass multiplies those by the kernel again (16 fractional
//! bits) and rounds once: `out = (Σ_j k_j Σ_i k_i src + 2^15) >> 16`. Everything is integer, so
//! the CPU twin and the shader agree bit for bit. Border: REFLECT_101 (OpenCV's default).

pub mod cpu;
pub mod gpu;

use crate::error::{Error, Result};

/// blur.wgsl with its fused kernel's row access a word at a time (shaders/blur_words.wgsl).
pub const SHADER: &str = concat!(
    include_str!("../../../shaders/blur.wgsl"),
    include_str!("../../../shaders/blur_words.wgsl")
);

/// blur.wgsl with its fused kernel's row access two words at a time
/// (shaders/blur_int64.wgsl): for devices with 64-bit integers only.
pub const SHADER_INT64: &str = concat!(
    include_str!("../../../shaders/blur.wgsl"),
    include_str!("../../../shaders/blur_int64.wgsl")
);

/// Largest kernel size accepted.
pub const MAX_KSIZE: u32 = 15;

/// A validated Gaussian kernel in OpenCV's 8-bit fixed point (taps sum to 256).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BlurConfig {
    taps: Vec<u32>,
}

impl BlurConfig {
    /// The fixed-point taps (8 fractional bits, summing to 256); only `gaussian` builds them,
    /// so a config always has an odd count of at most `MAX_KSIZE` taps.
    pub fn taps(&self) -> &[u32] {
        &self.taps
    }

    pub fn radius(&self) -> usize {
        self.taps.len() / 2
    }

    /// `ksize`: odd, 1..=15; `sigma`: > 0, or 0 (or negative) for OpenCV's rule
    /// `sigma = 0.3 * ((ksize - 1) / 2 - 1) + 0.8` and its fixed small kernels.
    pub fn gaussian(ksize: u32, sigma: f64) -> Result<Self> {
        if ksize.is_multiple_of(2) || ksize == 0 || ksize > MAX_KSIZE {
            return Err(Error::param(
                "ksize",
                format!("{ksize} (must be odd, from 1 to {MAX_KSIZE})"),
            ));
        }
        if sigma.is_nan() || sigma.is_infinite() {
            return Err(Error::param(
                "sigma",
                format!("{sigma} is not a finite number"),
            ));
        }
        let float = bit_exact_kernel(ksize as usize, sigma);
        Ok(Self {
            taps: fixed_point_error_diffused(&float, 8),
        })
    }
}

/// OpenCV's `getGaussianKernelBitExact`: the fixed small kernels for sigma <= 0, else the
/// sampled Gaussian normalised to sum 1.
fn bit_exact_kernel(n: usize, sigma: f64) -> Vec<f64> {
    if sigma <= 0.0 {
        let fixed: Option<&[f64]> = match n {
            1 => Some(&[1.0]),
            3 => Some(&[0.25, 0.5, 0.25]),
            5 => Some(&[0.0625, 0.25, 0.375, 0.25, 0.0625]),
            7 => Some(&[
                0.03125, 0.109375, 0.21875, 0.28125, 0.21875, 0.109375, 0.03125,
            ]),
            9 => Some(&[
                4.0 / 256.0,
                13.0 / 256.0,
                30.0 / 256.0,
                51.0 / 256.0,
                60.0 / 256.0,
                51.0 / 256.0,
                30.0 / 256.0,
                13.0 / 256.0,
                4.0 / 256.0,
            ]),
            _ => None,
        };
        if let Some(k) = fixed {
            return k.to_vec();
        }
    }
    let sigma = if sigma > 0.0 {
        sigma
    } else {
        n as f64 * 0.15 + 0.35
    };
    let scale2x = -0.125 / (sigma * sigma);
    let half = (n - 1) / 2;
    let mut values = Vec::with_capacity(half);
    let mut sum = 0.0;
    for i in 0..half {
        let x = 2 * i as i64 + 1 - n as i64;
        let t = ((x * x) as f64 * scale2x).exp();
        values.push(t);
        sum += t;
    }
    sum = sum * 2.0 + 1.0;
    let mul = 1.0 / sum;
    let mut k = vec![0.0; n];
    for (i, v) in values.iter().enumerate() {
        k[i] = v * mul;
        k[n - 1 - i] = v * mul;
    }
    k[half] = mul;
    k
}

/// OpenCV's `getGaussianKernelFixedPoint_ED`: symmetric rounding with error diffusion, the
/// centre tap taking whatever makes the sum exact.
fn fixed_point_error_diffused(kernel: &[f64], fraction_bits: u32) -> Vec<u32> {
    let n = kernel.len();
    let one = (1i64 << fraction_bits) as f64;
    let half = n / 2;
    let mut out = vec![0i64; n];
    let mut err = 0.0;
    let mut sum = 0i64;
    for i in 0..half {
        let adjusted = kernel[i] * one + err;
        let v = adjusted.round_ties_even() as i64;
        err = adjusted - v as f64;
        out[i] = v;
        out[n - 1 - i] = v;
        sum += v;
    }
    out[half] = (1i64 << fraction_bits) - 2 * sum;
    out.into_iter().map(|v| v.max(0) as u32).collect()
}

/// OpenCV's BORDER_REFLECT_101 index (`gfedcb|abcdefgh|gfedcba`), valid for any offset.
#[inline]
pub fn reflect_101(i: i64, len: i64) -> usize {
    if len == 1 {
        return 0;
    }
    let period = 2 * (len - 1);
    let mut i = i.rem_euclid(period);
    if i >= len {
        i = period - i;
    }
    i as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_kernels_match_opencv_tables() {
        assert_eq!(
            BlurConfig::gaussian(5, 0.0).unwrap().taps,
            [16, 64, 96, 64, 16]
        );
        assert_eq!(BlurConfig::gaussian(3, 0.0).unwrap().taps, [64, 128, 64]);
        assert_eq!(
            BlurConfig::gaussian(9, 0.0).unwrap().taps,
            [4, 13, 30, 51, 60, 51, 30, 13, 4]
        );
    }

    #[test]
    fn kernels_sum_to_one_in_fixed_point() {
        for k in (1..=15).step_by(2) {
            for sigma in [0.0, 0.5, 1.0, 2.5, 7.0] {
                let kernel = BlurConfig::gaussian(k, sigma).unwrap();
                assert_eq!(kernel.taps.iter().sum::<u32>(), 256, "k={k} sigma={sigma}");
                let rev: Vec<u32> = kernel.taps.iter().rev().copied().collect();
                assert_eq!(rev, kernel.taps);
            }
        }
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(BlurConfig::gaussian(4, 0.0).is_err());
        assert!(BlurConfig::gaussian(17, 0.0).is_err());
        assert!(BlurConfig::gaussian(0, 0.0).is_err());
        assert!(BlurConfig::gaussian(5, f64::NAN).is_err());
    }

    #[test]
    fn reflect_101_matches_opencv() {
        let idx: Vec<usize> = (-3..8).map(|i| reflect_101(i, 5)).collect();
        assert_eq!(idx, [3, 2, 1, 0, 1, 2, 3, 4, 3, 2, 1]);
        assert_eq!(reflect_101(-2, 1), 0);
        assert_eq!(reflect_101(3, 2), 1);
        assert_eq!(reflect_101(-1, 2), 1);
    }
}

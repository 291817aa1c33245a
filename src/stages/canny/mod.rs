//! `canny`: edge detection bit-exact with OpenCV's `cv2.Canny(img, low, high)` (aperture 3).
//!
//! What OpenCV does, and both twins do:
//! - Sobel 3x3 `dx`, `dy` as 16-bit integers with BORDER_REPLICATE.
//! - Magnitude `|dx| + |dy|` (L1, OpenCV's default) or `dx² + dy²` (L2); the thresholds are
//!   `floor(t)` for L1 and `floor(min(t, 32767)²)` for L2, so everything after Sobel is integer.
//! - Non-maximum suppression in OpenCV's three direction sectors, decided with
//!   `tan 22.5°` in 15-bit fixed point (13573): horizontal neighbours (`m > left`,
//!   `m >= right`), vertical (`m > up`, `m >= down`) or the diagonal picked by the sign of
//!   `dx * dy` (both strict). Outside the frame the magnitude is 0.
//! - Candidates need `m > low`; strong ones `m > high`; the edge map is every candidate
//!   8-connected to a strong one (OpenCV's stack-based hysteresis; on the GPU, iterative
//!   propagation to a fixed point, which reaches the same set).

pub mod cpu;
pub mod gpu;

use crate::error::{Error, Result};

/// canny.wgsl with its edge map stored a word at a time (shaders/canny_words.wgsl).
pub const SHADER: &str = concat!(
    include_str!("../../../shaders/canny.wgsl"),
    include_str!("../../../shaders/canny_words.wgsl")
);

/// canny.wgsl with its edge map stored two words at a time (shaders/canny_int64.wgsl): for
/// devices with 64-bit integers only.
pub const SHADER_INT64: &str = concat!(
    include_str!("../../../shaders/canny.wgsl"),
    include_str!("../../../shaders/canny_int64.wgsl")
);

/// `tan(22.5°)` in 15-bit fixed point, as OpenCV rounds it.
pub const TG22: i32 = 13573;

/// Pixel states of the working map (CPU and GPU alike).
pub const STATE_NONE: u8 = 0;
pub const STATE_WEAK: u8 = 1;
pub const STATE_STRONG: u8 = 2;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CannyConfig {
    /// Lower hysteresis threshold (a candidate needs a magnitude above it).
    pub low: f32,
    /// Upper threshold (a seed needs a magnitude above it).
    pub high: f32,
    /// L2 magnitude `sqrt(dx² + dy²)` instead of OpenCV's default L1 `|dx| + |dy|`.
    pub l2: bool,
}

impl Default for CannyConfig {
    fn default() -> Self {
        Self {
            low: 50.0,
            high: 150.0,
            l2: false,
        }
    }
}

impl CannyConfig {
    /// Checks the thresholds and returns them in magnitude units (squared for L2), as OpenCV
    /// computes them. Unlike OpenCV, `low > high` is an error rather than a silent swap.
    pub fn integer_thresholds(&self) -> Result<(i32, i32)> {
        for (name, v) in [("low threshold", self.low), ("high threshold", self.high)] {
            if !v.is_finite() || v < 0.0 {
                return Err(Error::param(name, format!("{v} (must be finite and >= 0)")));
            }
        }
        if self.low > self.high {
            return Err(Error::param(
                "low threshold",
                format!("{} is above the high threshold {}", self.low, self.high),
            ));
        }
        let conv = |t: f32| -> i32 {
            let t = t as f64;
            if self.l2 {
                let t = t.min(32767.0);
                (t * t).floor() as i32
            } else {
                t.min(i32::MAX as f64).floor() as i32
            }
        };
        Ok((conv(self.low), conv(self.high)))
    }
}

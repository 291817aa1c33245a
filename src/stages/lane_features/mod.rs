//! `lane_features`: the RGBA bird's-eye frame to a gray mask of lane-marking features
//! (255 = feature, else 0), robust to yellow paint on light concrete and to shadows.
//!
//! Design (integer arithmetic only, so the GPU and the CPU twin agree bit for bit):
//! - Two paint channels per pixel: **white** `W = min(r, g, b)` (bright in every channel) and
//!   **yellow** `Y = max(min(r, g) - b, 0)` (red and green well above blue). Gray luma loses
//!   yellow paint on light concrete (both near 170); `Y` keeps it (about 100 against 5).
//! - A **horizontal contrast test** per channel: the pixel's value must be at least `min` and
//!   exceed the mean of a window of `side_window_px` pixels on each side by `margin`, each window
//!   starting `stripe_max_px` pixels away from the pixel. Paint is a narrow bright stripe (at most
//!   `stripe_max_px` wide in the bird's-eye view), so both windows lie on the road beside it;
//!   concrete, asphalt and shadows are wide, so at least one window lies on the same surface, and
//!   a shadow's edge is brighter than one side only. Means are compared as sums
//!   (`C * win >= S + margin * win`), so nothing is rounded. A pixel needs both windows inside
//!   its row (a band `stripe_max_px + side_window_px - 1` wide at each side is never a feature).
//! - A pixel is a feature when either channel passes.
//! - With `thin` (the default), only the centre of each horizontal run of features is kept (both
//!   middle pixels of an even run: one alone would put every even stripe half a pixel left, a
//!   bias the lane fit would inherit), and a pixel whose run extends more than `stripe_max_px`
//!   to either side is dropped: one or two points per stripe and row, so the compacted list of a frame
//!   stays small (the lane finder reads at most 16384 points, 64 KiB) and the fit is not biased
//!   by the stripe's width.

pub mod cpu;
pub mod gpu;

use crate::error::{Error, Result};

/// shaders/lane_features.wgsl with shaders/paint.wgsl appended (`paint_of`, shared by the two).
pub const SHADER: &str = concat!(
    include_str!("../../../shaders/lane_features.wgsl"),
    "\n",
    include_str!("../../../shaders/paint.wgsl")
);

/// Largest `stripe_max_px` and `side_window_px` (the shader loads a halo of `stripe_max_px +
/// side_window_px <= 128` pixels of paint beyond its feature bits, and `stripe_max_px + 1 <= 96` of
/// feature bits beyond its segment).
pub const MAX_WINDOW_PX: u32 = 64;

/// Threshold and contrast margin of one paint channel (0..=255 levels).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct PaintThreshold {
    /// The channel value must be at least this.
    pub min: u8,
    /// ... and above the mean of each side window by at least this (>= 1).
    pub margin: u8,
}

/// Configuration of the lane-feature stage. Build it with [`LaneFeatureConfig::new`] (or
/// [`Default`]); both twins check it again before running.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct LaneFeatureConfig {
    /// Widest paint stripe accepted, in bird's-eye pixels; the distance from a pixel to the inner
    /// edge of each side window (1..=64).
    pub stripe_max_px: u32,
    /// Width of each side window (1..=64).
    pub side_window_px: u32,
    pub white: PaintThreshold,
    pub yellow: PaintThreshold,
    /// Keep only the centre pixel of each horizontal run of features.
    pub thin: bool,
}

impl Default for LaneFeatureConfig {
    /// Tuned on the Udacity bird's-eye view (1280x720, about 0.6 cm a pixel across: lines are
    /// 15 to 30 pixels wide), the TuSimple frames and the solidWhiteRight video.
    fn default() -> Self {
        Self {
            stripe_max_px: 32,
            side_window_px: 16,
            white: PaintThreshold {
                min: 120,
                margin: 35,
            },
            yellow: PaintThreshold {
                min: 40,
                margin: 30,
            },
            thin: true,
        }
    }
}

impl LaneFeatureConfig {
    pub fn new(
        stripe_max_px: u32,
        side_window_px: u32,
        white: PaintThreshold,
        yellow: PaintThreshold,
        thin: bool,
    ) -> Result<Self> {
        let config = Self {
            stripe_max_px,
            side_window_px,
            white,
            yellow,
            thin,
        };
        config.check()?;
        Ok(config)
    }

    /// The default thresholds with the windows scaled to a bird's-eye view in which the widest
    /// marking is `stripe_max_px` wide.
    pub fn for_stripe_width(stripe_max_px: u32) -> Result<Self> {
        let d = Self::default();
        Self::new(
            stripe_max_px,
            (stripe_max_px / 2).clamp(4, MAX_WINDOW_PX),
            d.white,
            d.yellow,
            d.thin,
        )
    }

    pub fn check(&self) -> Result<()> {
        for (name, v) in [
            ("lane feature stripe_max_px", self.stripe_max_px),
            ("lane feature side_window_px", self.side_window_px),
        ] {
            if v == 0 || v > MAX_WINDOW_PX {
                return Err(Error::param(
                    name,
                    format!("{v} (must be 1..={MAX_WINDOW_PX})"),
                ));
            }
        }
        for (name, t) in [
            ("lane feature white margin", self.white),
            ("lane feature yellow margin", self.yellow),
        ] {
            if t.margin == 0 {
                return Err(Error::param(
                    name,
                    "0 (must be at least 1: flat road would pass)",
                ));
            }
        }
        Ok(())
    }
}

/// White and yellow paint channels of one RGBA pixel, as the shader computes them.
#[inline]
pub fn paint(r: u8, g: u8, b: u8) -> (u32, u32) {
    let rg = r.min(g);
    (rg.min(b) as u32, rg.saturating_sub(b) as u32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_is_validated() {
        let d = LaneFeatureConfig::default();
        assert!(d.check().is_ok());
        assert!(LaneFeatureConfig::new(0, 8, d.white, d.yellow, true).is_err());
        assert!(LaneFeatureConfig::new(65, 8, d.white, d.yellow, true).is_err());
        assert!(LaneFeatureConfig::new(8, 0, d.white, d.yellow, true).is_err());
        let flat = PaintThreshold { min: 0, margin: 0 };
        assert!(LaneFeatureConfig::new(8, 8, flat, d.yellow, true).is_err());
        assert!(LaneFeatureConfig::for_stripe_width(12).is_ok());
    }

    #[test]
    fn paint_channels() {
        // Yellow paint, light concrete, white paint, asphalt.
        assert_eq!(paint(220, 180, 60), (60, 120));
        assert_eq!(paint(170, 168, 165), (165, 3));
        assert_eq!(paint(230, 230, 235), (230, 0));
        assert_eq!(paint(60, 60, 70), (60, 0));
    }
}

//! `histogram`: per-column count of pixels brighter than a threshold over a row range
//! `[y0, y1)`: with an edge map and threshold 0 it counts edge pixels, the start of the
//! sliding-window lane search (the two peaks are the lane bases). One invocation a column on
//! the GPU (no atomics, so the counts are the CPU twin's exactly); `width` words come back.

pub mod cpu;
pub mod gpu;

use crate::error::{Error, Result};

pub const SHADER: &str = include_str!("../../../shaders/histogram.wgsl");

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HistogramConfig {
    /// First row counted.
    pub y0: u32,
    /// One past the last row counted.
    pub y1: u32,
    /// A pixel counts when its value is above this.
    pub threshold: u8,
}

impl HistogramConfig {
    /// The lower half of an image (where the lane bases are), counting any non-zero pixel.
    pub fn lower_half(height: u32) -> Self {
        Self {
            y0: height / 2,
            y1: height,
            threshold: 0,
        }
    }

    pub fn check(&self, height: u32) -> Result<()> {
        if self.y0 >= self.y1 || self.y1 > height {
            return Err(Error::param(
                "row range",
                format!(
                    "[{}, {}) (must be non-empty and within 0..{height})",
                    self.y0, self.y1
                ),
            ));
        }
        Ok(())
    }
}

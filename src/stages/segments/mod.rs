//! `segments`: line segments like `cv2.HoughLinesP(edges, rho, theta, threshold,
//! minLineLength, maxLineGap)`, from the edge pixel list (CPU; the list may come from the GPU's
//! edge compaction, sorted back to raster order).
//!
//! Algorithm (OpenCV's progressive probabilistic Hough, reproduced step for step, including
//! its random generator, so the segments are OpenCV's own): edge pixels are drawn in a
//! pseudo-random order (`cv::RNG` multiply-with-carry seeded with `u64::MAX`, draw
//! `uniform(0, count)`, swap-remove). Each drawn pixel still unused votes in an
//! accumulator that holds only the pixels drawn so far; when its best angle bin exceeds
//! `threshold`, the line through the pixel at that angle is walked both ways in 16.16 fixed
//! point along its major axis, bridging at most `max_gap` missing pixels. The walk's ends make
//! a segment when `|dx| >= min_length || |dy| >= min_length`. The walked pixels are cleared
//! from the mask, and, for a kept segment, their votes removed, so no pixel serves twice.
//! Being sequential by nature, this stage stays on the CPU; the GPU supplies the edge list.

pub mod cpu;
pub mod gpu;

use crate::error::{Error, Result};
use crate::stages::hough::HoughConfig;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentConfig {
    pub hough: HoughConfig,
    /// Shortest segment kept, along its major axis (pixels).
    pub min_length: f32,
    /// Longest run of missing pixels bridged inside one segment.
    pub max_gap: f32,
}

impl Default for SegmentConfig {
    fn default() -> Self {
        Self {
            hough: HoughConfig {
                threshold: 50,
                ..HoughConfig::default()
            },
            min_length: 50.0,
            max_gap: 10.0,
        }
    }
}

impl SegmentConfig {
    pub fn check(&self) -> Result<()> {
        if !(self.min_length.is_finite() && self.min_length >= 0.0) {
            return Err(Error::param(
                "min_length",
                format!("{} (must be >= 0)", self.min_length),
            ));
        }
        if !(self.max_gap.is_finite() && self.max_gap >= 0.0) {
            return Err(Error::param(
                "max_gap",
                format!("{} (must be >= 0)", self.max_gap),
            ));
        }
        Ok(())
    }
}

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Segment {
    pub x1: f32,
    pub y1: f32,
    pub x2: f32,
    pub y2: f32,
}

impl Segment {
    pub fn length(&self) -> f32 {
        (self.x2 - self.x1).hypot(self.y2 - self.y1)
    }
}

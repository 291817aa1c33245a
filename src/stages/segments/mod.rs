//! `segments`: line segments like `cv2.HoughLinesP(edges, rho, theta, threshold,
//! minLineLength, maxLineGap)`, found deterministically from the standard Hough peaks and the
//! edge pixels (OpenCV's method draws random seeds instead; the dominant segments agree).
//!
//! Algorithm ([`cpu::segments_from_lines`]): peaks are taken strongest first. For a peak
//! `(rho, theta)` the line is walked one pixel at a time along its major axis (x when it is
//! closer to horizontal, else y); at each step the edge pixels not yet used within
//! [`BAND`] pixels of the line (across it) count as a hit. Hits closer than `max_gap + 1` steps
//! chain into a run. A run becomes a segment when its extent along the major axis reaches
//! `min_length` (OpenCV's test: `|dx| >= min_length || |dy| >= min_length`), and its pixels
//! are then used up, so weaker neighbouring peaks cannot report the same pixels again (OpenCV
//! removes them from the mask and the accumulator). A peak whose unused pixels no longer
//! exceed the threshold is skipped, as OpenCV skips a seed whose bin fell below it. Ends are
//! the first and last hit pixels of the run (their mean position across the band).

pub mod cpu;
// pub mod gpu;

use crate::error::{Error, Result};
use crate::stages::hough::HoughParams;

/// Half-width, in pixels across the line, of the band whose pixels a peak line collects.
pub const BAND: f32 = 1.0;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentParams {
    pub hough: HoughParams,
    /// Shortest segment kept, along its major axis (pixels).
    pub min_length: f32,
    /// Longest run of missing pixels bridged inside one segment.
    pub max_gap: f32,
}

impl Default for SegmentParams {
    fn default() -> Self {
        Self {
            hough: HoughParams {
                threshold: 50,
                ..HoughParams::default()
            },
            min_length: 50.0,
            max_gap: 10.0,
        }
    }
}

impl SegmentParams {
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

//! Calibration from the scene (vanishing points of lane markings and vertical edges, plus the
//! camera height), metric measurements on the road, and a synthetic road-scene renderer with
//! ground truth.
//!
//! # Frames, angle order and signs (also in `docs/conventions.md`)
//! - Image: u right, v down, pixel centres at integer coordinates (OpenCV).
//! - Camera: x right, y down, z forward along the optical axis.
//! - Road (ground) frame: X right, Y forward along the lane, Z up; the road is Z = 0 and the
//!   camera centre is at (0, 0, h).
//! - The rotation R maps road coordinates to camera coordinates (x_cam = R (X - C)). It is
//!   `R = R_roll(roll) · R_tilt(tilt) · R_pan(pan) · R0`, i.e. starting from a level camera
//!   looking along +Y (`R0`), the camera is first **panned** about the vertical, then **tilted**
//!   about its own x axis, then **rolled** about its own optical axis:
//!   - `R0 = [[1,0,0],[0,0,-1],[0,1,0]]` (camera x = X, camera y = -Z, camera z = Y);
//!   - `R_pan = [[cp,0,-sp],[0,1,0],[sp,0,cp]]`: **pan > 0 turns the camera to the right**, so
//!     the road's vanishing point moves left of the principal point;
//!   - `R_tilt = [[1,0,0],[0,ct,-st],[0,st,ct]]`: **tilt > 0 points the camera down**, so the
//!     horizon moves above the principal point;
//!   - `R_roll = [[cr,sr,0],[-sr,cr,0],[0,0,1]]`: **roll > 0 turns the camera clockwise about
//!     its optical axis as seen from behind it** (its right side goes down), so the horizon
//!     appears rotated counter-clockwise on the screen (rising to the right).
//!
//! Pixel coordinates given to the geometry (vanishing points, lines, the homographies) are
//! *undistorted* (ideal pinhole) pixels unless a function says it takes recorded pixels.

pub mod auto;
pub mod builtin;
pub mod drive;
pub mod imu_csv;
pub mod measure;
pub mod pose;
pub mod rng;
pub mod synth;
pub mod vanishing;
pub mod vp_calibration;

pub use pose::{Pose, RoadCamera};

/// Everything that can go wrong in scene calibration and measurement.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("need at least {needed} {kind} lines, got {got}")]
    TooFewLines {
        kind: &'static str,
        needed: usize,
        got: usize,
    },
    #[error("{kind} lines are parallel in the image: their vanishing point is at infinity")]
    ParallelLines { kind: &'static str },
    #[error(
        "degenerate line {index} of the {kind} lines: its two points coincide or are not finite"
    )]
    DegenerateLine { kind: &'static str, index: usize },
    #[error("inconsistent vanishing points: a1*a2 + b1*b2 = {value:.3} must be negative for a real focal length (road and vertical directions cannot be orthogonal)")]
    NoRealFocalLength { value: f64 },
    #[error("pixel ({u:.2}, {v:.2}) is at or above the horizon: its ray never meets the road")]
    AboveHorizon { u: f64, v: f64 },
    #[error("point is behind the camera")]
    BehindCamera,
    #[error("invalid {name}: {reason}")]
    InvalidParameter { name: &'static str, reason: String },
    #[error("RANSAC found no consensus among the {kind} lines ({inliers} inliers of {total})")]
    NoConsensus {
        kind: &'static str,
        inliers: usize,
        total: usize,
    },
    #[error("no frames to calibrate from")]
    NoFrames,
    /// Lines that do not pin a vanishing point down (all the same line, e.g. one line marked
    /// several times): any point on it would fit.
    #[error("the {kind} lines do not constrain a vanishing point: all {count} are the same line within {tolerance}")]
    Unconstrained {
        kind: &'static str,
        count: usize,
        tolerance: &'static str,
    },
    /// A calibration no road camera has, refused unless forced: what is wrong and what to give
    /// instead.
    #[error("implausible camera: {what}; {advice} (or force it with --accept)")]
    Implausible { what: String, advice: String },
    /// A measurement whose result is not a finite number (an absurd camera height, say).
    #[error("{quantity} is not finite ({value}): the camera ({camera}) is absurd")]
    NotFinite {
        quantity: &'static str,
        value: f64,
        camera: String,
    },
}

impl SceneError {
    pub fn param(name: &'static str, reason: impl Into<String>) -> Self {
        SceneError::InvalidParameter {
            name,
            reason: reason.into(),
        }
    }
}

/// Checks a value is finite (NaN and infinities name the parameter).
pub(crate) fn finite(name: &'static str, v: f64) -> Result<f64, SceneError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(SceneError::param(name, format!("{v} is not finite")))
    }
}

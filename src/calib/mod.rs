//! Checkerboard calibration without OpenCV: chessboard corners (ordered like
//! `findChessboardCorners`, refined like `cornerSubPix`), Zhang's closed form plus
//! Levenberg–Marquardt (like `calibrateCameraExtended`), stereo calibration and rectification
//! (like `stereoCalibrate` / `stereoRectify`), homographies (like `findHomography` /
//! `getPerspectiveTransform`) and OpenCV-compatible JSON / FileStorage YAML files.
//!
//! Conventions are OpenCV's (see `camera.rs`): pixel centres at integer coordinates, board
//! points (i, j, 0) * square with i along the pattern's width (fastest), j along its height.

// Numeric code indexes several arrays with one loop variable; iterators would hide that.
#![allow(clippy::needless_range_loop)]

pub mod chessboard;
pub mod dataset;
pub mod files;
pub mod homography;
pub mod intrinsics;
pub mod lm;
pub mod model;
pub mod overlay;
pub mod stereo;
pub mod stereo_set;
pub mod subpix;
pub mod zhang;

use std::fmt;

/// Number of inner corners per row (`cols`, OpenCV's pattern width) and per column (`rows`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pattern {
    pub cols: usize,
    pub rows: usize,
}

impl Pattern {
    pub fn new(cols: usize, rows: usize) -> Result<Self, CalibError> {
        if cols < 3 || rows < 3 {
            return Err(CalibError::Parameter {
                name: "pattern",
                reason: format!("{cols}x{rows}: need at least 3x3 inner corners"),
            });
        }
        if cols > 100 || rows > 100 {
            return Err(CalibError::Parameter {
                name: "pattern",
                reason: format!("{cols}x{rows}: at most 100 corners a side"),
            });
        }
        Ok(Self { cols, rows })
    }

    /// Parses `9x6`.
    pub fn parse(s: &str) -> Result<Self, CalibError> {
        let bad = || CalibError::Parameter {
            name: "pattern",
            reason: format!("expected COLSxROWS such as 9x6, got {s:?}"),
        };
        let (c, r) = s.split_once(['x', 'X']).ok_or_else(bad)?;
        let cols = c.trim().parse().map_err(|_| bad())?;
        let rows = r.trim().parse().map_err(|_| bad())?;
        Self::new(cols, rows)
    }

    pub fn count(&self) -> usize {
        self.cols * self.rows
    }

    /// Board points (i, j, 0) * square, i fastest: OpenCV's usual object points.
    pub fn object_points(&self, square: f64) -> Vec<[f64; 3]> {
        let mut pts = Vec::with_capacity(self.count());
        for j in 0..self.rows {
            for i in 0..self.cols {
                pts.push([i as f64 * square, j as f64 * square, 0.0]);
            }
        }
        pts
    }
}

impl fmt::Display for Pattern {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.cols, self.rows)
    }
}

/// Everything calibration can refuse, each naming the image, view or field at fault.
#[derive(Debug, thiserror::Error)]
pub enum CalibError {
    #[error("{image}: {reason}")]
    Board { image: String, reason: String },
    #[error("only {usable} usable view(s); calibration needs at least {needed}")]
    TooFewViews { usable: usize, needed: usize },
    #[error(
        "{image}: image is {width}x{height} but the set is {expected_width}x{expected_height}"
    )]
    ImageSize {
        image: String,
        width: u32,
        height: u32,
        expected_width: u32,
        expected_height: u32,
    },
    #[error("{left} left image(s) but {right} right image(s): the lists must pair up")]
    StereoListLength { left: usize, right: usize },
    #[error("view {view}: {image_points} image points for {object_points} board points")]
    PointCount {
        view: usize,
        image_points: usize,
        object_points: usize,
    },
    #[error("degenerate input: {0}")]
    Degenerate(String),
    #[error("invalid {name}: {reason}")]
    Parameter { name: &'static str, reason: String },
    #[error("{path}: field {field}: {reason}")]
    File {
        path: String,
        field: String,
        reason: String,
    },
    #[error("calibration failed: {0}")]
    Numerical(String),
    /// An iterative solver that hit its iteration cap (NaN, infinite or extreme input).
    #[error(
        "{what} did not converge within {iterations} iterations (extreme or non-finite input?)"
    )]
    NotConverged {
        what: &'static str,
        iterations: usize,
    },
}

/// Iteration cap of every SVD in calibration. nalgebra's `svd` iterates until convergence,
/// which extreme finite input (a focal length of 1e-300) never reaches; well-posed 9-column
/// systems converge in a few dozen sweeps.
pub const SVD_MAX_ITERATIONS: usize = 2000;

/// nalgebra's default SVD tolerance (what `svd()` uses).
pub(crate) const SVD_EPS: f64 = 5.0 * f64::EPSILON;

pub(crate) fn svd_failed(what: &'static str) -> CalibError {
    CalibError::NotConverged {
        what,
        iterations: SVD_MAX_ITERATIONS,
    }
}

pub type Result<T, E = CalibError> = std::result::Result<T, E>;

pub(crate) fn degenerate(msg: impl Into<String>) -> CalibError {
    CalibError::Degenerate(msg.into())
}

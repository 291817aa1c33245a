//! Automatic calibration (the paper's future work): detect segments in the front view, sort
//! them into lane-like and near-vertical lines, find both vanishing points by RANSAC and
//! calibrate with no manual marking; over a sequence, pool the lines for a refined estimate and
//! report the per-frame spread.
//!
//! The segment detector is a parameter ([`SegmentSource`]): the edge and Hough stages of the
//! crate, or anything else that returns `[x1, y1, x2, y2]` segments in undistorted pixels.

use serde::{Deserialize, Serialize};

use super::vanishing::{RansacParams, Segment};
use super::vp_calibration::{self, Calibration, CalibrationStats, Estimator, LineSet};
use super::SceneError;
use crate::error::Result;
use crate::frame::Gray8;

/// Finds line segments in a gray frame.
pub trait SegmentSource {
    fn segments(&self, frame: &Gray8) -> Result<Vec<Segment>>;
}

impl<F: Fn(&Gray8) -> Result<Vec<Segment>>> SegmentSource for F {
    fn segments(&self, frame: &Gray8) -> Result<Vec<Segment>> {
        self(frame)
    }
}

#[derive(Clone, Copy, Debug)]
pub struct AutoParams {
    /// Segments shorter than this (pixels) are ignored.
    pub min_length: f64,
    /// Near-vertical: within this angle of the image vertical (allows for roll).
    pub vertical_max_deg: f64,
    /// Lane-like: at least this far from the image horizontal ...
    pub lane_min_deg: f64,
    /// ... and from the image vertical.
    pub lane_from_vertical_min_deg: f64,
    /// Lane-like segments must have their midpoint below this fraction of the image height
    /// (the road is in the lower part of a front view).
    pub lane_below_fraction: f64,
    pub ransac: RansacParams,
}

impl Default for AutoParams {
    fn default() -> Self {
        Self {
            min_length: 25.0,
            vertical_max_deg: 8.0,
            lane_min_deg: 12.0,
            lane_from_vertical_min_deg: 12.0,
            lane_below_fraction: 0.35,
            ransac: RansacParams {
                max_angle: 0.6f64.to_radians(),
                iterations: 2000,
                min_inliers: 3,
                seed: 1,
            },
        }
    }
}

/// Sorts segments into lane-like and near-vertical ones.
pub fn classify(segs: &[Segment], image_size: [u32; 2], p: &AutoParams) -> LineSet {
    let mut out = LineSet {
        image_size,
        ..Default::default()
    };
    let h = image_size[1] as f64;
    for s in segs {
        if !s.iter().all(|v| v.is_finite()) {
            continue;
        }
        let (dx, dy) = (s[2] - s[0], s[3] - s[1]);
        let len = dx.hypot(dy);
        if len < p.min_length {
            continue;
        }
        // Angle from the image horizontal, 0..90 degrees.
        let a = dy.abs().atan2(dx.abs()).to_degrees();
        if 90.0 - a <= p.vertical_max_deg {
            out.vertical.push(*s);
        } else if a >= p.lane_min_deg
            && 90.0 - a >= p.lane_from_vertical_min_deg
            && 0.5 * (s[1] + s[3]) >= p.lane_below_fraction * h
        {
            out.road.push(*s);
        }
    }
    out
}

/// One frame's automatic result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AutoFrame {
    pub calibration: Calibration,
    pub lines: LineSet,
    pub road_inliers: usize,
    pub vertical_inliers: usize,
}

/// Calibrates one frame with no manual marking.
pub fn calibrate_frame(
    frame: &Gray8,
    source: &dyn SegmentSource,
    principal_point: Option<(f64, f64)>,
    height: f64,
    known_focal: Option<f64>,
    p: &AutoParams,
) -> Result<AutoFrame> {
    let segs = source.segments(frame)?;
    calibrate_segments(
        &segs,
        [frame.width, frame.height],
        principal_point,
        height,
        known_focal,
        p,
    )
}

/// Calibrates from already detected segments.
pub fn calibrate_segments(
    segs: &[Segment],
    image_size: [u32; 2],
    principal_point: Option<(f64, f64)>,
    height: f64,
    known_focal: Option<f64>,
    p: &AutoParams,
) -> Result<AutoFrame> {
    let lines = classify(segs, image_size, p);
    let est = Estimator::Ransac(p.ransac);
    let rv = vp_calibration::vanishing_point(&lines.road, &est, "lane-like")?;
    let vv = vp_calibration::vanishing_point(&lines.vertical, &est, "near-vertical")?;
    let pp = principal_point.unwrap_or((
        (image_size[0] as f64 - 1.0) / 2.0,
        (image_size[1] as f64 - 1.0) / 2.0,
    ));
    let calibration =
        vp_calibration::calibrate((rv.u, rv.v), (vv.u, vv.v), pp, height, known_focal)?;
    // Keep only the inlier lines, so a caller can pool them over frames.
    let inl = LineSet {
        image_size,
        road: rv.inliers.iter().map(|&i| lines.road[i]).collect(),
        vertical: vv.inliers.iter().map(|&i| lines.vertical[i]).collect(),
    };
    Ok(AutoFrame {
        calibration,
        road_inliers: inl.road.len(),
        vertical_inliers: inl.vertical.len(),
        lines: inl,
    })
}

/// A sequence's automatic result: the pooled estimate, and the per-frame spread.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AutoSequence {
    /// From the inlier lines of every frame together (the refined estimate).
    pub pooled: Calibration,
    /// Mean and standard deviation of the frames that calibrated.
    pub stats: CalibrationStats,
    /// Frames that failed, with the reason.
    pub failed: Vec<(usize, String)>,
}

/// Calibrates each frame's segments, then pools the inlier lines of all frames.
pub fn calibrate_sequence(
    frames: &[(Vec<Segment>, [u32; 2])],
    principal_point: Option<(f64, f64)>,
    height: f64,
    known_focal: Option<f64>,
    p: &AutoParams,
) -> Result<AutoSequence> {
    if frames.is_empty() {
        return Err(SceneError::NoFrames.into());
    }
    let mut ok = Vec::new();
    let mut failed = Vec::new();
    for (k, (segs, size)) in frames.iter().enumerate() {
        match calibrate_segments(segs, *size, principal_point, height, known_focal, p) {
            Ok(r) => ok.push(r),
            Err(e) => failed.push((k, e.to_string())),
        }
    }
    if ok.is_empty() {
        let why = failed.first().map(|f| f.1.clone()).unwrap_or_default();
        return Err(
            SceneError::param("frames", format!("no frame calibrated (first: {why})")).into(),
        );
    }
    let sets: Vec<LineSet> = ok.iter().map(|r| r.lines.clone()).collect();
    // The pooled inliers already agree; least squares on all of them.
    let pooled = vp_calibration::calibrate_pooled(
        &sets,
        principal_point,
        height,
        known_focal,
        &Estimator::LeastSquares,
    )?;
    let stats = vp_calibration::statistics(&ok.iter().map(|r| r.calibration).collect::<Vec<_>>())?;
    Ok(AutoSequence {
        pooled,
        stats,
        failed,
    })
}

//! Calibration from two vanishing points (Xu & Wang 2012): the road's (lane markings) and the
//! vertical one (poles, building and vehicle edges), the principal point and the camera height
//! give the focal length, roll, tilt and pan.
//!
//! With (a1, b1), (a2, b2) the two points relative to the principal point and square pixels,
//! the road and vertical directions are orthogonal: `a1 a2 + b1 b2 + f² = 0`. The road direction
//! in the camera is `r = normalize(a1, b1, f)` (the second column of R), up is
//! `n = ±normalize(a2, b2, f)` with the sign that points up in the image (the third column), and
//! the first column is `r × n`; the angles follow from R (see [`Pose::angles_from_rotation`]).

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use super::pose::{Pose, RoadCamera};
use super::vanishing::{self, RansacParams, Segment, VanishingPoint};
use super::{finite, SceneError};
use crate::error::{Error, Result};

/// Hand-marked (or detected) lines of one frame: `lines.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LineSet {
    pub image_size: [u32; 2],
    /// Segments along the road (lane markings, road edges), undistorted pixels.
    pub road: Vec<Segment>,
    /// Segments of vertical edges (poles, buildings, vehicles), undistorted pixels.
    pub vertical: Vec<Segment>,
}

/// The result of calibrating one frame (or a pooled sequence).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    pub focal: f64,
    pub principal_point: [f64; 2],
    pub pose: Pose,
    pub road_vp: [f64; 2],
    pub vertical_vp: [f64; 2],
}

impl Calibration {
    pub fn camera(&self) -> Result<RoadCamera> {
        let [cx, cy] = self.principal_point;
        RoadCamera::pinhole(self.focal, cx, cy, self.pose)
    }
}

/// Focal length, roll, tilt and pan from the two vanishing points. With `known_focal` (e.g. a
/// checkerboard calibration) only the vertical point's *direction* is used, which is far better
/// conditioned when the camera is nearly level (the vertical point is then very far away).
pub fn calibrate(
    road_vp: (f64, f64),
    vertical_vp: (f64, f64),
    principal_point: (f64, f64),
    height: f64,
    known_focal: Option<f64>,
) -> Result<Calibration> {
    for (n, v) in [
        ("road vanishing point", road_vp.0),
        ("road vanishing point", road_vp.1),
        ("vertical vanishing point", vertical_vp.0),
        ("vertical vanishing point", vertical_vp.1),
        ("principal point", principal_point.0),
        ("principal point", principal_point.1),
        ("height", height),
    ] {
        finite(n, v)?;
    }
    if height <= 0.0 {
        return Err(SceneError::param("height", format!("{height} m: must be positive")).into());
    }
    let (a1, b1) = (road_vp.0 - principal_point.0, road_vp.1 - principal_point.1);
    let (a2, b2) = (
        vertical_vp.0 - principal_point.0,
        vertical_vp.1 - principal_point.1,
    );
    let f = match known_focal {
        Some(f) => {
            if !(f.is_finite() && f > 0.0) {
                return Err(
                    SceneError::param("focal length", format!("{f}: must be positive")).into(),
                );
            }
            f
        }
        None => {
            let s = a1 * a2 + b1 * b2;
            if s >= 0.0 {
                return Err(SceneError::NoRealFocalLength { value: s }.into());
            }
            (-s).sqrt()
        }
    };
    let r = Vector3::new(a1, b1, f).normalize();
    let mut n = Vector3::new(a2, b2, f).normalize();
    if n.y > 0.0 {
        n = -n;
    }
    // Exactly orthogonal when f came from the constraint; with a known f, keep r (the road
    // point is the better measured one) and take n's component orthogonal to it.
    let n = (n - n.dot(&r) * r).normalize();
    if !n.iter().all(|v| v.is_finite()) {
        return Err(
            SceneError::param("vanishing points", "road and vertical points coincide").into(),
        );
    }
    let x = r.cross(&n);
    let mut rot = Matrix3::zeros();
    rot.set_column(0, &x);
    rot.set_column(1, &r);
    rot.set_column(2, &n);
    let pose = Pose::from_rotation(&rot, height)?;
    Ok(Calibration {
        focal: f,
        principal_point: [principal_point.0, principal_point.1],
        pose,
        road_vp: [road_vp.0, road_vp.1],
        vertical_vp: [vertical_vp.0, vertical_vp.1],
    })
}

/// How the vanishing points are estimated from the lines.
#[derive(Clone, Copy, Debug, Default)]
pub enum Estimator {
    /// Weighted least squares on every line (hand-marked lines).
    #[default]
    LeastSquares,
    /// RANSAC, then least squares on the inliers (detected lines).
    Ransac(RansacParams),
}

pub fn vanishing_point(
    segs: &[Segment],
    est: &Estimator,
    kind: &'static str,
) -> Result<VanishingPoint> {
    super::vanishing::require_two_lines(segs.len(), kind)?;
    match est {
        Estimator::LeastSquares => vanishing::least_squares(segs, None, kind),
        Estimator::Ransac(p) => vanishing::ransac(segs, p, kind),
    }
}

/// Calibrates one frame's lines. The principal point defaults to the image centre
/// ((w - 1) / 2, (h - 1) / 2 with pixel centres at integers).
pub fn calibrate_lines(
    lines: &LineSet,
    principal_point: Option<(f64, f64)>,
    height: f64,
    known_focal: Option<f64>,
    est: &Estimator,
) -> Result<Calibration> {
    calibrate_pooled(
        std::slice::from_ref(lines),
        principal_point,
        height,
        known_focal,
        est,
    )
}

/// Calibrates a sequence from a fixed camera by pooling every frame's lines into one estimate
/// of each vanishing point (better than averaging per-frame results: the far vertical point of a
/// nearly level camera makes single-frame focal lengths heavy-tailed).
pub fn calibrate_pooled(
    frames: &[LineSet],
    principal_point: Option<(f64, f64)>,
    height: f64,
    known_focal: Option<f64>,
    est: &Estimator,
) -> Result<Calibration> {
    // The cheapest mistake to name first.
    if !(height.is_finite() && height > 0.0) {
        return Err(SceneError::param(
            "height",
            format!("{height} m: must be a positive distance"),
        )
        .into());
    }
    let first = frames.first().ok_or(SceneError::NoFrames)?;
    let [w, h] = first.image_size;
    if frames.iter().any(|f| f.image_size != first.image_size) {
        return Err(
            SceneError::param("image_size", "frames of different sizes cannot be pooled").into(),
        );
    }
    let pp = match principal_point {
        Some(p) => p,
        None => {
            if w == 0 || h == 0 {
                return Err(
                    SceneError::param("image_size", "zero; give the principal point").into(),
                );
            }
            ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0)
        }
    };
    let road: Vec<Segment> = frames.iter().flat_map(|f| f.road.iter().copied()).collect();
    let vertical: Vec<Segment> = frames
        .iter()
        .flat_map(|f| f.vertical.iter().copied())
        .collect();
    let rv = vanishing_point(&road, est, "road")?;
    let vv = vertical_point(&vertical, est, "vertical", pp, known_focal)?;
    calibrate((rv.u, rv.v), vv, pp, height, known_focal)
}

/// The vertical vanishing point; with the focal length known, lines that are parallel in the
/// image (a level camera) are accepted too: only the direction is needed then, and the point is
/// placed at a numerically infinite distance along the lines' mean direction.
pub fn vertical_point(
    segs: &[Segment],
    est: &Estimator,
    kind: &'static str,
    principal_point: (f64, f64),
    known_focal: Option<f64>,
) -> Result<(f64, f64)> {
    match vanishing_point(segs, est, kind) {
        Ok(v) => Ok((v.u, v.v)),
        Err(Error::Scene(SceneError::ParallelLines { .. })) if known_focal.is_some() => {
            let (mut dx, mut dy) = (0.0, 0.0);
            for s in segs {
                // Every direction pointing up the image, weighted by its length.
                let (mut x, mut y) = (s[2] - s[0], s[3] - s[1]);
                if y > 0.0 {
                    (x, y) = (-x, -y);
                }
                dx += x;
                dy += y;
            }
            let n = dx.hypot(dy);
            if n.is_nan() || n <= 0.0 {
                return Err(SceneError::DegenerateLine { kind, index: 0 }.into());
            }
            Ok((
                principal_point.0 + 1e12 * dx / n,
                principal_point.1 + 1e12 * dy / n,
            ))
        }
        Err(e) => Err(e),
    }
}

/// Mean and standard deviation of a parameter over frames.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    pub mean: f64,
    pub std: f64,
}

/// Per-frame spread of a calibration (the paper's table 1): focal length in pixels and the
/// angles in degrees.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationStats {
    pub frames: usize,
    pub focal: MeanStd,
    pub roll_deg: MeanStd,
    pub tilt_deg: MeanStd,
    pub pan_deg: MeanStd,
}

fn mean_std(v: &[f64]) -> MeanStd {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    MeanStd {
        mean,
        std: var.sqrt(),
    }
}

pub fn statistics(cals: &[Calibration]) -> Result<CalibrationStats> {
    if cals.is_empty() {
        return Err(SceneError::NoFrames.into());
    }
    let pick = |g: &dyn Fn(&Calibration) -> f64| mean_std(&cals.iter().map(g).collect::<Vec<_>>());
    Ok(CalibrationStats {
        frames: cals.len(),
        focal: pick(&|c| c.focal),
        roll_deg: pick(&|c| c.pose.roll.to_degrees()),
        tilt_deg: pick(&|c| c.pose.tilt.to_degrees()),
        pan_deg: pick(&|c| c.pose.pan.to_degrees()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_vanishing_points_give_the_exact_camera() {
        for &(f, r, t, p) in &[(2244.18, -1.899, -0.672, 2.424), (700.0, 1.0, 8.0, -3.0)] {
            let pose = Pose::from_degrees(r, t, p, 1.28);
            let cam = RoadCamera::pinhole(f, 320.0, 240.0, pose).unwrap();
            let road = cam.project_ideal(Vector3::new(0.0, 1e12, 1.28)).unwrap();
            let up = cam.rotation * Vector3::new(0.0, 0.0, 1.0);
            let k = cam.k_matrix() * up;
            let vert = (k.x / k.z, k.y / k.z);
            let c = calibrate(road, vert, (320.0, 240.0), 1.28, None).unwrap();
            assert!((c.focal - f).abs() < 1e-6 * f, "{} vs {f}", c.focal);
            let [rr, tt, pp] = c.pose.degrees();
            assert!((rr - r).abs() < 1e-6 && (tt - t).abs() < 1e-6 && (pp - p).abs() < 1e-6);
        }
    }

    #[test]
    fn inconsistent_points_have_no_focal_length() {
        // Both points on the same side of the principal point: a1 a2 + b1 b2 > 0.
        let e = calibrate((330.0, 200.0), (340.0, -5000.0), (320.0, 240.0), 1.2, None).unwrap_err();
        assert!(
            e.to_string().contains("no real focal") || e.to_string().contains("real focal"),
            "{e}"
        );
    }
}

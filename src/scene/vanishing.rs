//! Vanishing points from image line segments: the intersection of two lines, the weighted
//! least-squares point of many, and RANSAC when some lines are outliers.
//!
//! Segments are `[x1, y1, x2, y2]` in undistorted pixels. Lines are homogeneous `(a, b, c)`
//! with `a² + b² = 1`, so `a u + b v + c` is the signed distance of a pixel to the line.

use nalgebra::{DMatrix, Vector3};
use serde::{Deserialize, Serialize};

use super::rng::Rng;
use super::SceneError;
use crate::error::Result;

pub type Segment = [f64; 4];

/// A vanishing point, finite (the caller gets an error for one at infinity).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VanishingPoint {
    pub u: f64,
    pub v: f64,
    /// Indices (into the given segments) of the lines used for the final estimate.
    pub inliers: Vec<usize>,
    /// Root mean square angle (radians) between each used segment and the direction from its
    /// midpoint to the point.
    pub rms_angle: f64,
}

/// The homogeneous line through a segment, normalized so `a² + b² = 1`.
pub fn line_of(seg: &Segment, kind: &'static str, index: usize) -> Result<Vector3<f64>> {
    if seg.iter().any(|v| !v.is_finite()) {
        return Err(SceneError::DegenerateLine { kind, index }.into());
    }
    let p = Vector3::new(seg[0], seg[1], 1.0);
    let q = Vector3::new(seg[2], seg[3], 1.0);
    let l = p.cross(&q);
    let n = l.x.hypot(l.y);
    if n < 1e-9 {
        return Err(SceneError::DegenerateLine { kind, index }.into());
    }
    Ok(l / n)
}

fn length(s: &Segment) -> f64 {
    (s[2] - s[0]).hypot(s[3] - s[1])
}

/// Angle between a segment and the direction from its midpoint to the homogeneous point `h`
/// (works for points at infinity too), in [0, pi/2].
pub fn angle_to(s: &Segment, h: &Vector3<f64>) -> f64 {
    let (mx, my) = (0.5 * (s[0] + s[2]), 0.5 * (s[1] + s[3]));
    let (dx, dy) = (h.x - mx * h.z, h.y - my * h.z);
    let (sx, sy) = (s[2] - s[0], s[3] - s[1]);
    let cross = sx * dy - sy * dx;
    let dot = sx * dx + sy * dy;
    let a = cross.abs().atan2(dot.abs());
    if a.is_finite() {
        a
    } else {
        std::f64::consts::FRAC_PI_2
    }
}

/// Rejects a homogeneous point at (or numerically at) infinity.
fn finite_point(h: &Vector3<f64>, scale: f64, kind: &'static str) -> Result<(f64, f64)> {
    // Beyond 1e7 image sizes from the lines the point is indistinguishable from infinity.
    if h.z.abs() * 1e7 * scale <= h.xy().norm() || h.z == 0.0 {
        return Err(SceneError::ParallelLines { kind }.into());
    }
    Ok((h.x / h.z, h.y / h.z))
}

/// Intersection of two lines.
pub fn intersect(a: &Segment, b: &Segment, kind: &'static str) -> Result<(f64, f64)> {
    let la = line_of(a, kind, 0)?;
    let lb = line_of(b, kind, 1)?;
    let h = la.cross(&lb);
    let scale = length(a).max(length(b)).max(1.0);
    let (mx, my) = (0.5 * (a[0] + a[2]), 0.5 * (a[1] + a[3]));
    // Measure "infinitely far" from the segments, not from the image origin.
    let rel = Vector3::new(h.x - mx * h.z, h.y - my * h.z, h.z);
    finite_point(&rel, scale, kind)?;
    Ok((h.x / h.z, h.y / h.z))
}

/// Weighted least-squares vanishing point of two or more lines: the unit homogeneous point
/// minimizing `sum w_i (l_i · p)²` (smallest singular vector), on coordinates centred and scaled
/// to the segments for conditioning, reweighted twice so that each line counts by how well its
/// segment pins down a far point (`w = L² / (L² + 4 d²)`, L its length, d its distance to the
/// point). `weights` (default: all 1) multiply those.
pub fn least_squares(
    segs: &[Segment],
    weights: Option<&[f64]>,
    kind: &'static str,
) -> Result<VanishingPoint> {
    let all: Vec<usize> = (0..segs.len()).collect();
    least_squares_subset(segs, &all, weights, kind)
}

/// A vanishing point needs at least two lines of its kind.
pub(crate) fn require_two_lines(count: usize, kind: &'static str) -> Result<()> {
    if count < 2 {
        return Err(SceneError::TooFewLines {
            kind,
            needed: 2,
            got: count,
        }
        .into());
    }
    Ok(())
}

fn least_squares_subset(
    segs: &[Segment],
    idx: &[usize],
    weights: Option<&[f64]>,
    kind: &'static str,
) -> Result<VanishingPoint> {
    require_two_lines(idx.len(), kind)?;
    if let Some(w) = weights {
        if w.len() != segs.len() || w.iter().any(|v| !v.is_finite() || *v < 0.0) {
            return Err(SceneError::param(
                "line weights",
                "one finite, non-negative weight per line",
            )
            .into());
        }
    }
    // Normalize: centre on the segments' midpoints, scale by their mean spread.
    let n = idx.len() as f64;
    let (mut cx, mut cy) = (0.0, 0.0);
    for &i in idx {
        let s = &segs[i];
        line_of(s, kind, i)?;
        cx += 0.5 * (s[0] + s[2]) / n;
        cy += 0.5 * (s[1] + s[3]) / n;
    }
    let mut scale = 0.0;
    for &i in idx {
        let s = &segs[i];
        scale += ((s[0] - cx).hypot(s[1] - cy) + (s[2] - cx).hypot(s[3] - cy)) / (2.0 * n);
    }
    let scale = scale.max(1.0);
    check_distinct(segs, idx, kind)?;
    let norm_seg = |s: &Segment| -> Segment {
        [
            (s[0] - cx) / scale,
            (s[1] - cy) / scale,
            (s[2] - cx) / scale,
            (s[3] - cy) / scale,
        ]
    };
    let nsegs: Vec<Segment> = idx.iter().map(|&i| norm_seg(&segs[i])).collect();
    let lines: Vec<Vector3<f64>> = nsegs
        .iter()
        .zip(idx)
        .map(|(s, &i)| line_of(s, kind, i))
        .collect::<Result<_>>()?;
    let base_w: Vec<f64> = idx.iter().map(|&i| weights.map_or(1.0, |w| w[i])).collect();

    let solve = |w: &[f64]| -> Vector3<f64> {
        let mut a = DMatrix::<f64>::zeros(lines.len(), 3);
        for (r, (l, wi)) in lines.iter().zip(w).enumerate() {
            let s = wi.sqrt();
            a[(r, 0)] = s * l.x;
            a[(r, 1)] = s * l.y;
            a[(r, 2)] = s * l.z;
        }
        // Smallest eigenvector of A^T A (3x3) is the smallest right singular vector of A.
        let ata = a.transpose() * &a;
        let eig = nalgebra::SymmetricEigen::new(ata);
        let mut k = 0;
        for j in 1..3 {
            if eig.eigenvalues[j] < eig.eigenvalues[k] {
                k = j;
            }
        }
        let v = eig.eigenvectors.column(k);
        Vector3::new(v[0], v[1], v[2])
    };

    let mut w = base_w.clone();
    let mut h = solve(&w);
    for _ in 0..2 {
        for (j, s) in nsegs.iter().enumerate() {
            let l2 = length(s).powi(2);
            let (mx, my) = (0.5 * (s[0] + s[2]), 0.5 * (s[1] + s[3]));
            let d2 = if h.z.abs() > 1e-12 {
                (h.x / h.z - mx).powi(2) + (h.y / h.z - my).powi(2)
            } else {
                1e24
            };
            w[j] = base_w[j] * l2 / (l2 + 4.0 * d2);
        }
        let wmax = w.iter().cloned().fold(0.0, f64::max);
        if wmax <= 0.0 {
            break;
        }
        for wj in w.iter_mut() {
            *wj /= wmax;
        }
        h = solve(&w);
    }
    let (un, vn) = finite_point(&h, 1.0, kind)?;
    let rms = (nsegs.iter().map(|s| angle_to(s, &h).powi(2)).sum::<f64>() / n).sqrt();
    Ok(VanishingPoint {
        u: un * scale + cx,
        v: vn * scale + cy,
        inliers: idx.to_vec(),
        rms_angle: rms,
    })
}

/// Two lines are "the same" when their directions differ by less than this (radians) ...
const SAME_LINE_ANGLE: f64 = 1e-3;
/// ... and each endpoint of one lies within this distance (pixels) of the other.
const SAME_LINE_DISTANCE: f64 = 0.5;

/// Refuses a set of lines that are all one line (within 0.06 degrees and half a pixel): any
/// point along it fits them equally, so a vanishing point from them would be arbitrary.
fn check_distinct(segs: &[Segment], idx: &[usize], kind: &'static str) -> Result<()> {
    let Some(&first) = idx.first() else {
        return Ok(());
    };
    let l0 = line_of(&segs[first], kind, first)?;
    let d0 = (
        segs[first][2] - segs[first][0],
        segs[first][3] - segs[first][1],
    );
    let n0 = d0.0.hypot(d0.1);
    for &i in &idx[1..] {
        let s = &segs[i];
        let d = (s[2] - s[0], s[3] - s[1]);
        let sin = (d0.0 * d.1 - d0.1 * d.0).abs() / (n0 * d.0.hypot(d.1));
        let dist = |x: f64, y: f64| (l0.x * x + l0.y * y + l0.z).abs();
        if sin > SAME_LINE_ANGLE.sin()
            || dist(s[0], s[1]) > SAME_LINE_DISTANCE
            || dist(s[2], s[3]) > SAME_LINE_DISTANCE
        {
            return Ok(());
        }
    }
    Err(SceneError::Unconstrained {
        kind,
        count: idx.len(),
        tolerance: "0.06 degrees and 0.5 px",
    }
    .into())
}

/// RANSAC settings.
#[derive(Clone, Copy, Debug)]
pub struct RansacConfig {
    /// A line is an inlier when it points at the candidate within this angle (radians).
    pub max_angle: f64,
    /// Random pairs tried when there are too many lines to try every pair.
    pub iterations: usize,
    pub min_inliers: usize,
    pub seed: u64,
    /// Weight each inlier by its length in the final least squares (on top of the geometric
    /// reweighting): right for segments fitted to all their edge pixels, whose direction is
    /// known the better the longer they are (variance ~ 1/L³); hand-marked lines, whose error
    /// is in their two endpoints only, want `false`.
    pub weight_by_length: bool,
}

impl Default for RansacConfig {
    fn default() -> Self {
        Self {
            max_angle: 1.0f64.to_radians(),
            iterations: 1000,
            min_inliers: 2,
            seed: 1,
            weight_by_length: false,
        }
    }
}

/// Robust vanishing point: the pair of lines whose intersection most lines point at (ties go to
/// the longer total length of inliers), then least squares on those inliers, repeated once with
/// the inliers of the refined point.
pub fn ransac(
    segs: &[Segment],
    params: &RansacConfig,
    kind: &'static str,
) -> Result<VanishingPoint> {
    require_two_lines(segs.len(), kind)?;
    if !(params.max_angle > 0.0 && params.max_angle.is_finite()) {
        return Err(SceneError::param("RANSAC max_angle", "must be a positive angle").into());
    }
    let lines: Vec<Vector3<f64>> = segs
        .iter()
        .enumerate()
        .map(|(i, s)| line_of(s, kind, i))
        .collect::<Result<_>>()?;
    let n = segs.len();
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    if n * (n - 1) / 2 <= params.iterations {
        for i in 0..n {
            for j in i + 1..n {
                pairs.push((i, j));
            }
        }
    } else {
        let mut rng = Rng::new(params.seed);
        for _ in 0..params.iterations {
            let i = rng.below(n);
            let j = rng.below(n);
            if i != j {
                pairs.push((i, j));
            }
        }
    }
    let inliers_of = |h: &Vector3<f64>| -> (Vec<usize>, f64) {
        let mut idx = Vec::new();
        let mut score = 0.0;
        for (k, s) in segs.iter().enumerate() {
            if angle_to(s, h) <= params.max_angle {
                idx.push(k);
                score += length(s);
            }
        }
        (idx, score)
    };
    let mut best: Option<(Vec<usize>, f64)> = None;
    for (i, j) in pairs {
        let h = lines[i].cross(&lines[j]);
        if h.norm() < 1e-12 {
            continue;
        }
        let (idx, score) = inliers_of(&h);
        if best.as_ref().is_none_or(|b| score > b.1) {
            best = Some((idx, score));
        }
    }
    let (idx, _) = best.unwrap_or_default();
    if idx.len() < params.min_inliers.max(2) {
        return Err(SceneError::NoConsensus {
            kind,
            inliers: idx.len(),
            total: n,
        }
        .into());
    }
    let lengths: Vec<f64> = segs.iter().map(length).collect();
    let w = params.weight_by_length.then_some(lengths.as_slice());
    let vp = least_squares_subset(segs, &idx, w, kind)?;
    let h = Vector3::new(vp.u, vp.v, 1.0);
    let (idx2, _) = inliers_of(&h);
    if idx2.len() >= 2 && idx2 != idx {
        return least_squares_subset(segs, &idx2, w, kind);
    }
    Ok(vp)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_lines_meet_at_their_intersection() {
        let (u, v) = intersect(&[0.0, 0.0, 10.0, 10.0], &[0.0, 20.0, 10.0, 10.0], "road").unwrap();
        assert!((u - 10.0).abs() < 1e-9 && (v - 10.0).abs() < 1e-9);
    }

    #[test]
    fn lanes_of_the_udacity_reference_meet_at_its_vanishing_point() {
        // The src quadrilateral of opencv_ref's bird's-eye view: (642.8, 416.2).
        let l = [585.0, 455.0, 190.0, 720.0];
        let r = [705.0, 455.0, 1130.0, 720.0];
        let (u, v) = intersect(&l, &r, "road").unwrap();
        assert!(
            (u - 642.8).abs() < 0.05 && (v - 416.2).abs() < 0.05,
            "{u} {v}"
        );
    }

    #[test]
    fn parallel_lines_are_an_error() {
        let e = intersect(&[0.0, 0.0, 10.0, 0.0], &[0.0, 5.0, 10.0, 5.0], "road").unwrap_err();
        assert!(e.to_string().contains("parallel"), "{e}");
        let e = least_squares(
            &[
                [0.0, 0.0, 0.0, 10.0],
                [5.0, 0.0, 5.0, 10.0],
                [9.0, 3.0, 9.0, 30.0],
            ],
            None,
            "vertical",
        )
        .unwrap_err();
        assert!(e.to_string().contains("parallel"), "{e}");
    }

    #[test]
    fn ransac_ignores_outliers() {
        let vp = (300.0, 200.0);
        let mut segs = Vec::new();
        for k in 0..8 {
            let x = 50.0 + 60.0 * k as f64;
            let (ex, ey) = (x, 600.0);
            let t = 0.4;
            segs.push([ex, ey, ex + t * (vp.0 - ex), ey + t * (vp.1 - ey)]);
        }
        segs.push([0.0, 0.0, 100.0, 3.0]);
        segs.push([500.0, 100.0, 520.0, 400.0]);
        let r = ransac(&segs, &RansacConfig::default(), "road").unwrap();
        assert!((r.u - vp.0).abs() < 1e-6 && (r.v - vp.1).abs() < 1e-6);
        assert_eq!(r.inliers.len(), 8);
    }
}

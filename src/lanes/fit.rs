//! Second-order polynomial fits `x = a·y² + b·y + c` and their conversion to road metres.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use super::BevGeometry;

/// `a·y² + b·y + c`.
#[inline]
pub fn eval(fit: &[f64; 3], y: f64) -> f64 {
    (fit[0] * y + fit[1]) * y + fit[2]
}

/// The pixel fit in road metres (exact: the pixel-to-metre map is affine in each axis).
/// With `y_px = r - y_m/sy` and `x_m = sx·(x_px - c0)`:
/// `A = sx·a/sy²`, `B = -sx·(2a·r + b)/sy`, `C = sx·(a·r² + b·r + c - c0)`.
pub fn fit_to_metres(fit_px: &[f64; 3], g: &BevGeometry) -> [f64; 3] {
    let [a, b, _] = *fit_px;
    let (sx, sy, r) = (g.metres_per_px_x, g.metres_per_px_y, g.car_row);
    [
        sx * a / (sy * sy),
        -sx * (2.0 * a * r + b) / sy,
        sx * (eval(fit_px, r) - g.car_column),
    ]
}

/// Least-squares fit of `x` on `y` (quadratic or linear), rows scaled by `scale` for
/// conditioning. `None` when the system is singular.
pub(crate) fn least_squares(
    points: &[(f64, f64)],
    quadratic: bool,
    scale: f64,
) -> Option<[f64; 3]> {
    if points.len() < 3 {
        return None;
    }
    if quadratic {
        let mut m = Matrix3::<f64>::zeros();
        let mut v = Vector3::<f64>::zeros();
        for &(x, y) in points {
            let t = y / scale;
            let basis = Vector3::new(t * t, t, 1.0);
            m += basis * basis.transpose();
            v += basis * x;
        }
        let s = m.lu().solve(&v)?;
        let fit = [s[0] / (scale * scale), s[1] / scale, s[2]];
        fit.iter().all(|c| c.is_finite()).then_some(fit)
    } else {
        let n = points.len() as f64;
        let (mut st, mut stt, mut sx, mut stx) = (0.0, 0.0, 0.0, 0.0);
        for &(x, y) in points {
            let t = y / scale;
            st += t;
            stt += t * t;
            sx += x;
            stx += t * x;
        }
        let det = n * stt - st * st;
        if det.abs() < 1e-12 * n * n {
            return None;
        }
        let b = (n * stx - st * sx) / det;
        let c = (sx - b * st) / n;
        let fit = [0.0, b / scale, c];
        fit.iter().all(|c| c.is_finite()).then_some(fit)
    }
}

/// Least-squares fit of two lines sharing their curvature: `x = a·y² + b_l·y + c_l` through
/// `left` and `x = a·y² + b_r·y + c_r` through `right` (rows scaled by `scale`). The lines of
/// a lane bend together, so the line with more paint (a solid line) carries the curvature of
/// one with little (a few dashes), while each keeps its own heading and offset (a bird's-eye
/// view from an inexact homography splays parallel lines). `None` when singular.
pub(crate) fn shared_curvature(
    left: &[(f64, f64)],
    right: &[(f64, f64)],
    scale: f64,
) -> Option<[[f64; 3]; 2]> {
    if left.len() < 2 || right.len() < 2 {
        return None;
    }
    let mut m = SMatrix::<f64, 5, 5>::zeros();
    let mut v = SVector::<f64, 5>::zeros();
    for (points, side) in [(left, 0), (right, 1)] {
        for &(x, y) in points {
            let t = y / scale;
            let mut basis = SVector::<f64, 5>::zeros();
            basis[0] = t * t;
            basis[1 + 2 * side] = t;
            basis[2 + 2 * side] = 1.0;
            m += basis * basis.transpose();
            v += basis * x;
        }
    }
    let s = m.lu().solve(&v)?;
    let a = s[0] / (scale * scale);
    let fits = [[a, s[1] / scale, s[2]], [a, s[3] / scale, s[4]]];
    fits.iter().flatten().all(|c| c.is_finite()).then_some(fits)
}

/// Root-mean-square residual of a fit over the points.
pub(crate) fn rms(points: &[(f64, f64)], fit: &[f64; 3]) -> f64 {
    if points.is_empty() {
        return 0.0;
    }
    let ss: f64 = points
        .iter()
        .map(|&(x, y)| (x - eval(fit, y)).powi(2))
        .sum();
    (ss / points.len() as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadratic_is_recovered_and_metres_agree() {
        let truth = [2e-4, -0.3, 400.0];
        let pts: Vec<(f64, f64)> = (0..720)
            .step_by(7)
            .map(|y| (eval(&truth, y as f64), y as f64))
            .collect();
        let fit = least_squares(&pts, true, 720.0).unwrap();
        for (a, b) in fit.iter().zip(&truth) {
            assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{fit:?}");
        }
        let g = BevGeometry::new(1280, 720, 0.01, 0.04, 640.0, 719.5).unwrap();
        let m = fit_to_metres(&fit, &g);
        for row in [0.0, 200.0, 719.5, 800.0] {
            let x_m = g.x_m(eval(&fit, row));
            assert!((eval(&m, g.y_m(row)) - x_m).abs() < 1e-9, "row {row}");
        }
    }

    #[test]
    fn shared_curvature_recovers_both_lines() {
        let (l, r) = ([2e-4, -0.3, 400.0], [2e-4, -0.1, 900.0]);
        let pts = |f: [f64; 3], step: usize| -> Vec<(f64, f64)> {
            (0..720)
                .step_by(step)
                .map(|y| (eval(&f, y as f64), y as f64))
                .collect()
        };
        // The right line: two short dashes only, which alone give no curvature.
        let right: Vec<_> = pts(r, 1)
            .into_iter()
            .filter(|p| (100.0..140.0).contains(&p.1) || (500.0..540.0).contains(&p.1))
            .collect();
        let [fl, fr] = shared_curvature(&pts(l, 3), &right, 720.0).unwrap();
        for (got, want) in fl.iter().zip(&l).chain(fr.iter().zip(&r)) {
            assert!(
                (got - want).abs() <= 1e-8 * want.abs().max(1.0),
                "{fl:?} {fr:?}"
            );
        }
        assert!(shared_curvature(&pts(l, 3), &right[..1], 720.0).is_none());
    }

    #[test]
    fn linear_fit() {
        let pts: Vec<(f64, f64)> = (0..50).map(|y| (3.0 + 0.5 * y as f64, y as f64)).collect();
        let fit = least_squares(&pts, false, 50.0).unwrap();
        assert!(fit[0] == 0.0 && (fit[1] - 0.5).abs() < 1e-12 && (fit[2] - 3.0).abs() < 1e-9);
    }
}

//! Initial guesses for the optimizer: Zhang's closed form for K from the views' homographies
//! (zero skew), and each view's pose from its homography once K is known.

use nalgebra::{DMatrix, Matrix3, Vector3};

use super::homography::{dlt, from_matrix, refine, to_matrix};
use super::model::Pose;
use super::{degenerate, CalibError, Result};
use crate::camera::Lens;

fn v_ij(h: &Matrix3<f64>, i: usize, j: usize) -> [f64; 6] {
    let (hi, hj) = (h.column(i), h.column(j));
    [
        hi[0] * hj[0],
        hi[0] * hj[1] + hi[1] * hj[0],
        hi[1] * hj[1],
        hi[2] * hj[0] + hi[0] * hj[2],
        hi[2] * hj[1] + hi[1] * hj[2],
        hi[2] * hj[2],
    ]
}

/// Homography from the board plane (x, y) to pixels, refined on the reprojection error.
pub fn board_homography(object: &[[f64; 3]], image: &[[f64; 2]]) -> Result<Matrix3<f64>> {
    let src: Vec<[f64; 2]> = object.iter().map(|p| [p[0], p[1]]).collect();
    let h = dlt(&src, image)?;
    Ok(to_matrix(&refine(&from_matrix(&h), &src, image)))
}

/// Zhang's closed form for K with zero skew. Falls back to OpenCV's initialization (principal
/// point at the image centre, focal lengths by least squares) when the closed form is not a
/// valid camera, as happens with few views or strong distortion.
pub fn initial_camera_matrix(
    homographies: &[Matrix3<f64>],
    image_size: [u32; 2],
) -> Result<Matrix3<f64>> {
    let centre = [
        (image_size[0] as f64 - 1.0) * 0.5,
        (image_size[1] as f64 - 1.0) * 0.5,
    ];
    if let Some(k) = zhang(homographies) {
        let (fx, fy, cx, cy) = (k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)]);
        let w = image_size[0] as f64;
        let h = image_size[1] as f64;
        let plausible = fx > 0.0
            && fy > 0.0
            && (fx / fy - 1.0).abs() < 0.5
            && (cx - centre[0]).abs() < 0.25 * w
            && (cy - centre[1]).abs() < 0.25 * h;
        if plausible {
            return Ok(k);
        }
    }
    centred_focal(homographies, centre)
}

fn zhang(homographies: &[Matrix3<f64>]) -> Option<Matrix3<f64>> {
    if homographies.len() < 2 {
        return None;
    }
    let n = homographies.len();
    let mut v = DMatrix::<f64>::zeros(2 * n + 1, 6);
    for (k, hraw) in homographies.iter().enumerate() {
        let h = hraw / hraw.norm();
        let v12 = v_ij(&h, 0, 1);
        let v11 = v_ij(&h, 0, 0);
        let v22 = v_ij(&h, 1, 1);
        for c in 0..6 {
            v[(2 * k, c)] = v12[c];
            v[(2 * k + 1, c)] = v11[c] - v22[c];
        }
    }
    // Zero skew: B12 = 0, weighted like the other rows.
    v[(2 * n, 1)] = 1.0;
    let svd = v.try_svd(false, true, super::SVD_EPS, super::SVD_MAX_ITERATIONS)?;
    let vt = svd.v_t?;
    let (imin, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .fold((0, f64::MAX), |b, (i, &s)| if s < b.1 { (i, s) } else { b });
    let b = vt.row(imin);
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    if den.abs() < 1e-300 || b11.abs() < 1e-300 {
        return None;
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let a2 = lambda / b11;
    let bb2 = lambda * b11 / den;
    if !(a2 > 0.0 && bb2 > 0.0) {
        return None;
    }
    let alpha = a2.sqrt();
    let beta = bb2.sqrt();
    let u0 = -b13 * alpha * alpha / lambda;
    let k = Matrix3::new(alpha, 0.0, u0, 0.0, beta, v0, 0.0, 0.0, 1.0);
    k.iter().all(|x| x.is_finite()).then_some(k)
}

/// OpenCV's `initIntrinsicParams2D`: principal point at the centre, fx and fy from the
/// orthogonality constraints by linear least squares.
fn centred_focal(homographies: &[Matrix3<f64>], centre: [f64; 2]) -> Result<Matrix3<f64>> {
    let n = homographies.len();
    let mut a = DMatrix::<f64>::zeros(2 * n, 2);
    let mut b = nalgebra::DVector::<f64>::zeros(2 * n);
    let t = Matrix3::new(1.0, 0.0, -centre[0], 0.0, 1.0, -centre[1], 0.0, 0.0, 1.0);
    for (i, h0) in homographies.iter().enumerate() {
        let h = t * h0;
        let mut cols = [Vector3::zeros(); 4];
        let h1 = h.column(0).into_owned();
        let h2 = h.column(1).into_owned();
        cols[0] = h1;
        cols[1] = h2;
        cols[2] = (h1 + h2) * 0.5;
        cols[3] = (h1 - h2) * 0.5;
        for c in cols.iter_mut() {
            let nrm = c.norm();
            if nrm > 0.0 {
                *c /= nrm;
            }
        }
        let (p, q, r, s) = (cols[0], cols[1], cols[2], cols[3]);
        a[(2 * i, 0)] = p.x * q.x;
        a[(2 * i, 1)] = p.y * q.y;
        b[2 * i] = -p.z * q.z;
        a[(2 * i + 1, 0)] = r.x * s.x;
        a[(2 * i + 1, 1)] = r.y * s.y;
        b[2 * i + 1] = -r.z * s.z;
    }
    let f = a
        .try_svd(true, true, super::SVD_EPS, super::SVD_MAX_ITERATIONS)
        .ok_or_else(|| super::svd_failed("SVD of the focal-length system"))?
        .solve(&b, 1e-14)
        .map_err(|e| CalibError::Numerical(e.to_string()))?;
    if !(f[0] > 0.0 && f[1] > 0.0) {
        return Err(degenerate(
            "the views do not determine a focal length (boards parallel to the image?)",
        ));
    }
    let (fx, fy) = ((1.0 / f[0]).sqrt(), (1.0 / f[1]).sqrt());
    Ok(Matrix3::new(
        fx, 0.0, centre[0], 0.0, fy, centre[1], 0.0, 0.0, 1.0,
    ))
}

/// A view's pose from its board-to-pixel homography given the lens (points undistorted first).
pub fn initial_pose(lens: &Lens, object: &[[f64; 3]], image: &[[f64; 2]]) -> Result<Pose> {
    let normalized: Vec<[f64; 2]> = image
        .iter()
        .map(|p| {
            let yd = (p[1] - lens.cy()) / lens.fy();
            let xd = (p[0] - lens.cx()) / lens.fx();
            let (x, y) = lens.dist.undistort(xd, yd);
            [x, y]
        })
        .collect();
    let src: Vec<[f64; 2]> = object.iter().map(|p| [p[0], p[1]]).collect();
    let h = to_matrix(&refine(
        &from_matrix(&dlt(&src, &normalized)?),
        &src,
        &normalized,
    ));
    let h1 = h.column(0).into_owned();
    let h2 = h.column(1).into_owned();
    let h3 = h.column(2).into_owned();
    let mut scale = 2.0 / (h1.norm() + h2.norm());
    if h3.z * scale < 0.0 {
        scale = -scale;
    }
    let r1 = h1 * scale;
    let r2 = h2 * scale;
    let r3 = r1.cross(&r2);
    let m = Matrix3::from_columns(&[r1, r2, r3]);
    if m.iter().any(|v| !v.is_finite()) {
        return Err(degenerate(
            "the view's homography is not finite (extreme camera matrix?)",
        ));
    }
    let svd = m
        .try_svd(true, true, super::SVD_EPS, super::SVD_MAX_ITERATIONS)
        .ok_or_else(|| super::svd_failed("SVD of a view's rotation"))?;
    let (u, vt) = (
        svd.u
            .ok_or_else(|| CalibError::Numerical("pose SVD".into()))?,
        svd.v_t
            .ok_or_else(|| CalibError::Numerical("pose SVD".into()))?,
    );
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        r = -r;
    }
    Ok(Pose::from_rt(&r, &(h3 * scale)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::model::{project, rodrigues, Intrinsics};
    use crate::calib::Pattern;

    #[test]
    fn closed_form_recovers_k_from_exact_views() {
        let lens = Lens {
            k: [[800.0, 0.0, 330.0], [0.0, 790.0, 245.0], [0.0, 0.0, 1.0]],
            dist: Default::default(),
        };
        let intr = Intrinsics::from_lens(&lens);
        let obj = Pattern::new(9, 6).unwrap().object_points(1.0);
        let hs: Vec<Matrix3<f64>> = [
            [0.4, 0.1, 0.0],
            [-0.3, 0.35, 0.1],
            [0.2, -0.4, -0.2],
            [-0.35, -0.2, 0.3],
        ]
        .iter()
        .map(|rv| {
            let r = rodrigues(rv);
            let t = Vector3::new(-4.0, -2.5, 14.0) - r * Vector3::new(0.0, 0.0, 0.0);
            let pose = Pose::from_rt(&r, &t);
            let img: Vec<[f64; 2]> = obj
                .iter()
                .map(|x| project(&intr, &pose, x).unwrap())
                .collect();
            board_homography(&obj, &img).unwrap()
        })
        .collect();
        let k = zhang(&hs).unwrap();
        for (got, want) in [
            (k[(0, 0)], 800.0),
            (k[(1, 1)], 790.0),
            (k[(0, 2)], 330.0),
            (k[(1, 2)], 245.0),
        ] {
            assert!((got - want).abs() < 1e-6 * want, "{got} vs {want}");
        }
        let k2 = initial_camera_matrix(&hs, [660, 490]).unwrap();
        assert!(
            (k2[(0, 2)] - 330.0).abs() < 1e-6,
            "closed form kept when plausible"
        );
    }
}

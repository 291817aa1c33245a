//! Plane-to-plane homographies: the exact four-point solution (like `getPerspectiveTransform`),
//! the normalized DLT, RANSAC with a pixel threshold and a Levenberg–Marquardt refinement of
//! the forward reprojection error (like `findHomography`). Only nalgebra is needed, so the GPU
//! warp can use it too.

use nalgebra::{DMatrix, Matrix3, SMatrix, SVector, Vector3};

use super::{degenerate, Result};

pub type Mat3 = [[f64; 3]; 3];

/// A fitted homography: `h` maps source pixels to destination pixels, normalized so h33 = 1.
#[derive(Clone, Debug, PartialEq)]
pub struct HomographyFit {
    pub h: Mat3,
    /// Which pairs are inliers (all true without RANSAC).
    pub inliers: Vec<bool>,
    pub n_inliers: usize,
    /// RMS forward reprojection error over the inliers, pixels.
    pub rms: f64,
}

pub fn to_matrix(h: &Mat3) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| h[r][c])
}

pub fn from_matrix(m: &Matrix3<f64>) -> Mat3 {
    let mut h = [[0.0; 3]; 3];
    for (r, row) in h.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    h
}

/// Applies `h` to a point; `None` when it maps to infinity.
#[inline]
pub fn apply(h: &Mat3, p: [f64; 2]) -> Option<[f64; 2]> {
    let w = h[2][0] * p[0] + h[2][1] * p[1] + h[2][2];
    if w.abs() < 1e-12 {
        return None;
    }
    Some([
        (h[0][0] * p[0] + h[0][1] * p[1] + h[0][2]) / w,
        (h[1][0] * p[0] + h[1][1] * p[1] + h[1][2]) / w,
    ])
}

fn check_finite(name: &str, pts: &[[f64; 2]]) -> Result<()> {
    if let Some(i) = pts
        .iter()
        .position(|p| !p[0].is_finite() || !p[1].is_finite())
    {
        return Err(degenerate(format!("{name} point {i} is not finite")));
    }
    Ok(())
}

fn cross(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn extent(pts: &[[f64; 2]]) -> f64 {
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for p in pts {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-300)
}

/// True when three of the four points are (nearly) on one line.
fn has_collinear_triple(p: &[[f64; 2]; 4]) -> bool {
    let s = extent(p);
    let tol = 1e-9 * s * s;
    (0..4).any(|skip| {
        let t: Vec<[f64; 2]> = (0..4).filter(|&i| i != skip).map(|i| p[i]).collect();
        cross(t[0], t[1], t[2]).abs() <= tol
    })
}

/// The exact homography through four point pairs (like `getPerspectiveTransform`).
pub fn four_point(src: &[[f64; 2]; 4], dst: &[[f64; 2]; 4]) -> Result<Mat3> {
    check_finite("source", src)?;
    check_finite("destination", dst)?;
    for (name, p) in [("source", src), ("destination", dst)] {
        if has_collinear_triple(p) {
            return Err(degenerate(format!(
                "three of the four {name} points are collinear or repeated"
            )));
        }
    }
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SVector::<f64, 8>::zeros();
    for i in 0..4 {
        let ([x, y], [u, v]) = (src[i], dst[i]);
        a.row_mut(i)
            .copy_from_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -x * u, -y * u]);
        a.row_mut(i + 4)
            .copy_from_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -x * v, -y * v]);
        b[i] = u;
        b[i + 4] = v;
    }
    let sol = a
        .lu()
        .solve(&b)
        .ok_or_else(|| degenerate("the four point pairs admit no homography"))?;
    let h = [
        [sol[0], sol[1], sol[2]],
        [sol[3], sol[4], sol[5]],
        [sol[6], sol[7], 1.0],
    ];
    if h.iter().flatten().any(|v| !v.is_finite()) {
        return Err(degenerate("the four point pairs admit no homography"));
    }
    Ok(h)
}

/// Hartley normalization: centroid to the origin, mean distance sqrt(2).
fn normalizer(pts: &[[f64; 2]]) -> Matrix3<f64> {
    let n = pts.len() as f64;
    let (mx, my) = pts
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p[0] / n, a.1 + p[1] / n));
    let md = pts
        .iter()
        .map(|p| ((p[0] - mx).powi(2) + (p[1] - my).powi(2)).sqrt())
        .sum::<f64>()
        / n;
    let s = if md > 1e-300 {
        std::f64::consts::SQRT_2 / md
    } else {
        1.0
    };
    Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0)
}

fn transform(t: &Matrix3<f64>, p: [f64; 2]) -> [f64; 2] {
    let v = t * Vector3::new(p[0], p[1], 1.0);
    [v.x / v.z, v.y / v.z]
}

/// Normalized DLT over all pairs (at least 4, not degenerate).
pub fn dlt(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<Matrix3<f64>> {
    let n = src.len();
    if n < 4 || dst.len() != n {
        return Err(degenerate(format!(
            "a homography needs at least 4 point pairs, got {} source and {} destination points",
            n,
            dst.len()
        )));
    }
    let ts = normalizer(src);
    let td = normalizer(dst);
    let rows = (2 * n).max(9);
    let mut a = DMatrix::<f64>::zeros(rows, 9);
    for i in 0..n {
        let [x, y] = transform(&ts, src[i]);
        let [u, v] = transform(&td, dst[i]);
        let r0 = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u];
        let r1 = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v];
        for c in 0..9 {
            a[(2 * i, c)] = r0[c];
            a[(2 * i + 1, c)] = r1[c];
        }
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(degenerate(
            "point coordinates too large or too close together for a homography",
        ));
    }
    let svd = a
        .try_svd(false, true, super::SVD_EPS, super::SVD_MAX_ITERATIONS)
        .ok_or_else(|| super::svd_failed("SVD of the homography's DLT system"))?;
    let vt = svd
        .v_t
        .ok_or_else(|| degenerate("SVD of the DLT system failed"))?;
    let sv = &svd.singular_values;
    let (imin, _) = sv
        .iter()
        .enumerate()
        .fold((0, f64::MAX), |b, (i, &s)| if s < b.1 { (i, s) } else { b });
    // Second smallest singular value near zero: the solution is not unique.
    let mut sorted: Vec<f64> = sv.iter().copied().collect();
    sorted.sort_by(|a, b| a.total_cmp(b));
    if sorted[1] <= 1e-10 * sorted[8].max(1e-300) {
        return Err(degenerate(
            "points are collinear or repeated: the homography is not determined",
        ));
    }
    let h = vt.row(imin);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let tdi = td
        .try_inverse()
        .ok_or_else(|| degenerate("destination points coincide"))?;
    let m = tdi * hn * ts;
    if m[(2, 2)].abs() < 1e-300 || m.iter().any(|v| !v.is_finite()) {
        return Err(degenerate("the homography maps the origin to infinity"));
    }
    Ok(m / m[(2, 2)])
}

fn sq_error(h: &Mat3, s: [f64; 2], d: [f64; 2]) -> f64 {
    match apply(h, s) {
        Some(p) => (p[0] - d[0]).powi(2) + (p[1] - d[1]).powi(2),
        None => f64::INFINITY,
    }
}

/// Refines h (h33 fixed at 1) by Levenberg–Marquardt on the forward reprojection error.
pub fn refine(h: &Mat3, src: &[[f64; 2]], dst: &[[f64; 2]]) -> Mat3 {
    let mut p = [
        h[0][0], h[0][1], h[0][2], h[1][0], h[1][1], h[1][2], h[2][0], h[2][1],
    ];
    let to_h = |p: &[f64; 8]| [[p[0], p[1], p[2]], [p[3], p[4], p[5]], [p[6], p[7], 1.0]];
    let cost = |p: &[f64; 8]| -> f64 {
        let hh = to_h(p);
        src.iter()
            .zip(dst)
            .map(|(s, d)| sq_error(&hh, *s, *d))
            .sum()
    };
    let mut err = cost(&p);
    let mut lambda = 1e-3;
    for _ in 0..30 {
        let mut jtj = SMatrix::<f64, 8, 8>::zeros();
        let mut jte = SVector::<f64, 8>::zeros();
        for (s, d) in src.iter().zip(dst) {
            let (x, y) = (s[0], s[1]);
            let w = p[6] * x + p[7] * y + 1.0;
            if w.abs() < 1e-12 {
                continue;
            }
            let iw = 1.0 / w;
            let u = (p[0] * x + p[1] * y + p[2]) * iw;
            let v = (p[3] * x + p[4] * y + p[5]) * iw;
            let ju = [x * iw, y * iw, iw, 0.0, 0.0, 0.0, -u * x * iw, -u * y * iw];
            let jv = [0.0, 0.0, 0.0, x * iw, y * iw, iw, -v * x * iw, -v * y * iw];
            let (eu, ev) = (u - d[0], v - d[1]);
            for a in 0..8 {
                jte[a] += ju[a] * eu + jv[a] * ev;
                for b in 0..8 {
                    jtj[(a, b)] += ju[a] * ju[b] + jv[a] * jv[b];
                }
            }
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut m = jtj;
            for a in 0..8 {
                m[(a, a)] *= 1.0 + lambda;
            }
            let Some(step) = m.cholesky().map(|c| c.solve(&jte)) else {
                lambda *= 10.0;
                continue;
            };
            let mut q = p;
            for a in 0..8 {
                q[a] -= step[a];
            }
            let e = cost(&q);
            if e < err {
                let rel = (err - e) / err.max(1e-300);
                p = q;
                err = e;
                lambda = (lambda * 0.1).max(1e-12);
                improved = rel > 1e-12;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    to_h(&p)
}

/// Small deterministic generator so RANSAC results are reproducible.
struct XorShift(u64);
impl XorShift {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

fn check_input(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Result<()> {
    if src.len() != dst.len() {
        return Err(degenerate(format!(
            "{} source points but {} destination points",
            src.len(),
            dst.len()
        )));
    }
    check_finite("source", src)?;
    check_finite("destination", dst)?;
    for (name, pts) in [("source", src), ("destination", dst)] {
        let mut distinct: Vec<[f64; 2]> = Vec::new();
        let tol = 1e-9 * extent(pts);
        for p in pts {
            if !distinct
                .iter()
                .any(|q| (q[0] - p[0]).abs() <= tol && (q[1] - p[1]).abs() <= tol)
            {
                distinct.push(*p);
            }
        }
        if distinct.len() < 4 {
            return Err(degenerate(format!(
                "only {} distinct {name} point(s) (duplicates removed); a homography needs 4",
                distinct.len()
            )));
        }
        // All points on one line: the 2x2 scatter matrix has rank 1.
        let n = distinct.len() as f64;
        let (mx, my) = distinct
            .iter()
            .fold((0.0, 0.0), |a, p| (a.0 + p[0] / n, a.1 + p[1] / n));
        let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
        for p in &distinct {
            let (dx, dy) = (p[0] - mx, p[1] - my);
            sxx += dx * dx;
            syy += dy * dy;
            sxy += dx * dy;
        }
        let tr = sxx + syy;
        let det = sxx * syy - sxy * sxy;
        if det <= 1e-12 * tr * tr {
            return Err(degenerate(format!("all {name} points are collinear")));
        }
    }
    Ok(())
}

/// `findHomography`: with `ransac_threshold` (pixels) RANSAC picks the inliers, otherwise all
/// pairs are used; then DLT on the inliers and LM refinement of their reprojection error.
pub fn find_homography(
    src: &[[f64; 2]],
    dst: &[[f64; 2]],
    ransac_threshold: Option<f64>,
) -> Result<HomographyFit> {
    check_input(src, dst)?;
    let n = src.len();
    let mut inliers = vec![true; n];
    if let Some(thr) = ransac_threshold {
        if !(thr > 0.0 && thr.is_finite()) {
            return Err(super::CalibError::Parameter {
                name: "ransac threshold",
                reason: format!("{thr}: must be a positive number of pixels"),
            });
        }
        if n > 4 {
            inliers = ransac(src, dst, thr)?;
        }
    }
    let (s_in, d_in): (Vec<[f64; 2]>, Vec<[f64; 2]>) = src
        .iter()
        .zip(dst)
        .zip(&inliers)
        .filter(|(_, &k)| k)
        .map(|((s, d), _)| (*s, *d))
        .unzip();
    let h0 = from_matrix(&dlt(&s_in, &d_in)?);
    let h = refine(&h0, &s_in, &d_in);
    let n_in = s_in.len();
    let sse: f64 = s_in
        .iter()
        .zip(&d_in)
        .map(|(s, d)| sq_error(&h, *s, *d))
        .sum();
    Ok(HomographyFit {
        h,
        n_inliers: n_in,
        inliers,
        rms: (sse / n_in as f64).sqrt(),
    })
}

fn ransac(src: &[[f64; 2]], dst: &[[f64; 2]], thr: f64) -> Result<Vec<bool>> {
    let n = src.len();
    let thr2 = thr * thr;
    let confidence: f64 = 0.995;
    let mut max_iters = 2000usize;
    let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
    let mut best: Option<(usize, f64, Vec<bool>)> = None;
    let mut iter = 0;
    while iter < max_iters {
        iter += 1;
        let mut idx = [0usize; 4];
        let mut ok = false;
        for _ in 0..100 {
            for k in 0..4 {
                idx[k] = rng.below(n);
            }
            let distinct = (0..4).all(|a| (a + 1..4).all(|b| idx[a] != idx[b]));
            if !distinct {
                continue;
            }
            let s = idx.map(|i| src[i]);
            let d = idx.map(|i| dst[i]);
            if !has_collinear_triple(&s) && !has_collinear_triple(&d) {
                ok = true;
                break;
            }
        }
        if !ok {
            continue;
        }
        let Ok(h) = four_point(&idx.map(|i| src[i]), &idx.map(|i| dst[i])) else {
            continue;
        };
        let mut mask = vec![false; n];
        let mut count = 0;
        let mut sse = 0.0;
        for i in 0..n {
            let e = sq_error(&h, src[i], dst[i]);
            if e <= thr2 {
                mask[i] = true;
                count += 1;
                sse += e;
            }
        }
        let better = match &best {
            None => count >= 4,
            Some((c, s, _)) => count > *c || (count == *c && sse < *s),
        };
        if better {
            // Local optimization: refit on the consensus set and recount while it grows.
            for _ in 0..4 {
                let (s_in, d_in): (Vec<[f64; 2]>, Vec<[f64; 2]>) = (0..n)
                    .filter(|&i| mask[i])
                    .map(|i| (src[i], dst[i]))
                    .unzip();
                let Ok(hm) = dlt(&s_in, &d_in) else { break };
                let h2 = refine(&from_matrix(&hm), &s_in, &d_in);
                let mut m2 = vec![false; n];
                let (mut c2, mut e2) = (0, 0.0);
                for i in 0..n {
                    let e = sq_error(&h2, src[i], dst[i]);
                    if e <= thr2 {
                        m2[i] = true;
                        c2 += 1;
                        e2 += e;
                    }
                }
                if c2 > count || (c2 == count && e2 < sse) {
                    mask = m2;
                    count = c2;
                    sse = e2;
                } else {
                    break;
                }
            }
        }
        if better {
            let eps = 1.0 - count as f64 / n as f64;
            let denom = (1.0 - (1.0 - eps).powi(4)).ln();
            if denom < 0.0 {
                let need = ((1.0 - confidence).ln() / denom).ceil();
                if need.is_finite() && need >= 0.0 {
                    max_iters = max_iters.min(need as usize);
                }
            } else {
                max_iters = 0;
            }
            best = Some((count, sse, mask));
        }
    }
    match best {
        Some((_, _, mask)) => Ok(mask),
        None => Err(degenerate(
            "RANSAC found no homography with 4 or more inliers",
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_point_is_exact() {
        let src = [[0.0, 0.0], [100.0, 0.0], [100.0, 80.0], [0.0, 80.0]];
        let dst = [[10.0, 20.0], [120.0, 15.0], [130.0, 110.0], [5.0, 95.0]];
        let h = four_point(&src, &dst).unwrap();
        for i in 0..4 {
            let p = apply(&h, src[i]).unwrap();
            assert!((p[0] - dst[i][0]).abs() < 1e-9 && (p[1] - dst[i][1]).abs() < 1e-9);
        }
    }
}

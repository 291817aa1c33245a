//! Stereo calibration (like `stereoCalibrate`), rectification (like `stereoRectify` with
//! CALIB_ZERO_DISPARITY) and the per-camera rectifying warp: undistortion and rectification
//! as one inverse map, ready for the GPU warp stage.

use nalgebra::{Matrix3, Vector3};

use super::intrinsics::{check_views, pose_at, View};
use super::lm::{self, Problem, Sink};
use super::model::{
    project_jacobian, project_jacobian_cam, rodrigues, rotation_derivatives, rvec_of, Intrinsics,
    Pose, PoseFrame, N_INTRINSICS,
};
use super::zhang::initial_pose;
use super::{CalibError, Result};
use crate::camera::Lens;
use crate::frame::Gray8;
use crate::stages::warp::{Border, WarpConfig};

pub type Mat3 = [[f64; 3]; 3];

fn to_arr(m: &Matrix3<f64>) -> Mat3 {
    let mut a = [[0.0; 3]; 3];
    for (r, row) in a.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    a
}

fn to_mat(a: &Mat3) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| a[r][c])
}

#[derive(Clone, Debug, PartialEq)]
pub struct StereoCalibration {
    pub left: Lens,
    pub right: Lens,
    pub image_size: [u32; 2],
    /// x_right = R x_left + T.
    pub r: Mat3,
    pub t: [f64; 3],
    pub e: Mat3,
    pub f: Mat3,
    /// sqrt(SSE over both cameras / (2 * points per camera)), OpenCV's stereo RMS.
    pub rms: f64,
    /// Per view pair: (left RMS, right RMS).
    pub per_view_rms: Vec<[f64; 2]>,
    pub left_poses: Vec<Pose>,
}

struct StereoProblem<'a> {
    left: &'a [View],
    right: &'a [View],
}

const OFF_REL: usize = 2 * N_INTRINSICS;
const OFF_POSES: usize = OFF_REL + 6;

fn intr_at(p: &[f64], off: usize) -> Intrinsics {
    let mut a = [0.0; N_INTRINSICS];
    a.copy_from_slice(&p[off..off + N_INTRINSICS]);
    Intrinsics(a)
}

impl Problem for StereoProblem<'_> {
    fn n_params(&self) -> usize {
        OFF_POSES + 6 * self.left.len()
    }

    fn structure(&self) -> (usize, usize) {
        (OFF_POSES, 6)
    }

    fn evaluate(&self, p: &[f64], sink: &mut Sink<'_>) -> bool {
        let il = intr_at(p, 0);
        let ir = intr_at(p, N_INTRINSICS);
        let rel = pose_at(p, OFF_REL);
        let rr = rel.rotation();
        let drr = rotation_derivatives(&rel.rvec);
        let tr = Vector3::from(rel.t);
        let mut d = [(0usize, 0.0, 0.0); N_INTRINSICS + 12];
        for (vi, (lv, rv)) in self.left.iter().zip(self.right).enumerate() {
            let off = OFF_POSES + 6 * vi;
            let frame = PoseFrame::new(&pose_at(p, off));
            for ((x, ol), or) in lv.object.iter().zip(&lv.image).zip(&rv.image) {
                let Some(j) = project_jacobian(&il, &frame, x) else {
                    return false;
                };
                for k in 0..N_INTRINSICS {
                    d[k] = (k, j.d_intr[0][k], j.d_intr[1][k]);
                }
                for k in 0..6 {
                    d[N_INTRINSICS + k] = (off + k, j.d_pose[0][k], j.d_pose[1][k]);
                }
                sink([j.uv[0] - ol[0], j.uv[1] - ol[1]], &d[..N_INTRINSICS + 6]);

                let xb = Vector3::from(*x);
                let xl = frame.r * xb + frame.t;
                let xr = rr * xl + tr;
                let Some(jr) = project_jacobian_cam(&ir, &xr) else {
                    return false;
                };
                let dot = |row: usize, v: &Vector3<f64>| {
                    jr.d_xcam[row][0] * v.x + jr.d_xcam[row][1] * v.y + jr.d_xcam[row][2] * v.z
                };
                for k in 0..N_INTRINSICS {
                    d[k] = (N_INTRINSICS + k, jr.d_intr[0][k], jr.d_intr[1][k]);
                }
                let mut n = N_INTRINSICS;
                for k in 0..3 {
                    let v = drr[k] * xl;
                    d[n] = (OFF_REL + k, dot(0, &v), dot(1, &v));
                    n += 1;
                }
                for k in 0..3 {
                    d[n] = (OFF_REL + 3 + k, jr.d_xcam[0][k], jr.d_xcam[1][k]);
                    n += 1;
                }
                // Left pose through the relative rotation.
                for k in 0..3 {
                    let v = rr * (frame.dr[k] * xb);
                    d[n] = (off + k, dot(0, &v), dot(1, &v));
                    n += 1;
                }
                for k in 0..3 {
                    let v = rr.column(k).into_owned();
                    d[n] = (off + 3 + k, dot(0, &v), dot(1, &v));
                    n += 1;
                }
                sink([jr.uv[0] - or[0], jr.uv[1] - or[1]], &d[..n]);
            }
        }
        true
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Pose of each view given a lens, refined on that view alone.
fn refined_poses(lens: &Lens, views: &[View]) -> Result<Vec<Pose>> {
    views
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let pose = initial_pose(lens, &v.object, &v.image)
                .map_err(|e| CalibError::Degenerate(format!("view {i}: {e}")))?;
            let sol = super::intrinsics::refine_pose(lens, &pose, v)?;
            Ok(sol)
        })
        .collect()
}

/// Stereo calibration from paired views of one board (the same corners in the same order in
/// both images of a pair). With `fix_intrinsics` the lenses stay as given, otherwise they are
/// refined jointly with R, T and the board poses.
pub fn stereo_calibrate(
    left_views: &[View],
    right_views: &[View],
    left: &Lens,
    right: &Lens,
    image_size: [u32; 2],
    fix_intrinsics: bool,
) -> Result<StereoCalibration> {
    if left_views.len() != right_views.len() {
        return Err(CalibError::StereoListLength {
            left: left_views.len(),
            right: right_views.len(),
        });
    }
    check_views(left_views)?;
    check_views(right_views)?;
    for (i, (l, r)) in left_views.iter().zip(right_views).enumerate() {
        if l.object != r.object {
            return Err(CalibError::PointCount {
                view: i,
                image_points: r.image.len(),
                object_points: l.object.len(),
            });
        }
    }
    let pair_gaps: Vec<f64> = left_views
        .iter()
        .zip(right_views)
        .filter_map(|(l, r)| super::intrinsics::view_distance(l, r))
        .collect();
    if pair_gaps.len() == left_views.len()
        && pair_gaps
            .iter()
            .all(|&d| d < super::intrinsics::DUPLICATE_VIEW_RMS_PX)
    {
        return Err(CalibError::Degenerate(format!(
            "the left and right photo of every pair show the board at the same pixels (largest \
             gap {:.3} px RMS): no baseline between the cameras (the same photos given for both?)",
            pair_gaps.iter().cloned().fold(0.0, f64::max)
        )));
    }
    let pl = refined_poses(left, left_views)?;
    let pr = refined_poses(right, right_views)?;
    let mut oms = [vec![], vec![], vec![]];
    let mut ts = [vec![], vec![], vec![]];
    for (a, b) in pl.iter().zip(&pr) {
        let r = b.rotation() * a.rotation().transpose();
        let t = Vector3::from(b.t) - r * Vector3::from(a.t);
        let om = rvec_of(&r);
        for k in 0..3 {
            oms[k].push(om[k]);
            ts[k].push(t[k]);
        }
    }
    let om: Vec<f64> = oms.into_iter().map(median).collect();
    let t0: Vec<f64> = ts.into_iter().map(median).collect();

    let mut params = Intrinsics::from_lens(left).0.to_vec();
    params.extend_from_slice(&Intrinsics::from_lens(right).0);
    params.extend_from_slice(&om);
    params.extend_from_slice(&t0);
    for p in &pl {
        params.extend_from_slice(&p.rvec);
        params.extend_from_slice(&p.t);
    }
    let problem = StereoProblem {
        left: left_views,
        right: right_views,
    };
    let n = problem.n_params();
    let mut mask = vec![true; n];
    if fix_intrinsics {
        mask[..OFF_REL].iter_mut().for_each(|m| *m = false);
    }
    let sol = lm::solve(&problem, params, &mask, 100)?;
    let p = &sol.params;
    let (il, ir) = (intr_at(p, 0), intr_at(p, N_INTRINSICS));
    if il.0.iter().chain(ir.0.iter()).any(|v| !v.is_finite()) {
        return Err(CalibError::Numerical("stereo optimizer diverged".into()));
    }
    let (left, right) = (il.lens(), ir.lens());
    let rel = pose_at(p, OFF_REL);
    let r = rel.rotation();
    let t = Vector3::from(rel.t);
    // A baseline that vanishes next to the board distance: the two cameras are one.
    let board_distance = median(
        (0..left_views.len())
            .map(|i| Vector3::from(pose_at(p, OFF_POSES + 6 * i).t).norm())
            .collect(),
    );
    if !t.iter().all(|v| v.is_finite()) || t.norm() <= MIN_BASELINE_RATIO * board_distance {
        return Err(CalibError::Degenerate(format!(
            "baseline |T| = {:.3e} for boards {board_distance:.3e} away (ratio under \
             {MIN_BASELINE_RATIO:e}): the two cameras see from the same place",
            t.norm()
        )));
    }
    let e = super::model::skew(&t) * r;
    let kl = to_mat(&left.k);
    let kr = to_mat(&right.k);
    let (Some(kli), Some(kri)) = (kl.try_inverse(), kr.try_inverse()) else {
        return Err(CalibError::Numerical("singular camera matrix".into()));
    };
    let mut f = kri.transpose() * e * kli;
    if f[(2, 2)].abs() > 1e-300 {
        f /= f[(2, 2)];
    }
    let left_poses: Vec<Pose> = (0..left_views.len())
        .map(|i| pose_at(p, OFF_POSES + 6 * i))
        .collect();
    let per_view_rms = left_views
        .iter()
        .zip(right_views)
        .zip(&left_poses)
        .map(|((lv, rv), pl)| {
            let rp = right_pose(pl, &r, &t);
            [
                super::intrinsics::view_rms(&left, pl, lv),
                super::intrinsics::view_rms(&right, &rp, rv),
            ]
        })
        .collect();
    let n_points = left_views.iter().map(|v| v.object.len()).sum::<usize>();
    Ok(StereoCalibration {
        left,
        right,
        image_size,
        r: to_arr(&r),
        t: [t.x, t.y, t.z],
        e: to_arr(&e),
        f: to_arr(&f),
        rms: (sol.sse / (2 * n_points) as f64).sqrt(),
        per_view_rms,
        left_poses,
    })
}

/// Smallest baseline accepted, as a fraction of the median board distance.
pub const MIN_BASELINE_RATIO: f64 = 1e-4;

fn right_pose(pl: &Pose, r: &Matrix3<f64>, t: &Vector3<f64>) -> Pose {
    let rr = r * pl.rotation();
    let tt = r * Vector3::from(pl.t) + t;
    Pose::from_rt(&rr, &tt)
}

/// Pixel rectangle [x, y, width, height] of valid pixels in a rectified image.
pub type Roi = [i64; 4];

#[derive(Clone, Debug, PartialEq)]
pub struct Rectification {
    pub r1: Mat3,
    pub r2: Mat3,
    /// 3x4, row-major.
    pub p1: [[f64; 4]; 3],
    pub p2: [[f64; 4]; 3],
    /// 4x4 disparity-to-depth matrix.
    pub q: [[f64; 4]; 4],
    pub roi1: Roi,
    pub roi2: Roi,
    pub image_size: [u32; 2],
}

/// OpenCV's undistortPoints with R and P: distorted pixel to rectified pixel.
pub fn undistort_point_rect(
    lens: &Lens,
    r: &Matrix3<f64>,
    p: &Matrix3<f64>,
    uv: [f64; 2],
) -> [f64; 2] {
    undistort_point_rect_iterations(lens, r, p, uv, 20)
}

/// The same with a given iteration count. stereoRectify calls cv::undistortPoints with its
/// default of five (not converged near strongly distorted borders, which sets the outer
/// rectangle and so alpha = 1's scale; matching it keeps P1/P2 equal to OpenCV's).
fn undistort_point_rect_iterations(
    lens: &Lens,
    r: &Matrix3<f64>,
    p: &Matrix3<f64>,
    uv: [f64; 2],
    iterations: usize,
) -> [f64; 2] {
    let yd = (uv[1] - lens.cy()) / lens.fy();
    let xd = (uv[0] - lens.cx() - lens.skew() * yd) / lens.fx();
    let (x, y) = lens.dist.undistort_iterations(xd, yd, iterations);
    let v = p * (r * Vector3::new(x, y, 1.0));
    [v.x / v.z, v.y / v.z]
}

/// Inner (inscribed) and outer (bounding) rectangles of the undistorted-rectified image
/// border, sampled like OpenCV 5.1's getUndistortRectangles (the border points of a 9x9 grid
/// over (size - 1), corners included): [x, y, w, h].
fn rectangles(
    lens: &Lens,
    r: &Matrix3<f64>,
    p: &Matrix3<f64>,
    size: [u32; 2],
) -> ([f64; 4], [f64; 4]) {
    const N: usize = 9;
    let step_x = (size[0] as f64 - 1.0) / (N - 1) as f64;
    let step_y = (size[1] as f64 - 1.0) / (N - 1) as f64;
    let (mut ix0, mut ix1, mut iy0, mut iy1) = (f64::MIN, f64::MAX, f64::MIN, f64::MAX);
    let (mut ox0, mut ox1, mut oy0, mut oy1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for y in 0..N {
        for x in 0..N {
            if !(x == 0 || x == N - 1 || y == 0 || y == N - 1) {
                continue;
            }
            let q = undistort_point_rect_iterations(
                lens,
                r,
                p,
                [x as f64 * step_x, y as f64 * step_y],
                5,
            );
            ox0 = ox0.min(q[0]);
            ox1 = ox1.max(q[0]);
            oy0 = oy0.min(q[1]);
            oy1 = oy1.max(q[1]);
            if x == 0 {
                ix0 = ix0.max(q[0]);
            }
            if x == N - 1 {
                ix1 = ix1.min(q[0]);
            }
            if y == 0 {
                iy0 = iy0.max(q[1]);
            }
            if y == N - 1 {
                iy1 = iy1.min(q[1]);
            }
        }
    }
    (
        [ix0, iy0, ix1 - ix0, iy1 - iy0],
        [ox0, oy0, ox1 - ox0, oy1 - oy0],
    )
}

/// `stereoRectify` with CALIB_ZERO_DISPARITY, as OpenCV 4.9+ and 5.x compute it (R1, R2,
/// P1, P2, Q and the valid regions agree with cv2 5.1.0 to 1e-5, see tests/calib_stereo.rs). `alpha` -1 keeps OpenCV's default scaling, 0
/// crops to valid pixels only, 1 keeps every source pixel; values between blend.
pub fn stereo_rectify(s: &StereoCalibration, alpha: f64) -> Result<Rectification> {
    if !alpha.is_finite() || !(alpha == -1.0 || (0.0..=1.0).contains(&alpha)) {
        return Err(CalibError::Parameter {
            name: "alpha",
            reason: format!("{alpha}: must be -1 or within [0, 1]"),
        });
    }
    let size = s.image_size;
    let (nx, ny) = (size[0] as f64, size[1] as f64);
    let r = to_mat(&s.r);
    let tv = Vector3::from(s.t);
    let om = Vector3::from(rvec_of(&r)) * -0.5;
    let r_r = rodrigues(&[om.x, om.y, om.z]);
    let t = r_r * tv;
    let idx = if t.x.abs() > t.y.abs() { 0 } else { 1 };
    let c = t[idx];
    let nt = t.norm();
    if nt < 1e-300 {
        return Err(CalibError::Degenerate("zero baseline: T is zero".into()));
    }
    let mut uu = Vector3::zeros();
    uu[idx] = if c > 0.0 { 1.0 } else { -1.0 };
    let mut ww = t.cross(&uu);
    let nw = ww.norm();
    if nw > 0.0 {
        ww *= (c.abs() / nt).clamp(-1.0, 1.0).acos() / nw;
    }
    let wr = rodrigues(&[ww.x, ww.y, ww.z]);
    let r1 = wr * r_r.transpose();
    let r2 = wr * r_r;
    let t_new = r2 * tv;

    let lenses = [&s.left, &s.right];
    // The mean focal length across the baseline's normal (OpenCV 4.9+ / 5.x).
    let fc_new = if idx == 0 {
        0.5 * (s.left.fy() + s.right.fy())
    } else {
        0.5 * (s.left.fx() + s.right.fx())
    };
    let rs = [r1, r2];
    let mut cc = [[0.0; 2]; 2];
    for k in 0..2 {
        let corners = [
            [0.0, 0.0],
            [nx - 1.0, 0.0],
            [0.0, ny - 1.0],
            [nx - 1.0, ny - 1.0],
        ];
        let a = Matrix3::new(fc_new, 0.0, 0.0, 0.0, fc_new, 0.0, 0.0, 0.0, 1.0);
        let mut avg = [0.0; 2];
        for p in corners {
            let q = undistort_point_rect_iterations(lenses[k], &rs[k], &a, p, 5);
            avg[0] += q[0] / 4.0;
            avg[1] += q[1] / 4.0;
        }
        cc[k] = [(nx - 1.0) / 2.0 - avg[0], (ny - 1.0) / 2.0 - avg[1]];
    }
    // CALIB_ZERO_DISPARITY: one principal point for both.
    let mean = [(cc[0][0] + cc[1][0]) * 0.5, (cc[0][1] + cc[1][1]) * 0.5];
    cc = [mean, mean];

    let pm = |f: f64, c: [f64; 2]| Matrix3::new(f, 0.0, c[0], 0.0, f, c[1], 0.0, 0.0, 1.0);
    let (inner1, outer1) = rectangles(&s.left, &r1, &pm(fc_new, cc[0]), size);
    let (inner2, outer2) = rectangles(&s.right, &r2, &pm(fc_new, cc[1]), size);
    let (cx1, cy1, cx2, cy2) = (cc[0][0], cc[0][1], cc[1][0], cc[1][1]);
    let mut scale = 1.0;
    if alpha >= 0.0 {
        let s0 = |inner: &[f64; 4], cx: f64, cy: f64| {
            (cx / (cx - inner[0]))
                .max(cy / (cy - inner[1]))
                .max((nx - 1.0 - cx) / (inner[0] + inner[2] - cx))
                .max((ny - 1.0 - cy) / (inner[1] + inner[3] - cy))
        };
        let s1 = |outer: &[f64; 4], cx: f64, cy: f64| {
            (cx / (cx - outer[0]))
                .min(cy / (cy - outer[1]))
                .min((nx - 1.0 - cx) / (outer[0] + outer[2] - cx))
                .min((ny - 1.0 - cy) / (outer[1] + outer[3] - cy))
        };
        let a0 = s0(&inner1, cx1, cy1).max(s0(&inner2, cx2, cy2));
        let a1 = s1(&outer1, cx1, cy1).min(s1(&outer2, cx2, cy2));
        scale = a0 * (1.0 - alpha) + a1 * alpha;
        if !(scale.is_finite() && scale > 0.0) {
            return Err(CalibError::Numerical(
                "rectification scale is not finite (extreme rotation?)".into(),
            ));
        }
    }
    let f = fc_new * scale;
    let roi = |inner: &[f64; 4], cx: f64, cy: f64| -> Roi {
        let x = ((inner[0] - cx) * scale + cx).ceil() as i64;
        let y = ((inner[1] - cy) * scale + cy).ceil() as i64;
        let w = (inner[2] * scale).floor() as i64;
        let h = (inner[3] * scale).floor() as i64;
        // Intersect with the image.
        let x0 = x.max(0);
        let y0 = y.max(0);
        let x1 = (x + w).min(size[0] as i64);
        let y1 = (y + h).min(size[1] as i64);
        if x1 <= x0 || y1 <= y0 {
            [0, 0, 0, 0]
        } else {
            [x0, y0, x1 - x0, y1 - y0]
        }
    };
    let roi1 = roi(&inner1, cx1, cy1);
    let roi2 = roi(&inner2, cx2, cy2);
    let mut p1 = [[f, 0.0, cx1, 0.0], [0.0, f, cy1, 0.0], [0.0, 0.0, 1.0, 0.0]];
    let mut p2 = [[f, 0.0, cx2, 0.0], [0.0, f, cy2, 0.0], [0.0, 0.0, 1.0, 0.0]];
    p2[idx][3] = t_new[idx] * f;
    p1[0][3] = 0.0;
    let tx = t_new[idx];
    let q = [
        [1.0, 0.0, 0.0, -cx1],
        [0.0, 1.0, 0.0, -cy1],
        [0.0, 0.0, 0.0, f],
        [
            0.0,
            0.0,
            -1.0 / tx,
            (if idx == 0 { cx1 - cx2 } else { cy1 - cy2 }) / tx,
        ],
    ];
    Ok(Rectification {
        r1: to_arr(&r1),
        r2: to_arr(&r2),
        p1,
        p2,
        q,
        roi1,
        roi2,
        image_size: size,
    })
}

/// One camera's undistort + rectify warp as the GPU warp applies it: for output pixel (u, v),
/// (x, y, w) = `out_to_normalized` (u, v, 1); distort (x/w, y/w) with `dist`; the source
/// pixel is K applied to the result (OpenCV's initUndistortRectifyMap).
#[derive(Clone, Debug, PartialEq)]
pub struct RectifyWarp {
    pub out_to_normalized: Mat3,
    pub lens: Lens,
    pub size: [u32; 2],
}

impl RectifyWarp {
    /// From a lens, the rectifying rotation R and the new camera matrix (P's left 3x3).
    pub fn new(lens: &Lens, r: &Mat3, new_k: &Mat3, size: [u32; 2]) -> Result<Self> {
        let m = to_mat(new_k) * to_mat(r);
        let inv = m
            .try_inverse()
            .ok_or_else(|| CalibError::Numerical("singular rectification matrix".into()))?;
        Ok(Self {
            out_to_normalized: to_arr(&inv),
            lens: *lens,
            size,
        })
    }

    /// Plain undistortion to `new_k` (R = I).
    pub fn undistort(lens: &Lens, new_k: &Mat3, size: [u32; 2]) -> Result<Self> {
        let id = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        Self::new(lens, &id, new_k, size)
    }

    pub fn left(s: &StereoCalibration, rect: &Rectification) -> Result<Self> {
        Self::new(&s.left, &rect.r1, &p3(&rect.p1), rect.image_size)
    }

    pub fn right(s: &StereoCalibration, rect: &Rectification) -> Result<Self> {
        Self::new(&s.right, &rect.r2, &p3(&rect.p2), rect.image_size)
    }

    /// Source pixel sampled for output pixel (u, v).
    #[inline]
    pub fn map(&self, u: f64, v: f64) -> Option<[f64; 2]> {
        let m = &self.out_to_normalized;
        let w = m[2][0] * u + m[2][1] * v + m[2][2];
        if w.abs() < 1e-300 {
            return None;
        }
        let x = (m[0][0] * u + m[0][1] * v + m[0][2]) / w;
        let y = (m[1][0] * u + m[1][1] * v + m[1][2]) / w;
        let (xd, yd) = self.lens.dist.distort(x, y);
        Some([
            self.lens.fx() * xd + self.lens.skew() * yd + self.lens.cx(),
            self.lens.fy() * yd + self.lens.cy(),
        ])
    }

    /// The same warp as a [`WarpConfig`] for the warp stage (GPU or its CPU twin): the
    /// homography maps the undistorted source pixel K·(x/w, y/w) to the output pixel, and the
    /// lens distorts in the same pass.
    pub fn warp_spec(&self, border: Border) -> crate::Result<WarpConfig> {
        let k = Matrix3::from_fn(|r, c| self.lens.k[r][c]);
        let out_to_src = k * to_mat(&self.out_to_normalized);
        let homography = out_to_src.try_inverse().ok_or_else(|| {
            crate::Error::from(CalibError::Numerical(
                "singular rectification matrix".into(),
            ))
        })?;
        Ok(WarpConfig {
            homography: to_arr(&homography),
            out_width: self.size[0],
            out_height: self.size[1],
            border,
            lens: Some(self.lens),
        })
    }

    /// Undistorts and rectifies a gray image on the CPU (black outside the source), through
    /// the warp stage's CPU twin.
    pub fn remap_gray(&self, src: &Gray8) -> crate::Result<Gray8> {
        crate::stages::warp::cpu::warp_gray(src, &self.warp_spec(Border::Constant([0, 0, 0, 255]))?)
    }
}

/// The left 3x3 of a 3x4 projection matrix.
pub fn p3(p: &[[f64; 4]; 3]) -> Mat3 {
    [
        [p[0][0], p[0][1], p[0][2]],
        [p[1][0], p[1][1], p[1][2]],
        [p[2][0], p[2][1], p[2][2]],
    ]
}

//! Intrinsic calibration like `calibrateCameraExtended`: Zhang's closed form, per-view poses,
//! then Levenberg–Marquardt over fx, fy, cx, cy, k1, k2, p1, p2, k3 and every view's pose.

use nalgebra::Vector3;

use super::lm::{self, Problem, Sink};
use super::model::{project_jacobian, Intrinsics, Pose, PoseFrame, N_INTRINSICS};
use super::zhang::{board_homography, initial_camera_matrix, initial_pose};
use super::{CalibError, Result};
use crate::camera::{Distortion, Lens};

/// One view: board points (z = 0) and where they were seen, in the same order.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    pub object: Vec<[f64; 3]>,
    pub image: Vec<[f64; 2]>,
}

/// What to hold fixed (OpenCV's CALIB_FIX_* flags).
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Hold fx / fy at this ratio (CALIB_FIX_ASPECT_RATIO).
    pub fix_aspect_ratio: Option<f64>,
    /// Hold cx, cy at the image centre or at the guess's (CALIB_FIX_PRINCIPAL_POINT).
    pub fix_principal_point: bool,
    /// k3 = 0 (or the guess's) (CALIB_FIX_K3).
    pub fix_k3: bool,
    /// p1 = p2 = 0 (CALIB_ZERO_TANGENT_DIST).
    pub zero_tangent: bool,
    /// Start from this lens (CALIB_USE_INTRINSIC_GUESS).
    pub guess: Option<Lens>,
    pub max_iterations: usize,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            fix_aspect_ratio: None,
            fix_principal_point: false,
            fix_k3: false,
            zero_tangent: false,
            guess: None,
            max_iterations: 100,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    pub lens: Lens,
    pub image_size: [u32; 2],
    /// sqrt(sum of squared pixel errors / number of points), OpenCV's returned RMS.
    pub rms: f64,
    pub per_view_rms: Vec<f64>,
    pub poses: Vec<Pose>,
    /// fx, fy, cx, cy, k1, k2, p1, p2, k3 (0 for fixed ones).
    pub std_dev_intrinsics: [f64; N_INTRINSICS],
    /// Per view: rvec (3) then t (3).
    pub std_dev_extrinsics: Vec<[f64; 6]>,
    pub iterations: usize,
}

pub(crate) fn check_views(views: &[View]) -> Result<()> {
    if views.len() < 3 {
        return Err(CalibError::TooFewViews {
            usable: views.len(),
            needed: 3,
        });
    }
    for (i, v) in views.iter().enumerate() {
        if v.image.len() != v.object.len() || v.image.len() < 4 {
            return Err(CalibError::PointCount {
                view: i,
                image_points: v.image.len(),
                object_points: v.object.len(),
            });
        }
        if v.object.iter().any(|p| p[2] != 0.0) {
            return Err(CalibError::Parameter {
                name: "object points",
                reason: format!("view {i}: only planar boards (z = 0) are supported"),
            });
        }
        let finite = |x: f64| x.is_finite();
        if !v.image.iter().flatten().all(|&x| finite(x))
            || !v.object.iter().flatten().all(|&x| finite(x))
        {
            return Err(CalibError::Parameter {
                name: "points",
                reason: format!("view {i} holds a NaN or infinite coordinate"),
            });
        }
    }
    Ok(())
}

/// Two views whose corners lie within this RMS distance (pixels) of each other are the same
/// view (the same photo given twice, or a camera that did not move): they add no constraint
/// and, given several times, pull the fit to a wrong focal length.
pub const DUPLICATE_VIEW_RMS_PX: f64 = 0.5;

/// RMS distance between two views' corners (`None` when their counts differ).
pub fn view_distance(a: &View, b: &View) -> Option<f64> {
    if a.image.len() != b.image.len() || a.image.is_empty() || a.object != b.object {
        return None;
    }
    let sse: f64 = a
        .image
        .iter()
        .zip(&b.image)
        .map(|(p, q)| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2))
        .sum();
    Some((sse / a.image.len() as f64).sqrt())
}

/// The first pair of views that are the same view (see [`DUPLICATE_VIEW_RMS_PX`]).
pub fn find_duplicate_views(views: &[View]) -> Option<(usize, usize, f64)> {
    for j in 1..views.len() {
        for i in 0..j {
            if let Some(d) = view_distance(&views[i], &views[j]) {
                if d < DUPLICATE_VIEW_RMS_PX {
                    return Some((i, j, d));
                }
            }
        }
    }
    None
}

fn check_distinct_views(views: &[View]) -> Result<()> {
    if let Some((i, j, d)) = find_duplicate_views(views) {
        return Err(CalibError::Degenerate(format!(
            "views {i} and {j} show the board at the same pixels (corners {d:.3} px apart RMS, \
             under {DUPLICATE_VIEW_RMS_PX} px): the same photo given twice? Each view must show \
             the board in a different pose"
        )));
    }
    Ok(())
}

struct MonoProblem<'a> {
    views: &'a [View],
    aspect: Option<f64>,
}

impl MonoProblem<'_> {
    fn intrinsics(&self, p: &[f64]) -> Intrinsics {
        let mut intr = [0.0; N_INTRINSICS];
        intr.copy_from_slice(&p[..N_INTRINSICS]);
        if let Some(a) = self.aspect {
            intr[0] = a * intr[1];
        }
        Intrinsics(intr)
    }
}

pub(crate) fn pose_at(p: &[f64], offset: usize) -> Pose {
    Pose {
        rvec: [p[offset], p[offset + 1], p[offset + 2]],
        t: [p[offset + 3], p[offset + 4], p[offset + 5]],
    }
}

impl Problem for MonoProblem<'_> {
    fn n_params(&self) -> usize {
        N_INTRINSICS + 6 * self.views.len()
    }

    fn structure(&self) -> (usize, usize) {
        (N_INTRINSICS, 6)
    }

    fn evaluate(&self, p: &[f64], sink: &mut Sink<'_>) -> bool {
        let intr = self.intrinsics(p);
        let mut d = [(0usize, 0.0, 0.0); N_INTRINSICS + 6];
        for (vi, view) in self.views.iter().enumerate() {
            let off = N_INTRINSICS + 6 * vi;
            let frame = PoseFrame::new(&pose_at(p, off));
            for (x, obs) in view.object.iter().zip(&view.image) {
                let Some(j) = project_jacobian(&intr, &frame, x) else {
                    return false;
                };
                for k in 0..N_INTRINSICS {
                    d[k] = (k, j.d_intr[0][k], j.d_intr[1][k]);
                }
                if let Some(a) = self.aspect {
                    d[1].1 += a * j.d_intr[0][0];
                    d[1].2 += a * j.d_intr[1][0];
                }
                for k in 0..6 {
                    d[N_INTRINSICS + k] = (off + k, j.d_pose[0][k], j.d_pose[1][k]);
                }
                sink([j.uv[0] - obs[0], j.uv[1] - obs[1]], &d);
            }
        }
        true
    }

    fn cost(&self, p: &[f64]) -> Option<f64> {
        let intr = self.intrinsics(p);
        let mut sse = 0.0;
        for (vi, view) in self.views.iter().enumerate() {
            let pose = pose_at(p, N_INTRINSICS + 6 * vi);
            let (r, t) = (pose.rotation(), Vector3::from(pose.t));
            for (x, obs) in view.object.iter().zip(&view.image) {
                let uv = super::model::project_camera_point(&intr, &(r * Vector3::from(*x) + t))?;
                sse += (uv[0] - obs[0]).powi(2) + (uv[1] - obs[1]).powi(2);
            }
        }
        Some(sse)
    }
}

/// Per-view RMS of the reprojection error.
pub fn view_rms(lens: &Lens, pose: &Pose, view: &View) -> f64 {
    let intr = Intrinsics::from_lens(lens);
    let r = pose.rotation();
    let t = Vector3::from(pose.t);
    let mut sse = 0.0;
    for (x, obs) in view.object.iter().zip(&view.image) {
        let xc = r * Vector3::from(*x) + t;
        match super::model::project_camera_point(&intr, &xc) {
            Some(uv) => sse += (uv[0] - obs[0]).powi(2) + (uv[1] - obs[1]).powi(2),
            None => return f64::INFINITY,
        }
    }
    (sse / view.object.len() as f64).sqrt()
}

/// Calibrates one camera from three or more views of a planar board.
pub fn calibrate_camera(
    views: &[View],
    image_size: [u32; 2],
    opts: &Options,
) -> Result<Calibration> {
    check_views(views)?;
    check_distinct_views(views)?;
    crate::frame::check_size(image_size[0], image_size[1]).map_err(|e| CalibError::Parameter {
        name: "image size",
        reason: e.to_string(),
    })?;
    let mut lens = match &opts.guess {
        Some(g) => *g,
        None => {
            let hs = views
                .iter()
                .enumerate()
                .map(|(i, v)| {
                    board_homography(&v.object, &v.image)
                        .map_err(|e| CalibError::Degenerate(format!("view {i}: {e}")))
                })
                .collect::<Result<Vec<_>>>()?;
            let k = initial_camera_matrix(&hs, image_size)?;
            Lens {
                k: [
                    [k[(0, 0)], 0.0, k[(0, 2)]],
                    [0.0, k[(1, 1)], k[(1, 2)]],
                    [0.0, 0.0, 1.0],
                ],
                dist: Distortion::default(),
            }
        }
    };
    if let Some(a) = opts.fix_aspect_ratio {
        if !(a > 0.0 && a.is_finite()) {
            return Err(CalibError::Parameter {
                name: "aspect ratio",
                reason: format!("{a}: must be positive"),
            });
        }
        lens.k[0][0] = a * lens.k[1][1];
    }
    if opts.fix_principal_point && opts.guess.is_none() {
        lens.k[0][2] = (image_size[0] as f64 - 1.0) * 0.5;
        lens.k[1][2] = (image_size[1] as f64 - 1.0) * 0.5;
    }
    if opts.zero_tangent {
        lens.dist.p1 = 0.0;
        lens.dist.p2 = 0.0;
    }
    if opts.fix_k3 && opts.guess.is_none() {
        lens.dist.k3 = 0.0;
    }

    let mut params = Intrinsics::from_lens(&lens).0.to_vec();
    for (i, v) in views.iter().enumerate() {
        let pose = initial_pose(&lens, &v.object, &v.image)
            .map_err(|e| CalibError::Degenerate(format!("view {i}: {e}")))?;
        params.extend_from_slice(&pose.rvec);
        params.extend_from_slice(&pose.t);
    }
    let problem = MonoProblem {
        views,
        aspect: opts.fix_aspect_ratio,
    };
    let n = problem.n_params();
    // Each pose alone first (OpenCV refines every view's extrinsics before the joint run).
    let lens0 = problem.intrinsics(&params).lens();
    for (i, v) in views.iter().enumerate() {
        let off = N_INTRINSICS + 6 * i;
        let p = refine_pose(&lens0, &pose_at(&params, off), v)?;
        params[off..off + 3].copy_from_slice(&p.rvec);
        params[off + 3..off + 6].copy_from_slice(&p.t);
    }

    let mut mask = vec![true; n];
    if opts.fix_aspect_ratio.is_some() {
        mask[0] = false;
    }
    if opts.fix_principal_point {
        mask[2] = false;
        mask[3] = false;
    }
    if opts.zero_tangent {
        mask[6] = false;
        mask[7] = false;
    }
    if opts.fix_k3 {
        mask[8] = false;
    }
    let sol = lm::solve(&problem, params, &mask, opts.max_iterations)?;
    let intr = problem.intrinsics(&sol.params);
    if intr.0.iter().any(|v| !v.is_finite()) || intr.0[0] <= 0.0 || intr.0[1] <= 0.0 {
        return Err(CalibError::Numerical(
            "the optimizer diverged (are the views of one board and one camera?)".into(),
        ));
    }
    let lens = intr.lens();
    let poses: Vec<Pose> = (0..views.len())
        .map(|i| pose_at(&sol.params, N_INTRINSICS + 6 * i))
        .collect();
    let per_view_rms = views
        .iter()
        .zip(&poses)
        .map(|(v, p)| view_rms(&lens, p, v))
        .collect();
    let sd = &sol.std_devs;
    let mut std_dev_intrinsics = [0.0; N_INTRINSICS];
    std_dev_intrinsics.copy_from_slice(&sd[..N_INTRINSICS]);
    if let Some(a) = opts.fix_aspect_ratio {
        std_dev_intrinsics[0] = a * std_dev_intrinsics[1];
    }
    let std_dev_extrinsics = (0..views.len())
        .map(|i| {
            let mut s = [0.0; 6];
            s.copy_from_slice(&sd[N_INTRINSICS + 6 * i..N_INTRINSICS + 6 * i + 6]);
            s
        })
        .collect();
    Ok(Calibration {
        lens,
        image_size,
        rms: (sol.sse / sol.n_points as f64).sqrt(),
        per_view_rms,
        poses,
        std_dev_intrinsics,
        std_dev_extrinsics,
        iterations: sol.iterations,
    })
}

/// Refines one view's pose with the lens fixed (OpenCV's solvePnP iterative refinement).
pub fn refine_pose(lens: &Lens, pose: &Pose, view: &View) -> Result<Pose> {
    struct One<'a> {
        intr: Intrinsics,
        view: &'a View,
    }
    impl Problem for One<'_> {
        fn n_params(&self) -> usize {
            6
        }
        fn structure(&self) -> (usize, usize) {
            (6, 0)
        }
        fn evaluate(&self, p: &[f64], sink: &mut Sink<'_>) -> bool {
            let frame = PoseFrame::new(&pose_at(p, 0));
            let mut d = [(0usize, 0.0, 0.0); 6];
            for (x, obs) in self.view.object.iter().zip(&self.view.image) {
                let Some(j) = project_jacobian(&self.intr, &frame, x) else {
                    return false;
                };
                for k in 0..6 {
                    d[k] = (k, j.d_pose[0][k], j.d_pose[1][k]);
                }
                sink([j.uv[0] - obs[0], j.uv[1] - obs[1]], &d);
            }
            true
        }
    }
    let problem = One {
        intr: Intrinsics::from_lens(lens),
        view,
    };
    let mut p = pose.rvec.to_vec();
    p.extend_from_slice(&pose.t);
    let sol = lm::solve(&problem, p, &[true; 6], 30)?;
    Ok(pose_at(&sol.params, 0))
}

//! Stereo calibration and rectification on rendered views of a board with known R and T.

mod calib_ref;
mod common;

use birdseye::calib::chessboard::{find_chessboard, ChessboardConfig};
use birdseye::calib::intrinsics::{calibrate_camera, Options, View};
use birdseye::calib::model::{project, rodrigues, Intrinsics, Pose};
use birdseye::calib::stereo::{
    p3, stereo_calibrate, stereo_rectify, undistort_point_rect, RectifyWarp,
};
use birdseye::calib::{CalibError, Pattern};
use birdseye::camera::{Distortion, Lens};
use calib_ref::synth::render_board;
use nalgebra::{Matrix3, Vector3};

const SIZE: [u32; 2] = [800, 600];
const SQUARE: f64 = 0.03;

fn lenses() -> (Lens, Lens) {
    let l = Lens::new(
        [[720.0, 0.0, 405.0], [0.0, 718.0, 296.0], [0.0, 0.0, 1.0]],
        Distortion {
            k1: -0.21,
            k2: 0.06,
            p1: 0.0008,
            p2: -0.0004,
            k3: 0.0,
        },
    )
    .unwrap();
    let r = Lens::new(
        [[705.0, 0.0, 392.0], [0.0, 704.0, 303.0], [0.0, 0.0, 1.0]],
        Distortion {
            k1: -0.18,
            k2: 0.03,
            p1: -0.0005,
            p2: 0.0006,
            k3: 0.0,
        },
    )
    .unwrap();
    (l, r)
}

fn truth() -> (Matrix3<f64>, Vector3<f64>) {
    (
        rodrigues(&[0.012, -0.035, 0.008]),
        Vector3::new(-0.12, 0.004, 0.002),
    )
}

/// Board poses in the left camera: the board (0.27 x 0.18 m) about 0.7 m away, tilted.
fn left_poses() -> Vec<Pose> {
    let tilts = [
        [0.45, 0.1, 0.02],
        [-0.4, 0.35, -0.05],
        [0.1, -0.5, 0.1],
        [-0.45, -0.25, 0.0],
        [0.5, 0.05, -0.1],
        [0.0, 0.5, 0.05],
        [-0.1, -0.05, 0.3],
        [0.3, -0.35, -0.25],
        [-0.3, 0.4, 0.2],
        [0.4, 0.4, -0.3],
        [-0.5, 0.0, 0.4],
        [0.05, -0.45, -0.4],
    ];
    tilts
        .iter()
        .enumerate()
        .map(|(i, &rv)| {
            let r = rodrigues(&rv);
            let centre = r * Vector3::new(4.0 * SQUARE, 2.5 * SQUARE, 0.0);
            let target = Vector3::new(
                -0.04 + 0.01 * (i % 3) as f64,
                -0.01 * (i % 2) as f64,
                0.62 + 0.02 * (i % 6) as f64,
            );
            let t = target - centre;
            Pose {
                rvec: rv,
                t: [t.x, t.y, t.z],
            }
        })
        .collect()
}

struct Rig {
    left: Vec<View>,
    right: Vec<View>,
}

fn rig() -> &'static Rig {
    static R: std::sync::OnceLock<Rig> = std::sync::OnceLock::new();
    R.get_or_init(build_rig)
}

fn build_rig() -> Rig {
    let pattern = Pattern::new(9, 6).unwrap();
    let (ll, rl) = lenses();
    let (r, t) = truth();
    let obj = pattern.object_points(SQUARE);
    let mut left = Vec::new();
    let mut right = Vec::new();
    for (i, pl) in left_poses().iter().enumerate() {
        let rr = r * pl.rotation();
        let tr = r * Vector3::from(pl.t) + t;
        let pr = Pose::from_rt(&rr, &tr);
        let il = render_board(&ll, pl, pattern, SQUARE, SIZE, 11 + i as u64);
        let ir = render_board(&rl, &pr, pattern, SQUARE, SIZE, 101 + i as u64);
        let cl = find_chessboard(&il, pattern, &ChessboardConfig::default())
            .unwrap_or_else(|e| panic!("left {i}: {e}"));
        let cr = find_chessboard(&ir, pattern, &ChessboardConfig::default())
            .unwrap_or_else(|e| panic!("right {i}: {e}"));
        left.push(View {
            object: obj.clone(),
            image: cl,
        });
        right.push(View {
            object: obj.clone(),
            image: cr,
        });
    }
    Rig { left, right }
}

/// Every board corner of every view projected (noise-free) by the true left and right cameras.
fn true_projections() -> Vec<([f64; 2], [f64; 2])> {
    let (ll, rl) = lenses();
    let (r, t) = truth();
    let obj = Pattern::new(9, 6).unwrap().object_points(SQUARE);
    let mut out = Vec::new();
    for pl in left_poses() {
        let pr = Pose::from_rt(&(r * pl.rotation()), &(r * Vector3::from(pl.t) + t));
        for x in &obj {
            let a = project(&Intrinsics::from_lens(&ll), &pl, x).unwrap();
            let b = project(&Intrinsics::from_lens(&rl), &pr, x).unwrap();
            out.push((a, b));
        }
    }
    out
}

fn angle_deg(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let d = a * b.transpose();
    (((d.trace() - 1.0) / 2.0).clamp(-1.0, 1.0))
        .acos()
        .to_degrees()
}

#[test]
fn recovers_r_t_and_aligns_rows() {
    let rig = rig();
    let (r_true, t_true) = truth();
    let cl = calibrate_camera(
        &rig.left,
        SIZE,
        &Options {
            fix_k3: true,
            ..Default::default()
        },
    )
    .unwrap();
    let cr = calibrate_camera(
        &rig.right,
        SIZE,
        &Options {
            fix_k3: true,
            ..Default::default()
        },
    )
    .unwrap();
    eprintln!(
        "mono rms {} {}; K {:?} {:?}",
        cl.rms, cr.rms, cl.lens.k, cr.lens.k
    );
    let (tl, tr) = lenses();
    // With the true lenses fixed, R and T are held to 0.05 deg and 0.5 %. From the lenses
    // calibrated on these 12 views (principal points 1-2 px off), the rotation error is
    // bounded by that principal-point error (about 2.6 px / 720 px = 0.2 deg), so the
    // tolerance there is 0.3 deg and 1 %; rectified rows align within 0.5 px in all cases.
    let cases = [
        (true, tl, tr, 0.05, 0.005),
        (true, cl.lens, cr.lens, 0.3, 0.01),
        (false, cl.lens, cr.lens, 0.3, 0.01),
    ];
    for (fixed, l0, r0, max_deg, max_t) in cases {
        let s = stereo_calibrate(&rig.left, &rig.right, &l0, &r0, SIZE, fixed).unwrap();
        let r = Matrix3::from_fn(|i, j| s.r[i][j]);
        let t = Vector3::from(s.t);
        let ang = angle_deg(&r, &r_true);
        let terr = (t - t_true).norm() / t_true.norm();
        eprintln!(
            "fixed {fixed}: rms {:.4} R err {ang:.4} deg, T err {:.3} %",
            s.rms,
            100.0 * terr
        );
        assert!(ang < max_deg, "R off by {ang} deg");
        assert!(terr < max_t, "T off by {} %", 100.0 * terr);
        assert!(s.rms < 0.3, "stereo rms {}", s.rms);
        // E and F: x_r^T F x_l = 0 on the observations (undistorted).
        let f = Matrix3::from_fn(|i, j| s.f[i][j]);
        let mut worst = 0.0f64;
        for (lv, rv) in rig.left.iter().zip(&rig.right) {
            for (a, b) in lv.image.iter().zip(&rv.image) {
                let (ua, va) = s.left.undistort_pixel(a[0], a[1]);
                let (ub, vb) = s.right.undistort_pixel(b[0], b[1]);
                let line = f * Vector3::new(ua, va, 1.0);
                let d = (Vector3::new(ub, vb, 1.0).dot(&line)).abs() / (line.x.hypot(line.y));
                worst = worst.max(d);
            }
        }
        assert!(worst < 0.5, "epipolar distance {worst} px");

        for alpha in [-1.0, 0.0, 1.0] {
            let rect = stereo_rectify(&s, alpha).unwrap();
            let (r1, r2) = (
                Matrix3::from_fn(|i, j| rect.r1[i][j]),
                Matrix3::from_fn(|i, j| rect.r2[i][j]),
            );
            let (p1, p2) = (
                Matrix3::from_fn(|i, j| p3(&rect.p1)[i][j]),
                Matrix3::from_fn(|i, j| p3(&rect.p2)[i][j]),
            );
            let mut worst_row = 0.0f64;
            let mut sum_row = 0.0;
            let mut n = 0.0;
            let wl = RectifyWarp::left(&s, &rect).unwrap();
            let mut worst_trip = 0.0f64;
            for (lv, rv) in rig.left.iter().zip(&rig.right) {
                for (a, b) in lv.image.iter().zip(&rv.image) {
                    let qa = undistort_point_rect(&s.left, &r1, &p1, *a);
                    let qb = undistort_point_rect(&s.right, &r2, &p2, *b);
                    sum_row += (qa[1] - qb[1]).abs();
                    n += 1.0;
                    // The warp samples the original pixel for the rectified one.
                    let back = wl.map(qa[0], qa[1]).unwrap();
                    worst_trip = worst_trip.max((back[0] - a[0]).hypot(back[1] - a[1]));
                }
            }
            // Noise-free: the true board corners seen by the true cameras.
            for (a, b) in true_projections() {
                let qa = undistort_point_rect(&s.left, &r1, &p1, a);
                let qb = undistort_point_rect(&s.right, &r2, &p2, b);
                worst_row = worst_row.max((qa[1] - qb[1]).abs());
            }
            let mean_row = sum_row / n;
            eprintln!(
                "  alpha {alpha}: true points' rows within {worst_row:.3} px, detected corners' mean {mean_row:.3} px, roi {:?} {:?}, f {:.1}",
                rect.roi1, rect.roi2, rect.p1[0][0]
            );
            assert!(
                worst_row < 0.5,
                "alpha {alpha}: rows differ by {worst_row} px"
            );
            assert!(
                mean_row < 0.2,
                "alpha {alpha}: detected rows differ by {mean_row} px on average"
            );
            assert!(worst_trip < 1e-3, "warp round trip {worst_trip} px");
            // Horizontal rig: P2 holds the baseline, Q the inverse.
            assert!((rect.p2[0][3] / rect.p2[0][0] - (r2 * Vector3::from(s.t)).x).abs() < 1e-9);
            assert!(rect.roi1[2] > 0 && rect.roi1[3] > 0 && rect.roi2[2] > 0);
        }
    }
}

#[test]
fn rectified_warp_aligns_rendered_images() {
    // The warp applied to rendered images (the GPU warp's CPU twin) keeps rows aligned: the
    // corners detected in the rectified pair share their rows.
    let pattern = Pattern::new(9, 6).unwrap();
    let rig = rig();
    let (ll, rl) = lenses();
    let s = stereo_calibrate(&rig.left, &rig.right, &ll, &rl, SIZE, true).unwrap();
    let rect = stereo_rectify(&s, 0.0).unwrap();
    let (r_true, t_true) = truth();
    let pl = &left_poses()[0];
    let pr = Pose::from_rt(
        &(r_true * pl.rotation()),
        &(r_true * Vector3::from(pl.t) + t_true),
    );
    let il = render_board(&ll, pl, pattern, SQUARE, SIZE, 7);
    let ir = render_board(&rl, &pr, pattern, SQUARE, SIZE, 8);
    let ol = RectifyWarp::left(&s, &rect)
        .unwrap()
        .remap_gray(&il)
        .unwrap();
    let or = RectifyWarp::right(&s, &rect)
        .unwrap()
        .remap_gray(&ir)
        .unwrap();
    let cl = find_chessboard(&ol, pattern, &ChessboardConfig::default()).unwrap();
    let cr = find_chessboard(&or, pattern, &ChessboardConfig::default()).unwrap();
    let d: Vec<f64> = cl
        .iter()
        .zip(&cr)
        .map(|(a, b)| (a[1] - b[1]).abs())
        .collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let worst = d.iter().copied().fold(0.0, f64::max);
    eprintln!("rectified images: rows differ by {mean:.3} px on average, {worst:.3} px at most");
    assert!(mean < 0.25, "{mean}");
    assert!(worst < 0.8, "{worst}");
}

#[test]
fn left_and_right_lists_must_pair_up() {
    let rig = rig();
    let (ll, rl) = lenses();
    let e = stereo_calibrate(&rig.left, &rig.right[..5], &ll, &rl, SIZE, true).unwrap_err();
    assert!(
        matches!(e, CalibError::StereoListLength { left: 12, right: 5 }),
        "{e}"
    );
}

#[test]
fn rectification_matches_opencv_5_1() {
    // Reference: cv2.stereoRectify(K1, D1, K2, D2, (800, 600), R, T,
    // flags=CALIB_ZERO_DISPARITY, alpha=a) run once with opencv-python-headless 5.1.0 on the
    // true rig of this file (lenses(), truth()); OpenCV computes in float32 in places, hence
    // the 1e-4 tolerance.
    let (l, r) = lenses();
    let (rt, tt) = truth();
    let s = birdseye::calib::stereo::StereoCalibration {
        left: l,
        right: r,
        image_size: SIZE,
        r: std::array::from_fn(|i| std::array::from_fn(|j| rt[(i, j)])),
        t: [tt.x, tt.y, tt.z],
        e: [[0.0; 3]; 3],
        f: [[0.0; 3]; 3],
        rms: 0.0,
        per_view_rms: vec![],
        left_poses: vec![],
    };
    let cases: [(f64, f64, [i64; 4], [i64; 4]); 4] = [
        (-1.0, 711.0, [0, 0, 797, 600], [0, 0, 800, 600]),
        (0.0, 714.214070862061, [0, 0, 799, 600], [0, 0, 800, 600]),
        (
            1.0,
            580.4148416414798,
            [42, 54, 688, 496],
            [78, 49, 697, 506],
        ),
        (
            0.5,
            647.3144562517704,
            [0, 25, 765, 553],
            [37, 20, 763, 565],
        ),
    ];
    for (alpha, f, roi1, roi2) in cases {
        let x = stereo_rectify(&s, alpha).unwrap();
        assert!(
            (x.p1[0][0] - f).abs() < 1e-4,
            "alpha {alpha}: f {} vs {f}",
            x.p1[0][0]
        );
        assert!(
            (x.p1[0][2] - 431.7817687988281).abs() < 1e-4,
            "alpha {alpha}: cx"
        );
        assert!(
            (x.p1[1][2] - 300.39288330078125).abs() < 1e-4,
            "alpha {alpha}: cy"
        );
        assert_eq!(x.roi1, roi1, "alpha {alpha}");
        assert_eq!(x.roi2, roi2, "alpha {alpha}");
    }
}

#[test]
fn rectifying_warp_runs_on_the_warp_stage_with_the_same_mapping() {
    use birdseye::stages::warp::{cpu::source_position, Border};
    let lens = Lens::new(
        [
            [1156.46, 0.0, 671.32],
            [0.0, 1151.27, 389.22],
            [0.0, 0.0, 1.0],
        ],
        Distortion::from_slice(&[-0.2467, -0.0254, -0.00067, 0.000134, 0.01067]).unwrap(),
    )
    .unwrap();
    let tilt = 0.02f64;
    let r = [
        [1.0, 0.0, 0.0],
        [0.0, tilt.cos(), -tilt.sin()],
        [0.0, tilt.sin(), tilt.cos()],
    ];
    let new_k = [[1000.0, 0.0, 640.0], [0.0, 1000.0, 360.0], [0.0, 0.0, 1.0]];
    let rect = RectifyWarp::new(&lens, &r, &new_k, [1280, 720]).unwrap();
    let spec = rect.warp_spec(Border::Replicate).unwrap();
    let uniform = spec.uniform(1280, 720, false).unwrap();
    for v in (0..720).step_by(71) {
        for u in (0..1280).step_by(97) {
            let [ex, ey] = rect.map(u as f64, v as f64).unwrap();
            let (sx, sy) = source_position(&uniform, u, v).unwrap();
            assert!(
                (sx as f64 - ex).abs() < 0.01 && (sy as f64 - ey).abs() < 0.01,
                "({u}, {v}): warp stage samples ({sx}, {sy}), the rectification map ({ex}, {ey})"
            );
        }
    }
}

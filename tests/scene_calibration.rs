//! Calibration from vanishing points on synthetic scenes with ground truth.

mod scene_common;

use birdseye::scene::vp_calibration::{calibrate_lines, calibrate_pooled, statistics, Estimator};
use scene_common::*;

const LS: Estimator = Estimator::LeastSquares;

#[test]
fn exact_lines_give_the_exact_camera() {
    for (cam, w, h) in [(paper_camera(), 640, 480), (wide_camera(), 1280, 720)] {
        let t = truth(&cam, w, h);
        let lines = t.line_set();
        assert!(
            lines.road.len() >= 4 && lines.vertical.len() >= 10,
            "{} {}",
            lines.road.len(),
            lines.vertical.len()
        );
        let c = calibrate_lines(
            &lines,
            Some((cam.lens.cx(), cam.lens.cy())),
            HEIGHT,
            None,
            &LS,
        )
        .unwrap();
        assert!(
            (c.focal / cam.lens.fx() - 1.0).abs() < 1e-6,
            "f {}",
            c.focal
        );
        for e in angle_errors(&c.pose, &cam.pose) {
            assert!(e.abs() < 1e-5, "{e}");
        }
        let rv = t.road_vanishing_point;
        assert!((c.road_vp[0] - rv[0]).abs() < 1e-4 && (c.road_vp[1] - rv[1]).abs() < 1e-4);
    }
}

/// The wide-angle camera, 0.5 px noise: a sequence of 20 frames pooled holds f within 0.5 %
/// and every angle within 0.05 degrees; single frames scatter more (RMS checked against the
/// figures in the note, so a regression shows).
#[test]
fn wide_camera_with_half_pixel_noise() {
    let cam = wide_camera();
    let t = truth(&cam, 1280, 720);
    let pp = Some((cam.lens.cx(), cam.lens.cy()));
    let frames = noisy_frames(&t, 0.5, 200, 11);
    let pooled = calibrate_pooled(&frames[..20], pp, HEIGHT, None, &LS).unwrap();
    let fe = (pooled.focal / cam.lens.fx() - 1.0).abs();
    eprintln!(
        "wide pooled 20: f {:+.3} %, angles {:?}",
        100.0 * (pooled.focal / 650.0 - 1.0),
        angle_errors(&pooled.pose, &cam.pose)
    );
    assert!(fe < 0.005, "pooled f error {:.3} %", 100.0 * fe);
    for e in angle_errors(&pooled.pose, &cam.pose) {
        assert!(e.abs() < 0.05, "pooled angle error {e}");
    }
    let cals: Vec<_> = frames
        .iter()
        .map(|l| calibrate_lines(l, pp, HEIGHT, None, &LS).unwrap())
        .collect();
    let s = statistics(&cals).unwrap();
    eprintln!("wide per frame: {s:?}");
    assert_eq!(s.frames, 200);
    // Mean of 200 frames: unbiased to within the target; spread as in the note.
    assert!((s.focal.mean / 650.0 - 1.0).abs() < 0.005, "{:?}", s.focal);
    assert!(s.focal.std / 650.0 < 0.025, "{:?}", s.focal);
    for (m, truth) in [(s.roll_deg, 1.2), (s.tilt_deg, 6.0), (s.pan_deg, -1.5)] {
        assert!(
            (m.mean - truth).abs() < 0.05 && m.std < 0.15,
            "{m:?} vs {truth}"
        );
    }
}

/// The paper's camera: nearly level (tilt -0.672 deg), so the vertical vanishing point is
/// 191,000 px away and the focal length from the two points is ill-conditioned (see the note);
/// with the focal length known, 20 frames pooled hold every angle within 0.05 degrees, and the
/// per-frame spread is that of the paper's table 1 (roll about 0.08 deg, tilt and pan < 0.01).
#[test]
fn paper_camera_with_half_pixel_noise_and_known_focal() {
    let cam = paper_camera();
    let t = truth(&cam, 640, 480);
    assert!(t.vertical_vanishing_point[1] < -1.5e5);
    let pp = Some((cam.lens.cx(), cam.lens.cy()));
    let frames = noisy_frames(&t, 0.5, 100, 5);
    let pooled = calibrate_pooled(&frames[..20], pp, HEIGHT, Some(2244.18), &LS).unwrap();
    eprintln!(
        "paper pooled 20 (known f): angles {:?}",
        angle_errors(&pooled.pose, &cam.pose)
    );
    for e in angle_errors(&pooled.pose, &cam.pose) {
        assert!(e.abs() < 0.05, "pooled angle error {e}");
    }
    let cals: Vec<_> = frames
        .iter()
        .map(|l| calibrate_lines(l, pp, HEIGHT, Some(2244.18), &LS).unwrap())
        .collect();
    let s = statistics(&cals).unwrap();
    eprintln!("paper per frame (known f): {s:?}");
    for (m, truth, spread) in [
        (s.roll_deg, -1.899, 0.12),
        (s.tilt_deg, -0.672, 0.02),
        (s.pan_deg, 2.424, 0.02),
    ] {
        assert!(
            (m.mean - truth).abs() < 0.03 && m.std < spread,
            "{m:?} vs {truth}"
        );
    }
}

/// How the errors grow with the noise (wide camera, pooled over 20 frames): roughly linearly.
#[test]
fn errors_grow_linearly_with_noise() {
    let cam = wide_camera();
    let t = truth(&cam, 1280, 720);
    let pp = Some((cam.lens.cx(), cam.lens.cy()));
    let rms_f = |sigma: f64| {
        let mut sq = 0.0;
        for seed in 0..10 {
            let frames = noisy_frames(&t, sigma, 20, 100 + seed);
            let c = calibrate_pooled(&frames, pp, HEIGHT, None, &LS).unwrap();
            sq += (c.focal / 650.0 - 1.0).powi(2);
        }
        (sq / 10.0).sqrt()
    };
    let (e1, e2) = (rms_f(0.5), rms_f(2.0));
    eprintln!(
        "wide pooled-20 f rms: {:.3} % at 0.5 px, {:.3} % at 2 px",
        100.0 * e1,
        100.0 * e2
    );
    assert!(e1 < 0.005, "{e1}");
    let ratio = e2 / e1;
    assert!((2.5..6.0).contains(&ratio), "noise x4 gave error x{ratio}");
}

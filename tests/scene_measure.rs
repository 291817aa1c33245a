//! Lane departure (eq. 19) and distance to the vehicle ahead (eq. 20) on synthetic scenes:
//! exact with the true camera, within 1 % with a camera calibrated from noisy lines.

mod scene_common;

use birdseye::camera::Lens;
use birdseye::scene::measure::{self, Side};
use birdseye::scene::synth::{self, Scene};
use birdseye::scene::vp_calibration::{calibrate_pooled, Estimator};
use birdseye::scene::RoadCamera;
use scene_common::*;

/// The camera calibrated from 20 frames of lines with 0.5 px noise (lens distortion and
/// principal point known, as from a checkerboard; focal length from the scene unless given).
fn calibrated(cam: &RoadCamera, w: u32, h: u32, known_focal: Option<f64>) -> RoadCamera {
    let t = truth(cam, w, h);
    let frames = noisy_frames(&t, 0.5, 20, 3);
    let c = calibrate_pooled(
        &frames,
        Some((cam.lens.cx(), cam.lens.cy())),
        HEIGHT,
        known_focal,
        &Estimator::LeastSquares,
    )
    .unwrap();
    let mut k = cam.lens.k;
    k[0][0] = c.focal;
    k[1][1] = c.focal;
    RoadCamera::new(Lens::new(k, cam.lens.dist).unwrap(), c.pose).unwrap()
}

/// Lane departure from two recorded pixels of a marking edge at road distances y1, y2.
fn departure(
    truth_cam: &RoadCamera,
    est: &RoadCamera,
    edge_x: f64,
    y1: f64,
    y2: f64,
    half: f64,
    off: f64,
) -> measure::LaneDeparture {
    let p1 = truth_cam.project_road(edge_x, y1).unwrap();
    let p2 = truth_cam.project_road(edge_x, y2).unwrap();
    measure::lane_departure(est, p1, p2, half, off).unwrap()
}

#[test]
fn lane_departure_is_exact_with_the_true_camera() {
    let cam = wide_camera();
    // Inner edges of the left (x = -1.8) and right (x = 1.8) markings, 0.15 m wide.
    for (edge, side) in [(-1.725, Side::Left), (1.725, Side::Right)] {
        for off in [0.0, 0.3, -0.2] {
            let d = departure(&cam, &cam, edge, 6.0, 25.0, 0.9, off);
            let want = (edge + off).abs() - 0.9;
            assert!(
                (d.distance_m - want).abs() < 1e-6,
                "{} vs {want}",
                d.distance_m
            );
            assert_eq!(d.side, side);
        }
    }
}

#[test]
fn lane_departure_within_one_percent_after_calibration() {
    for (cam, w, h, known_f, ys) in [
        (wide_camera(), 1280, 720, None, (6.0, 20.0)),
        (paper_camera(), 640, 480, Some(2244.18), (20.0, 45.0)),
    ] {
        let est = calibrated(&cam, w, h, known_f);
        for (edge, half) in [(-1.725f64, 0.9), (1.725, 0.9), (1.725, 0.6), (-1.725, 1.2)] {
            let want = edge.abs() - half;
            let d = departure(&cam, &est, edge, ys.0, ys.1, half, 0.0);
            let rel = (d.distance_m - want).abs() / want;
            eprintln!(
                "lane {w}x{h} edge {edge} half {half}: {:.4} m vs {want:.4} ({:.3} %)",
                d.distance_m,
                100.0 * rel
            );
            assert!(
                rel < 0.01,
                "{w}x{h} edge {edge} half {half}: {} vs {want} ({:.2} %)",
                d.distance_m,
                100.0 * rel
            );
        }
    }
}

#[test]
fn lane_departure_from_a_lane_fit() {
    let cam = wide_camera();
    // x = b v + c through two ideal points of the inner edge (a straight lane, no distortion).
    let pin = RoadCamera::pinhole(650.0, 639.5, 359.5, cam.pose).unwrap();
    let (u1, v1) = pin.project_road(1.725, 7.0).unwrap();
    let (u2, v2) = pin.project_road(1.725, 30.0).unwrap();
    let b = (u2 - u1) / (v2 - v1);
    let fit = [0.0, b, u1 - b * v1];
    let d = measure::lane_departure_from_fit(&pin, fit, (700.0, 450.0), 0.9, 0.0).unwrap();
    assert!((d.distance_m - 0.825).abs() < 1e-6, "{}", d.distance_m);
}

#[test]
fn vehicle_distance_within_one_percent() {
    for (cam, w, h, known_f, dists) in [
        (wide_camera(), 1280, 720, None, [8.0, 15.0, 25.0]),
        (paper_camera(), 640, 480, Some(2244.18), [20.0, 30.0, 45.0]),
    ] {
        let est = calibrated(&cam, w, h, known_f);
        for d in dists {
            for x in [0.0, 0.4] {
                let mut scene = Scene::highway();
                let v = scene.vehicle.as_mut().unwrap();
                v.distance = d;
                v.x = x;
                let t = synth::truth(&cam, &scene, w, h).unwrap();
                let vt = t.vehicle.unwrap();
                let front = 1.5;
                let want = vt.range_m - front;
                // The true camera reads the box to within the box's own sampling.
                let exact = measure::vehicle_distance(&cam, vt.bbox, front).unwrap();
                assert!(
                    (exact.distance_m - want).abs() / want < 0.002,
                    "exact {} vs {want}",
                    exact.distance_m
                );
                let m = measure::vehicle_distance(&est, vt.bbox, front).unwrap();
                let rel = (m.distance_m - want).abs() / want;
                eprintln!("vehicle {w}x{h} at {d} m, x {x}: {:.4} vs {want:.4} ({:.3} %, true camera {:.3} %)", m.distance_m, 100.0 * rel, 100.0 * (exact.distance_m - want).abs() / want);
                assert!(
                    rel < 0.01,
                    "{w}x{h} at {d} m, x {x}: {} vs {want} ({:.2} %)",
                    m.distance_m,
                    100.0 * rel
                );
            }
        }
    }
}

#[test]
fn lane_departure_from_a_birds_eye_fit() {
    use birdseye::scene::pose::{apply_homography, RoadRect};
    let cam = RoadCamera::pinhole(650.0, 639.5, 359.5, wide_camera().pose).unwrap();
    let rect = RoadRect {
        x0: -4.0,
        x1: 4.0,
        y0: 5.0,
        y1: 30.0,
    };
    let bev = cam.birds_eye_homography(rect, 400, 1250).unwrap();
    // The right marking's inner edge seen in the bird's-eye image: a vertical line x = const.
    let pts: Vec<(f64, f64)> = [8.0, 20.0]
        .iter()
        .map(|&y| {
            let (u, v) = cam.project_road(1.725, y).unwrap();
            apply_homography(&bev, u, v).unwrap()
        })
        .collect();
    let b = (pts[1].0 - pts[0].0) / (pts[1].1 - pts[0].1);
    let fit = [0.0, b, pts[0].0 - b * pts[0].1];
    let d = measure::lane_departure_from_birds_eye_fit(rect, (400, 1250), fit, 0.9, 0.0).unwrap();
    assert!(
        (d.distance_m - 0.825).abs() < 1e-9 && d.side == Side::Right,
        "{d:?}"
    );
    // A curved lane (x = 1.725 + 0.001 Y² on the road): the distance at the car is still 0.825.
    let sy = 25.0 / 1250.0;
    let j = |y: f64| (30.0 - y) / sy - 0.5;
    let i = |x: f64| (x + 4.0) / 0.02 - 0.5;
    // In bird's-eye pixels: x_road = 1.725 + 0.001 (30 - (j + 0.5) sy)²
    let (j1, j2, j3) = (j(6.0), j(15.0), j(28.0));
    let xs = [6.0, 15.0, 28.0].map(|y: f64| i(1.725 + 0.001 * y * y));
    // Quadratic through the three points (Lagrange).
    let l = |k: usize| -> [f64; 3] {
        let js = [j1, j2, j3];
        let (a, b) = match k {
            0 => (js[1], js[2]),
            1 => (js[0], js[2]),
            _ => (js[0], js[1]),
        };
        let den = (js[k] - a) * (js[k] - b);
        [1.0 / den, -(a + b) / den, a * b / den]
    };
    let mut fit = [0.0; 3];
    for (k, xk) in xs.iter().enumerate() {
        for (f, lk) in fit.iter_mut().zip(l(k)) {
            *f += xk * lk;
        }
    }
    let d = measure::lane_departure_from_birds_eye_fit(rect, (400, 1250), fit, 0.9, 0.0).unwrap();
    assert!((d.distance_m - 0.825).abs() < 1e-9, "{d:?}");
    assert!(measure::lane_departure_from_birds_eye_fit(
        rect,
        (400, 1250),
        [f64::NAN, 0.0, 0.0],
        0.9,
        0.0
    )
    .is_err());
}

/// Issue 12, item 6: the box of a vehicle's rear face seen by rolled cameras. Exact boxes: the
/// rear-face rule is exact, the bottom-centre rule biased by half the rear edge's tilt. With
/// 0.5 px Gaussian noise on each side of the box (many frames), the rear-face rule's median
/// error is no worse than bottom-centre's, and below the farthest-bottom-point rule's.
#[test]
fn rear_face_rule_is_exact_and_robust_to_box_noise() {
    use birdseye::scene::rng::Rng;
    use birdseye::scene::Pose;
    let cams = [
        (1920.0, 1080.0, 1400.0, 1.2, 6.5, -1.7, 1.45),
        (1920.0, 1080.0, 1400.0, -1.2, 6.5, 1.7, 1.45),
        (1280.0, 720.0, 900.0, 2.0, 4.0, 1.0, 1.3),
    ];
    let mut errs: [Vec<f64>; 3] = [Vec::new(), Vec::new(), Vec::new()];
    let mut rng = Rng::new(12);
    for (w, h, f, r, t, p, ch) in cams {
        let cam = RoadCamera::pinhole(
            f,
            (w - 1.0) / 2.0,
            (h - 1.0) / 2.0,
            Pose::from_degrees(r, t, p, ch),
        )
        .unwrap();
        for d in [10.0, 15.0, 20.0, 30.0, 40.0] {
            for x in [-0.6, 0.0, 0.8] {
                let (xl, xr, top) = (x - 0.9, x + 0.9, 1.5);
                let mut b = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
                for (xx, z) in [(xl, 0.0), (xr, 0.0), (xl, top), (xr, top)] {
                    let (u, v) = cam.project(nalgebra::Vector3::new(xx, d, z)).unwrap();
                    b = [b[0].min(u), b[1].min(v), b[2].max(u), b[3].max(v)];
                }
                let truth = f64::hypot(x, d);
                let bbox = [b[0], b[1], b[2] - b[0], b[3] - b[1]];
                let exact = measure::vehicle_distance_rear_face(&cam, bbox, 0.0).unwrap();
                assert!(
                    (exact.distance_m / truth - 1.0).abs() < 1e-6,
                    "rear face, exact box: {} vs {truth}",
                    exact.distance_m
                );
                for _ in 0..40 {
                    let n: Vec<f64> = (0..4).map(|_| 0.5 * rng.normal()).collect();
                    let nb = [
                        b[0] + n[0],
                        b[1] + n[1],
                        b[2] - b[0] + n[2] - n[0],
                        b[3] - b[1] + n[3] - n[1],
                    ];
                    let rel = |v: f64| (v / truth - 1.0).abs();
                    errs[0].push(rel(measure::vehicle_distance_rear_face(&cam, nb, 0.0)
                        .unwrap()
                        .distance_m));
                    errs[1].push(rel(measure::vehicle_distance_bottom_centre(&cam, nb, 0.0)
                        .unwrap()
                        .distance_m));
                    errs[2].push(rel(measure::vehicle_distance(&cam, nb, 0.0)
                        .unwrap()
                        .distance_m));
                }
            }
        }
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(|a, b| a.total_cmp(b));
        v[v.len() / 2]
    };
    let [a, b, c] = &mut errs;
    let (ma, mb, mc) = (med(a), med(b), med(c));
    eprintln!(
        "median |error| at 0.5 px box noise over {} boxes: rear face {:.3} %, bottom centre {:.3} %, farthest bottom point {:.3} %",
        a.len(),
        100.0 * ma,
        100.0 * mb,
        100.0 * mc
    );
    assert!(ma <= mb, "rear face {ma} vs bottom centre {mb}");
    assert!(ma <= mc, "rear face {ma} vs farthest bottom point {mc}");
}

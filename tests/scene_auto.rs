//! Automatic calibration: segments found by the crate's edge and Hough stages in rendered
//! frames (and truth segments with clutter), sorted, RANSAC, calibrated with no marking.

mod common;
mod scene_common;

use birdseye::frame::Gray8;
use birdseye::scene::auto::{self, AutoConfig};
use birdseye::scene::rng::Rng;
use birdseye::scene::synth::{self, RenderConfig, Scene};
use birdseye::scene::vanishing::Segment;
use birdseye::scene::RoadCamera;
use birdseye::stages::gray::cpu::gray;
use scene_common::*;

fn frame(cam: &RoadCamera, w: u32, h: u32, seed: u64) -> Gray8 {
    let p = RenderConfig {
        noise_seed: seed,
        ..RenderConfig::new(w, h)
    };
    gray(&synth::render(cam, &Scene::highway(), &p).unwrap())
}

fn check(
    name: &str,
    cam: &RoadCamera,
    c: &birdseye::scene::vp_calibration::Calibration,
    f_tol: f64,
    a_tol: f64,
) {
    let fe = c.focal / cam.lens.fx() - 1.0;
    let ae = angle_errors(&c.pose, &cam.pose);
    eprintln!(
        "{name}: f {:.2} ({:+.3} %), angle errors {:?} deg",
        c.focal,
        100.0 * fe,
        ae
    );
    assert!(fe.abs() < f_tol, "{name}: f error {:.3} %", 100.0 * fe);
    for e in ae {
        assert!(e.abs() < a_tol, "{name}: angle error {e}");
    }
}

/// Rendered frames (sensor noise 3 grey levels, anti-aliased, the wide camera distorted):
/// angles within 0.2 degrees; f within 2 % for the wide camera (3 frames pooled). The paper's
/// nearly level narrow camera puts the vertical point 191,000 px away: its per-frame f scatters
/// by about 12 %, so 10 pooled frames are held to 5 % only (see the note).
#[test]
fn rendered_frames_calibrate_automatically() {
    for (name, cam, w, h, n, f_tol) in [
        ("wide 1280x720", wide_camera(), 1280, 720, 3, 0.02),
        ("paper 640x480", paper_camera(), 640, 480, 10, 0.05),
    ] {
        let frames: Vec<(Vec<Segment>, [u32; 2])> = (0..n)
            .map(|k| {
                let g = frame(&cam, w, h, 10 + k);
                (auto::detect_segments(&g, Some(&cam.lens)).unwrap(), [w, h])
            })
            .collect();
        let pp = Some((cam.lens.cx(), cam.lens.cy()));
        let seq =
            auto::calibrate_sequence(&frames, pp, HEIGHT, None, &AutoConfig::default()).unwrap();
        assert!(seq.failed.is_empty(), "{:?}", seq.failed);
        eprintln!(
            "{name}: {} lane-like and {} near-vertical inliers; per frame {:?}",
            seq.road_lines, seq.vertical_lines, seq.stats
        );
        check(name, &cam, &seq.pooled, f_tol, 0.2);
        // The road vanishing point itself, to a pixel.
        let t = truth(&cam, w, h);
        let d = (seq.pooled.road_vp[0] - t.road_vanishing_point[0])
            .hypot(seq.pooled.road_vp[1] - t.road_vanishing_point[1]);
        assert!(d < 1.0, "{name}: road vanishing point off by {d} px");
    }
}

/// Truth lines broken into pieces, with clutter (random segments, horizontal edges): RANSAC
/// keeps the right ones.
#[test]
fn truth_segments_with_clutter() {
    let cam = wide_camera();
    let t = truth(&cam, 1280, 720);
    let lines = t.line_set();
    let mut rng = Rng::new(9);
    let mut segs: Vec<Segment> = Vec::new();
    let pieces = |s: &Segment, n: usize, out: &mut Vec<Segment>, rng: &mut Rng| {
        for k in 0..n {
            let (a, b) = (k as f64 / n as f64, (k as f64 + 0.8) / n as f64);
            let p = |f: f64| [s[0] + f * (s[2] - s[0]), s[1] + f * (s[3] - s[1])];
            let (p, q) = (p(a), p(b));
            out.push([
                p[0] + 0.5 * rng.normal(),
                p[1] + 0.5 * rng.normal(),
                q[0] + 0.5 * rng.normal(),
                q[1] + 0.5 * rng.normal(),
            ]);
        }
    };
    for s in &lines.road {
        pieces(s, 3, &mut segs, &mut rng);
    }
    for s in &lines.vertical {
        pieces(s, 2, &mut segs, &mut rng);
    }
    let good = segs.len();
    for _ in 0..good {
        let (x, y) = (1280.0 * rng.uniform(), 720.0 * rng.uniform());
        let a = std::f64::consts::PI * rng.uniform();
        let l = 30.0 + 150.0 * rng.uniform();
        segs.push([x, y, x + l * a.cos(), y + l * a.sin()]);
    }
    for k in 0..10 {
        let y = 400.0 + 30.0 * k as f64;
        segs.push([100.0, y, 300.0, y + 2.0]);
    }
    let r = auto::calibrate_segments(
        &segs,
        [1280, 720],
        Some((639.5, 359.5)),
        HEIGHT,
        None,
        &AutoConfig::default(),
    )
    .unwrap();
    check("clutter", &cam, &r.calibration, 0.02, 0.2);
    assert!(r.road_inliers >= lines.road.len() * 2, "{}", r.road_inliers);
}

#[test]
fn a_frame_without_vertical_structure_is_a_clear_error() {
    let cam = wide_camera();
    let mut scene = Scene::highway();
    scene.poles.clear();
    scene.vehicle = None;
    let p = RenderConfig::new(1280, 720);
    let g = gray(&synth::render(&cam, &scene, &p).unwrap());
    let e = auto::calibrate_frame(
        &g,
        &|f: &Gray8| auto::detect_segments(f, Some(&cam.lens)),
        None,
        HEIGHT,
        None,
        &AutoConfig::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("near-vertical"), "{e}");
}

/// The Udacity road frames, undistorted with OpenCV's checkerboard calibration: the road
/// vanishing point found automatically is compared with the lane lines' (the bird's-eye source
/// quadrilateral of opencv_ref meets at (642.8, 416.2) on straight_lines1). These highway
/// frames hold almost no vertical structure (a few sign posts and tree trunks under 40 px), so
/// the focal length they give is reported in the note, not held to a bound.
#[test]
fn udacity_road_vanishing_point_and_missing_verticals() {
    let cal: serde_json::Value =
        birdseye::json::read_json(&common::opencv_ref("udacity_calibration.json")).unwrap();
    let k: [[f64; 3]; 3] = serde_json::from_value(cal["camera_matrix"].clone()).unwrap();
    let d: Vec<f64> = serde_json::from_value(cal["dist_coeffs_k1k2p1p2k3"].clone()).unwrap();
    let lens =
        birdseye::camera::Lens::new(k, birdseye::camera::Distortion::from_slice(&d).unwrap())
            .unwrap();
    let dir = common::data_dir().join("udacity_advanced_lane_lines/test_images");
    let p = AutoConfig::default();
    for (name, reference) in [
        ("straight_lines1.jpg", Some((642.8, 416.2))),
        ("straight_lines2.jpg", None),
    ] {
        let g = Gray8::load(&dir.join(name)).unwrap();
        let segs = auto::detect_segments(&g, Some(&lens)).unwrap();
        let lines = auto::classify(&segs, [g.width, g.height], &p);
        let vp = birdseye::scene::vp_calibration::vanishing_point(
            &lines.road,
            &birdseye::scene::vp_calibration::Estimator::Ransac(p.ransac),
            "lane-like",
        )
        .unwrap();
        eprintln!(
            "{name}: road vanishing point ({:.1}, {:.1}) from {} of {} lane-like segments",
            vp.u,
            vp.v,
            vp.inliers.len(),
            lines.road.len()
        );
        if let Some((u, v)) = reference {
            let dist = (vp.u - u).hypot(vp.v - v);
            eprintln!(
                "  differs from the lane lines' by ({:+.1}, {:+.1}) px",
                vp.u - u,
                vp.v - v
            );
            assert!(dist < 8.0, "{dist}");
        }
        // The figure for the note: what the few near-vertical fragments give, if anything.
        match auto::calibrate_segments(&segs, [g.width, g.height], Some((lens.cx(), lens.cy())), 1.2, None, &p) {
            Ok(r) => eprintln!(
                "  f {:.1} px from {} near-vertical segments ({:+.1} % from the checkerboard's {:.1})",
                r.calibration.focal,
                r.vertical_inliers,
                100.0 * (r.calibration.focal / lens.fx() - 1.0),
                lens.fx()
            ),
            Err(e) => eprintln!("  no focal length: {e}"),
        }
    }
}

//! The bird's-eye homography of a RoadCamera, applied by the warp stage (with its fused lens
//! undistortion) to a rendered frame: the markings come out straight, vertical and metric.

mod scene_common;

use birdseye::frame::Gray8;
use birdseye::scene::pose::{to_rows, RoadRect};
use birdseye::scene::synth::{self, RenderConfig, Scene};
use birdseye::scene::RoadCamera;
use birdseye::stages::gray::cpu::gray;
use birdseye::stages::warp::{cpu::warp_gray, Border, WarpConfig};
use nalgebra::Matrix3;
use scene_common::*;

const RECT: RoadRect = RoadRect {
    x0: -4.0,
    x1: 4.0,
    y0: 5.0,
    y1: 30.0,
};
const W: u32 = 400; // 2 cm per pixel
const H: u32 = 1250;

fn birds_eye(cam: &RoadCamera, frame: &Gray8) -> Gray8 {
    let h = cam.birds_eye_homography(RECT, W, H).unwrap();
    let spec = WarpConfig {
        homography: to_rows(&h),
        out_width: W,
        out_height: H,
        border: Border::Constant([0, 0, 0, 255]),
        lens: Some(cam.lens),
    };
    warp_gray(frame, &spec).unwrap()
}

fn at(img: &Gray8, x: f64, y: f64) -> u8 {
    let i = ((x - RECT.x0) / (RECT.x1 - RECT.x0) * W as f64 - 0.5).round() as u32;
    let j = ((RECT.y1 - y) / (RECT.y1 - RECT.y0) * H as f64 - 0.5).round() as u32;
    img.get(i, j)
}

fn check_markings(bev: &Gray8) {
    for k in 0..24 {
        let y = 5.5 + k as f64;
        assert!(
            at(bev, -1.8, y) > 180,
            "solid marking at {y} m: {}",
            at(bev, -1.8, y)
        );
        assert!(
            at(bev, -1.8 + 0.2, y) < 140 && at(bev, -1.8 - 0.2, y) < 140,
            "marking wider than 0.15 m at {y} m"
        );
        assert!(at(bev, 0.0, y) < 140, "asphalt at {y} m");
    }
    // The dashes: 3 m of paint every 9 m.
    for (y, paint) in [
        (9.5, true),
        (11.5, true),
        (13.5, false),
        (16.5, false),
        (19.0, true),
        (26.0, false),
    ] {
        assert_eq!(
            at(bev, 1.8, y) > 180,
            paint,
            "dash at {y} m: {}",
            at(bev, 1.8, y)
        );
    }
}

#[test]
fn birds_eye_view_of_a_distorted_frame_is_metric() {
    let cam = wide_camera();
    let mut scene = Scene::highway();
    scene.vehicle = None;
    let p = RenderConfig {
        noise_sigma: 0.0,
        ..RenderConfig::new(1280, 720)
    };
    let frame = gray(&synth::render(&cam, &scene, &p).unwrap());
    check_markings(&birds_eye(&cam, &frame));
}

/// The IMU update: the camera pitches by 0.8 degrees; R' = dR R gives the new homography and the
/// bird's-eye view stays put.
#[test]
fn imu_rotation_update_keeps_the_birds_eye_view_still() {
    let cam = wide_camera();
    let mut scene = Scene::highway();
    scene.vehicle = None;
    let d = 0.8f64.to_radians();
    // A pitch about the camera's own x axis.
    let dr = Matrix3::new(1.0, 0.0, 0.0, 0.0, d.cos(), -d.sin(), 0.0, d.sin(), d.cos());
    let moved = RoadCamera::with_rotation(cam.lens, dr * cam.rotation, cam.pose.height).unwrap();
    let p = RenderConfig {
        noise_sigma: 0.0,
        ..RenderConfig::new(1280, 720)
    };
    let frame = gray(&synth::render(&moved, &scene, &p).unwrap());
    check_markings(&birds_eye(&moved, &frame));
    assert_eq!(dash_mismatches(&birds_eye(&moved, &frame)), 0);
    // With the stale homography the dashes land at the wrong distances.
    let stale = dash_mismatches(&birds_eye(&cam, &frame));
    assert!(stale >= 5, "{stale}");
}

/// Probes along the dashed marking (away from the dash ends) that disagree with 3 m on, 6 m off.
fn dash_mismatches(bev: &Gray8) -> usize {
    (0..96)
        .map(|k| 5.5 + 0.25 * k as f64)
        .filter(|y| {
            let phase = y.rem_euclid(9.0);
            phase.min(9.0 - phase).min((phase - 3.0).abs()) > 0.3
        })
        .filter(|&y| (at(bev, 1.8, y) > 180) != (y.rem_euclid(9.0) < 3.0))
        .count()
}

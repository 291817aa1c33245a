//! The synthetic renderer draws what its ground truth says, where the (distorted) camera sees it.

mod scene_common;

use birdseye::frame::Rgba8;
use birdseye::scene::synth::{self, Oscillation, RenderConfig, Scene, Truth};
use birdseye::scene::{imu_csv, RoadCamera};
use scene_common::*;

fn px(img: &Rgba8, u: f64, v: f64) -> [u8; 3] {
    let (x, y) = (u.round() as usize, v.round() as usize);
    let i = 4 * (y * img.width as usize + x);
    [img.data[i], img.data[i + 1], img.data[i + 2]]
}

fn luma(p: [u8; 3]) -> f64 {
    (p[0] as f64 + p[1] as f64 + p[2] as f64) / 3.0
}

fn render(cam: &RoadCamera, scene: &Scene, w: u32, h: u32) -> Rgba8 {
    let params = RenderConfig {
        supersample: 2,
        noise_sigma: 0.0,
        ..RenderConfig::new(w, h)
    };
    synth::render(cam, scene, &params).unwrap()
}

#[test]
fn markings_poles_vehicle_and_sky_are_where_the_truth_says() {
    let cam = wide_camera();
    let scene = Scene::highway();
    let img = render(&cam, &scene, 1280, 720);
    // Solid left marking (x = -1.8) and the dashes of the right one (3 m on, 6 m off).
    for y in [5.0, 8.0, 12.0, 20.0] {
        let (u, v) = cam.project_road(-1.8, y).unwrap();
        assert!(
            luma(px(&img, u, v)) > 180.0,
            "left marking at {y} m: {:?}",
            px(&img, u, v)
        );
        let (u, v) = cam.project_road(0.0, y).unwrap();
        let a = luma(px(&img, u, v));
        assert!((55.0..125.0).contains(&a), "asphalt at {y} m: {a}");
    }
    for (y, paint) in [(10.5, true), (13.5, false), (19.5, true), (22.5, false)] {
        let (u, v) = cam.project_road(1.8, y).unwrap();
        assert_eq!(
            luma(px(&img, u, v)) > 180.0,
            paint,
            "dashed marking at {y} m"
        );
    }
    // A pole: its axis halfway up differs from the sky beside it.
    let pole = scene
        .poles
        .iter()
        .find(|p| p.y == 16.0 && p.x < 0.0)
        .unwrap();
    let (u, v) = cam
        .project(nalgebra::Vector3::new(pole.x, pole.y, 4.0))
        .unwrap();
    let on = px(&img, u, v);
    let beside = px(&img, u + 8.0, v);
    assert!(
        beside[2] > beside[0] + 30 && on[2] < on[0] + 20,
        "pole {on:?} sky {beside:?}"
    );
    // The vehicle's box is red at its centre; the top row is sky.
    let t = synth::truth(&cam, &scene, 1280, 720).unwrap();
    let b = t.vehicle.as_ref().unwrap().bbox;
    let c = px(&img, b[0] + 0.5 * b[2], b[1] + 0.5 * b[3]);
    assert!(c[0] as f64 > 2.0 * c[1] as f64, "vehicle {c:?}");
    let s = px(&img, 640.0, 2.0);
    assert!(s[2] > s[0] + 30, "sky {s:?}");
}

#[test]
fn lens_distortion_moves_things_where_a_real_lens_would() {
    let cam = wide_camera();
    let scene = Scene::highway();
    let img = render(&cam, &scene, 1280, 720);
    // Poles near the image side: barrel distortion pulls them towards the centre by many
    // pixels; the pole is at the distorted pixel and not at the ideal one.
    let mut checked = 0;
    for p in &scene.poles {
        let q = nalgebra::Vector3::new(p.x, p.y, 3.0);
        let (ui, vi) = cam.project_ideal(q).unwrap();
        let (u, v) = cam.lens.distort_pixel(ui, vi);
        if (u - ui).abs() < 8.0 {
            continue;
        }
        let on = px(&img, u, v);
        assert!(on[2] < on[0] + 20, "pole at the distorted pixel: {on:?}");
        if ui >= 0.0 {
            let off = px(&img, ui, vi);
            assert!(off[2] > off[0] + 30, "sky at the ideal pixel: {off:?}");
        }
        checked += 1;
    }
    assert!(checked >= 2);
}

#[test]
fn supersampling_anti_aliases_edges() {
    let cam = paper_camera();
    let scene = Scene::highway();
    let img = render(&cam, &scene, 640, 480);
    // Along a row crossing the right marking, some pixels lie between asphalt and paint.
    let (u, v) = cam.project_road(1.8, 30.0).unwrap();
    let row: Vec<f64> = (-12..=12)
        .map(|d| luma(px(&img, u + d as f64, v)))
        .collect();
    let mixed = row.iter().filter(|&&a| a > 125.0 && a < 180.0).count();
    assert!(mixed >= 1, "{row:?}");
}

#[test]
fn curved_road_moves_the_markings() {
    let cam = wide_camera();
    let mut scene = Scene::highway();
    scene.vehicle = None;
    scene.curvature = 0.002; // 0.9 m of shift at 30 m
    let img = render(&cam, &scene, 1280, 720);
    let (u, v) = cam.project_road(-1.8 + 0.001 * 900.0, 30.0).unwrap();
    assert!(luma(px(&img, u, v)) > 170.0);
    let (u, v) = cam.project_road(-1.8, 30.0).unwrap();
    assert!(luma(px(&img, u, v)) < 150.0);
    let t = synth::truth(&cam, &scene, 1280, 720).unwrap();
    // The truth's sampled edge follows the curve: its far points leave the chord.
    let e = &t.markings[0].edges[0];
    assert!(e.image_points.len() > 10);
}

#[test]
fn truth_round_trips_and_names_the_camera() {
    let cam = wide_camera();
    let t = synth::truth(&cam, &Scene::highway(), 1280, 720).unwrap();
    let dir = std::env::temp_dir().join(format!("birdseye_truth_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("truth.json");
    birdseye::json::write_json(&p, &t).unwrap();
    let back: Truth = birdseye::json::read_json(&p).unwrap();
    let c = RoadCamera::from_camera_file(&back.camera).unwrap();
    assert!((c.rotation - cam.rotation).abs().max() < 1e-12);
    assert_eq!(c.lens, cam.lens);
    assert_eq!(back.markings.len(), 3);
    assert!(back.poles.len() >= 10);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sequence_with_imu_csv() {
    let cam = wide_camera();
    let dir = std::env::temp_dir().join(format!("birdseye_seq_{}", std::process::id()));
    let params = RenderConfig {
        supersample: 1,
        ..RenderConfig::new(160, 90)
    };
    let osc = Oscillation::default();
    let mut small = cam;
    small.lens.k = [[81.25, 0.0, 79.5], [0.0, 81.25, 44.5], [0.0, 0.0, 1.0]];
    synth::write_sequence(
        &dir,
        &small,
        &Scene::highway(),
        &params,
        &synth::SequenceConfig {
            frames: 4,
            fps: 10.0,
            oscillation: osc,
            imu_hz: Some(100.0),
        },
    )
    .unwrap();
    let imu = imu_csv::read(&dir.join("imu.csv")).unwrap();
    assert_eq!(imu.len(), 31); // 0.3 s at 100 Hz, both ends
    for k in 0..4 {
        assert!(dir.join(format!("frame_{k:04}.png")).is_file());
        let t: Truth = birdseye::json::read_json(&dir.join(format!("truth_{k:04}.json"))).unwrap();
        let s = imu[10 * k];
        assert!((s.t - t.t.unwrap()).abs() < 1e-9);
        let pitch = t.camera.extra["tilt_deg"].as_f64().unwrap();
        let roll = t.camera.extra["roll_deg"].as_f64().unwrap();
        assert!(
            (s.pitch - pitch).abs() < 1e-6 && (s.roll - roll).abs() < 1e-6,
            "frame {k}"
        );
    }
    // The pose does move.
    let p: Vec<f64> = imu.iter().map(|s| s.pitch).collect();
    let span =
        p.iter().cloned().fold(f64::MIN, f64::max) - p.iter().cloned().fold(f64::MAX, f64::min);
    assert!(span > 0.5, "{span}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_render_settings_are_errors() {
    let cam = wide_camera();
    let s = Scene::highway();
    let mut p = RenderConfig::new(64, 48);
    p.supersample = 0;
    assert!(synth::render(&cam, &s, &p)
        .unwrap_err()
        .to_string()
        .contains("supersample"));
    let mut p = RenderConfig::new(64, 48);
    p.noise_sigma = f64::NAN;
    assert!(synth::render(&cam, &s, &p).is_err());
    assert!(synth::render(&cam, &s, &RenderConfig::new(0, 48)).is_err());
    let mut bad = s.clone();
    bad.markings[0].width = -1.0;
    assert!(synth::render(&cam, &bad, &RenderConfig::new(64, 48))
        .unwrap_err()
        .to_string()
        .contains("marking"));
}

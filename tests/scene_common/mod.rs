//! Cameras and helpers shared by the scene tests.
#![allow(dead_code)]

use birdseye::camera::{Distortion, Lens};
use birdseye::scene::rng::Rng;
use birdseye::scene::synth::{self, Scene, Truth};
use birdseye::scene::vp_calibration::LineSet;
use birdseye::scene::{Pose, RoadCamera};

pub const HEIGHT: f64 = 1.28;

/// The paper's setup (Xu & Wang 2012, table 1): 640x480, f = 2244.18 px, h = 1.28 m, angles
/// -1.899, -0.672, 2.424 degrees taken as roll, tilt, pan.
pub fn paper_camera() -> RoadCamera {
    RoadCamera::pinhole(
        2244.18,
        319.5,
        239.5,
        Pose::from_degrees(-1.899, -0.672, 2.424, HEIGHT),
    )
    .unwrap()
}

/// A wide-angle 1280x720 dash camera (f = 650 px, about 89 degrees across) with barrel
/// distortion, tilted 6 degrees down.
pub fn wide_camera() -> RoadCamera {
    let lens = Lens::new(
        [[650.0, 0.0, 639.5], [0.0, 650.0, 359.5], [0.0, 0.0, 1.0]],
        Distortion {
            k1: -0.25,
            k2: 0.06,
            ..Default::default()
        },
    )
    .unwrap();
    RoadCamera::new(lens, Pose::from_degrees(1.2, 6.0, -1.5, HEIGHT)).unwrap()
}

pub fn truth(cam: &RoadCamera, w: u32, h: u32) -> Truth {
    synth::truth(cam, &Scene::highway(), w, h).unwrap()
}

/// `frames` noisy copies of the truth's lines (Gaussian `sigma` px on every endpoint).
pub fn noisy_frames(t: &Truth, sigma: f64, frames: usize, seed: u64) -> Vec<LineSet> {
    let base = t.line_set();
    let mut rng = Rng::new(seed);
    (0..frames)
        .map(|_| LineSet {
            image_size: base.image_size,
            road: synth::jitter(&base.road, sigma, &mut rng),
            vertical: synth::jitter(&base.vertical, sigma, &mut rng),
        })
        .collect()
}

pub fn angle_errors(est: &Pose, truth: &Pose) -> [f64; 3] {
    let a = est.degrees();
    let b = truth.degrees();
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

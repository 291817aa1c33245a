//! The built-in default input: the synthetic highway scene (`scene::synth`) seen by a known
//! dash camera, so `birdseye run` and `birdseye bench` work on a fresh machine with no data.

use super::pose::{to_rows, Pose, RoadCamera, RoadRect};
use super::synth::{render, RenderConfig, Scene};
use crate::camera::{Distortion, Lens};
use crate::error::Result;
use crate::frame::Rgba8;

pub const WIDTH: u32 = 1280;
pub const HEIGHT: u32 = 720;

/// The road the default bird's-eye view covers: 12 m across, from 5 m to 35 m ahead.
pub const ROAD: RoadRect = RoadRect {
    x0: -6.0,
    x1: 6.0,
    y0: 5.0,
    y1: 35.0,
};

/// A 1280x720 camera with f = 1000 px and mild barrel distortion, 1.5 m up, tilted 3.5 degrees
/// down, slightly panned and rolled.
pub fn camera() -> Result<RoadCamera> {
    let lens = Lens::new(
        [
            [1000.0, 0.0, WIDTH as f64 / 2.0],
            [0.0, 1000.0, HEIGHT as f64 / 2.0],
            [0.0, 0.0, 1.0],
        ],
        Distortion::from_slice(&[-0.12, 0.02, 0.0, 0.0, 0.0])?,
    )?;
    RoadCamera::new(lens, Pose::from_degrees(0.4, 3.5, -0.8, 1.5))
}

pub fn lens() -> Result<Lens> {
    Ok(camera()?.lens)
}

/// Bird's-eye homography (undistorted source pixel -> output pixel) of [`ROAD`].
pub fn bev_homography(w: u32, h: u32) -> Result<[[f64; 3]; 3]> {
    Ok(to_rows(&camera()?.birds_eye_homography(ROAD, w, h)?))
}

/// The rendered frame (distorted, with sensor noise).
pub fn frame() -> Result<Rgba8> {
    render(
        &camera()?,
        &Scene::highway(),
        &RenderConfig::new(WIDTH, HEIGHT),
    )
}

//! The built-in default input: a road frame rendered from a known camera, so `birdseye run`
//! and `birdseye bench` work on a fresh machine with no data.

use birdseye::camera::{Distortion, Lens};
use birdseye::frame::Rgba8;
use birdseye::stages::warp::four_point_homography;
use birdseye::Result;

pub const WIDTH: u32 = 1280;
pub const HEIGHT: u32 = 720;
const FOCAL: f64 = 1000.0;
const CAMERA_HEIGHT_M: f64 = 1.5;
const TILT_RAD: f64 = 0.06;

/// The built-in camera's lens: mild barrel distortion, like a dash camera's.
pub fn lens() -> Result<Lens> {
    Lens::new(
        [
            [FOCAL, 0.0, WIDTH as f64 / 2.0],
            [0.0, FOCAL, HEIGHT as f64 / 2.0],
            [0.0, 0.0, 1.0],
        ],
        Distortion::from_slice(&[-0.12, 0.02, 0.0, 0.0, 0.0])?,
    )
}

/// Undistorted pixel of the road point (x right, y ahead, metres).
fn project(x: f64, y: f64) -> (f64, f64) {
    let (s, c) = TILT_RAD.sin_cos();
    // Camera axes: x right, y down, z forward; tilted down by TILT_RAD.
    let yc = CAMERA_HEIGHT_M * c - y * s;
    let zc = CAMERA_HEIGHT_M * s + y * c;
    (
        FOCAL * x / zc + WIDTH as f64 / 2.0,
        FOCAL * yc / zc + HEIGHT as f64 / 2.0,
    )
}

/// Road point of an undistorted pixel, or None at or above the horizon.
fn unproject(u: f64, v: f64) -> Option<(f64, f64)> {
    let (s, c) = TILT_RAD.sin_cos();
    let (dx, dy) = (
        (u - WIDTH as f64 / 2.0) / FOCAL,
        (v - HEIGHT as f64 / 2.0) / FOCAL,
    );
    // Ray (dx, dy, 1) in camera axes; its downward component in road axes.
    let down = dy * c + s;
    if down <= 1e-9 {
        return None;
    }
    let t = CAMERA_HEIGHT_M / down;
    Some((t * dx, t * (c - dy * s)))
}

/// Bird's-eye homography (undistorted source pixel -> output pixel) covering X in [-6, 6] m,
/// Y in [5, 35] m on a `w` x `h` output.
pub fn bev_homography(w: u32, h: u32) -> Result<[[f64; 3]; 3]> {
    let corners = [(-6.0, 35.0), (6.0, 35.0), (6.0, 5.0), (-6.0, 5.0)];
    let src = corners.map(|(x, y)| {
        let (u, v) = project(x, y);
        [u, v]
    });
    let (w, h) = (w as f64 - 1.0, h as f64 - 1.0);
    let dst = [[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]];
    four_point_homography(&src, &dst)
}

/// A lane scene: asphalt with grain, a solid left and a dashed right marking 1.8 m either side,
/// sky above the horizon, rendered through the distorted lens (2x2 supersampling).
pub fn frame() -> Result<Rgba8> {
    let lens = lens()?;
    let mut data = vec![0u8; (WIDTH * HEIGHT * 4) as usize];
    for v in 0..HEIGHT {
        for u in 0..WIDTH {
            let mut acc = [0.0f64; 3];
            for (du, dv) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                let (uu, vu) = lens.undistort_pixel(u as f64 + du, v as f64 + dv);
                let c = shade(uu, vu);
                for k in 0..3 {
                    acc[k] += c[k] / 4.0;
                }
            }
            let i = 4 * (v * WIDTH + u) as usize;
            for k in 0..3 {
                data[i + k] = acc[k].round().clamp(0.0, 255.0) as u8;
            }
            data[i + 3] = 255;
        }
    }
    Rgba8::from_vec(WIDTH, HEIGHT, data)
}

fn shade(u: f64, v: f64) -> [f64; 3] {
    let Some((x, y)) = unproject(u, v) else {
        return [150.0, 180.0, 215.0];
    };
    // Deterministic grain from the road position.
    let grain = ((x * 37.1).sin() * (y * 11.3).cos() * 43758.5)
        .fract()
        .abs()
        * 18.0;
    let asphalt = 70.0 + grain;
    let on_left = (x + 1.8).abs() < 0.075;
    let on_right = (x - 1.8).abs() < 0.075 && (y % 9.0) < 3.0;
    if on_left {
        [230.0, 190.0, 40.0]
    } else if on_right {
        [235.0, 235.0, 235.0]
    } else {
        [asphalt, asphalt, asphalt + 4.0]
    }
}

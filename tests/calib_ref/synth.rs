//! Renders a chessboard as a distorted camera sees it (2x2 supersampled, with noise), for
//! tests with known ground truth.
#![allow(dead_code)]

use birdseye::calib::model::Pose;
use birdseye::calib::Pattern;
use birdseye::camera::Lens;
use birdseye::Gray8;
use nalgebra::Vector3;

pub fn render_board(
    lens: &Lens,
    pose: &Pose,
    pattern: Pattern,
    square: f64,
    size: [u32; 2],
    seed: u64,
) -> Gray8 {
    let r = pose.rotation();
    let rt = r.transpose();
    let t = Vector3::from(pose.t);
    let rtt = rt * t;
    let (w, h) = (size[0] as usize, size[1] as usize);
    let mut data = vec![0u8; w * h];
    let mut state = seed | 1;
    let mut noise = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state % 7) as f64) - 3.0
    };
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (dx, dy) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                let (u, v) = lens.undistort_pixel(x as f64 + dx, y as f64 + dy);
                let d = Vector3::new(
                    (u - lens.cx()) / lens.fx(),
                    (v - lens.cy()) / lens.fy(),
                    1.0,
                );
                let rd = rt * d;
                let value = if rd.z.abs() < 1e-12 {
                    90.0
                } else {
                    let s = rtt.z / rd.z;
                    let b = rd * s - rtt;
                    let (i, j) = (b.x / square, b.y / square);
                    let inside = |a: f64, n: usize, m: f64| a >= -1.0 - m && a <= n as f64 + m;
                    if s <= 0.0 || !inside(i, pattern.cols, 0.6) || !inside(j, pattern.rows, 0.6) {
                        90.0
                    } else if !inside(i, pattern.cols, 0.0) || !inside(j, pattern.rows, 0.0) {
                        235.0
                    } else if (i.floor() as i64 + j.floor() as i64).rem_euclid(2) == 0 {
                        25.0
                    } else {
                        230.0
                    }
                };
                acc += value / 4.0;
            }
            data[y * w + x] = (acc + noise()).round().clamp(0.0, 255.0) as u8;
        }
    }
    Gray8::from_vec(size[0], size[1], data).unwrap()
}

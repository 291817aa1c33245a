//! Drawing detected corners on a photo, like OpenCV's drawChessboardCorners: one colour per
//! row, consecutive corners joined.

use super::Pattern;
use crate::frame::Rgba8;

const COLOURS: [[u8; 3]; 6] = [
    [255, 0, 0],
    [255, 128, 0],
    [200, 200, 0],
    [0, 200, 0],
    [0, 128, 255],
    [200, 0, 255],
];

fn put(img: &mut Rgba8, x: i64, y: i64, c: [u8; 3]) {
    if x < 0 || y < 0 || x >= img.width as i64 || y >= img.height as i64 {
        return;
    }
    let i = 4 * (y as usize * img.width as usize + x as usize);
    img.data[i..i + 3].copy_from_slice(&c);
    img.data[i + 3] = 255;
}

fn line(img: &mut Rgba8, a: [f64; 2], b: [f64; 2], c: [u8; 3]) {
    let n = ((b[0] - a[0]).abs().max((b[1] - a[1]).abs()).ceil() as usize).clamp(1, 20000);
    for k in 0..=n {
        let t = k as f64 / n as f64;
        let x = a[0] + t * (b[0] - a[0]);
        let y = a[1] + t * (b[1] - a[1]);
        put(img, x.round() as i64, y.round() as i64, c);
    }
}

fn circle(img: &mut Rgba8, p: [f64; 2], r: f64, c: [u8; 3]) {
    let steps = (8.0 * r).ceil() as usize;
    for k in 0..steps {
        let a = k as f64 / steps as f64 * std::f64::consts::TAU;
        put(
            img,
            (p[0] + r * a.cos()).round() as i64,
            (p[1] + r * a.sin()).round() as i64,
            c,
        );
    }
}

pub fn draw_corners(img: &mut Rgba8, corners: &[[f64; 2]], pattern: Pattern) {
    let r = (img.width.max(img.height) as f64 / 200.0).max(3.0);
    for (i, &p) in corners.iter().enumerate() {
        let c = COLOURS[(i / pattern.cols.max(1)) % COLOURS.len()];
        circle(img, p, r, c);
        line(img, [p[0] - r, p[1] - r], [p[0] + r, p[1] + r], c);
        line(img, [p[0] - r, p[1] + r], [p[0] + r, p[1] - r], c);
        if i > 0 {
            line(img, corners[i - 1], p, c);
        }
    }
}

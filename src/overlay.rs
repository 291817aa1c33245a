//! Drawing results back onto images for people to look at: Hough lines and segments, polylines
//! and filled polygons (lane areas). Chessboard corners have their own in `calib::overlay`.

use crate::frame::Rgba8;
use crate::stages::hough::HoughLine;
use crate::stages::segments::Segment;

/// Hough lines (red, across the whole image) and segments (green) on `img`.
pub fn draw_lines(img: &mut Rgba8, lines: &[HoughLine], segs: &[Segment]) {
    let reach = (img.width + img.height) as f32;
    for l in lines {
        let (s, c) = l.theta.sin_cos();
        let (x0, y0) = (l.rho * c, l.rho * s);
        let a = (x0 - reach * s, y0 + reach * c);
        let b = (x0 + reach * s, y0 - reach * c);
        draw_segment(img, a, b, [255, 0, 0]);
    }
    for s in segs {
        draw_segment(img, (s.x1, s.y1), (s.x2, s.y2), [0, 255, 0]);
    }
}

/// A one-pixel line from `a` to `b`, clipped to the image (RGB only; alpha is kept).
pub fn draw_segment(img: &mut Rgba8, a: (f32, f32), b: (f32, f32), rgb: [u8; 3]) {
    if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
        return;
    }
    // Clamp the step count: a segment far outside the image must not take forever.
    let steps = (b.0 - a.0)
        .abs()
        .max((b.1 - a.1).abs())
        .ceil()
        .clamp(1.0, 65536.0) as usize;
    let (w, h) = (img.width as i64, img.height as i64);
    for i in 0..=steps {
        let t = i as f32 / steps as f32;
        let x = (a.0 + t * (b.0 - a.0)).round() as i64;
        let y = (a.1 + t * (b.1 - a.1)).round() as i64;
        if x >= 0 && y >= 0 && x < w && y < h {
            let o = 4 * (y * w + x) as usize;
            img.data[o..o + 3].copy_from_slice(&rgb);
        }
    }
}

/// A polyline of `width` pixels (drawn as parallel one-pixel lines).
pub fn draw_polyline(img: &mut Rgba8, points: &[(f32, f32)], rgb: [u8; 3], width: u32) {
    let half = width.saturating_sub(1) as i32 / 2;
    for pair in points.windows(2) {
        for d in -half..=half {
            for (dx, dy) in [(d as f32, 0.0), (0.0, d as f32)] {
                draw_segment(
                    img,
                    (pair[0].0 + dx, pair[0].1 + dy),
                    (pair[1].0 + dx, pair[1].1 + dy),
                    rgb,
                );
            }
        }
    }
}

/// Blends `rgb` at `alpha` (0..=255) into every pixel inside the polygon (even-odd rule, pixel
/// centres), row by row.
pub fn fill_polygon(img: &mut Rgba8, polygon: &[(f32, f32)], rgb: [u8; 3], alpha: u8) {
    if polygon.len() < 3 || polygon.iter().any(|p| !p.0.is_finite() || !p.1.is_finite()) {
        return;
    }
    let (w, h) = (img.width as i64, img.height as i64);
    let y_min = polygon
        .iter()
        .map(|p| p.1)
        .fold(f32::INFINITY, f32::min)
        .floor()
        .max(0.0) as i64;
    let y_max = polygon
        .iter()
        .map(|p| p.1)
        .fold(f32::NEG_INFINITY, f32::max)
        .ceil()
        .min((h - 1) as f32) as i64;
    let a = alpha as u32;
    let mut crossings = Vec::new();
    for y in y_min..=y_max {
        let yc = y as f32;
        crossings.clear();
        for (i, p) in polygon.iter().enumerate() {
            let q = polygon[(i + 1) % polygon.len()];
            if (p.1 <= yc) != (q.1 <= yc) {
                crossings.push(p.0 + (yc - p.1) / (q.1 - p.1) * (q.0 - p.0));
            }
        }
        crossings.sort_by(f32::total_cmp);
        for pair in crossings.chunks_exact(2) {
            let x0 = pair[0].ceil().max(0.0) as i64;
            let x1 = pair[1].floor().min((w - 1) as f32) as i64;
            for x in x0..=x1 {
                let o = 4 * (y * w + x) as usize;
                for (v, &c) in img.data[o..o + 3].iter_mut().zip(&rgb) {
                    *v = ((*v as u32 * (255 - a) + c as u32 * a + 127) / 255) as u8;
                }
            }
        }
    }
}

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

/// Glyph height and advance of the built-in font, in font pixels (5x7 glyphs, one column and
/// one row of spacing).
pub const GLYPH_ROWS: u32 = 7;
pub const GLYPH_ADVANCE: u32 = 6;
const LINE_ADVANCE: u32 = 9;

/// A 5x7 bitmap of `c` (bit 4 is the left column), upper case for lower case; `?` for a
/// character the font lacks. Built in: no system font exists on CI machines.
pub fn glyph(c: char) -> [u8; 7] {
    match c.to_ascii_uppercase() {
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        'A' => [0x0E, 0x11, 0x11, 0x11, 0x1F, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        ' ' => [0; 7],
        '.' => [0, 0, 0, 0, 0, 0x0C, 0x0C],
        ',' => [0, 0, 0, 0, 0x0C, 0x04, 0x08],
        ':' => [0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0],
        '-' => [0, 0, 0, 0x1F, 0, 0, 0],
        '+' => [0, 0x04, 0x04, 0x1F, 0x04, 0x04, 0],
        '%' => [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03],
        '/' => [0, 0x01, 0x02, 0x04, 0x08, 0x10, 0],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
        '=' => [0, 0, 0x1F, 0, 0x1F, 0, 0],
        '!' => [0x04, 0x04, 0x04, 0x04, 0x04, 0, 0x04],
        '<' => [0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02],
        '>' => [0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08],
        _ => [0x0E, 0x11, 0x01, 0x02, 0x04, 0, 0x04],
    }
}

/// Width and height in image pixels of `text` (lines split at `\n`) drawn at `scale`.
pub fn text_size(text: &str, scale: u32) -> (u32, u32) {
    let lines = text.split('\n');
    let (mut w, mut n) = (0u32, 0u32);
    for line in lines {
        let chars = line.chars().count() as u32;
        w = w.max((chars * GLYPH_ADVANCE).saturating_sub(1) * scale);
        n += 1;
    }
    (w, ((n - 1) * LINE_ADVANCE + GLYPH_ROWS) * scale)
}

/// `text` in the built-in 5x7 font with its top-left corner at (x, y), each font pixel a
/// `scale`x`scale` block, clipped to the image (RGB only; alpha is kept).
pub fn draw_text(img: &mut Rgba8, x: i64, y: i64, text: &str, scale: u32, rgb: [u8; 3]) {
    let s = scale.max(1) as i64;
    let (w, h) = (img.width as i64, img.height as i64);
    for (row, line) in text.split('\n').enumerate() {
        let top = y + row as i64 * LINE_ADVANCE as i64 * s;
        for (col, c) in line.chars().enumerate() {
            let left = x + col as i64 * GLYPH_ADVANCE as i64 * s;
            for (gy, bits) in glyph(c).iter().enumerate() {
                for gx in 0..5i64 {
                    if bits & (0x10 >> gx) == 0 {
                        continue;
                    }
                    for py in top + gy as i64 * s..top + (gy as i64 + 1) * s {
                        for px in left + gx * s..left + (gx + 1) * s {
                            if px >= 0 && py >= 0 && px < w && py < h {
                                let o = 4 * (py * w + px) as usize;
                                img.data[o..o + 3].copy_from_slice(&rgb);
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Blends `rgb` at `alpha` (0..=255) into the rectangle `[x, x + w) x [y, y + h)`, clipped.
pub fn fill_rect(img: &mut Rgba8, x: i64, y: i64, w: u32, h: u32, rgb: [u8; 3], alpha: u8) {
    let (iw, ih) = (img.width as i64, img.height as i64);
    let a = alpha as u32;
    for py in y.max(0)..(y + h as i64).min(ih) {
        for px in x.max(0)..(x + w as i64).min(iw) {
            let o = 4 * (py * iw + px) as usize;
            for (v, &c) in img.data[o..o + 3].iter_mut().zip(&rgb) {
                *v = ((*v as u32 * (255 - a) + c as u32 * a + 127) / 255) as u8;
            }
        }
    }
}

/// `text` on a translucent dark box with a margin of one font pixel: legible on any frame.
pub fn draw_label(img: &mut Rgba8, x: i64, y: i64, text: &str, scale: u32, rgb: [u8; 3]) {
    let (w, h) = text_size(text, scale);
    let m = 2 * scale.max(1);
    fill_rect(img, x, y, w + 2 * m, h + 2 * m, [0, 0, 0], 160);
    draw_text(img, x + m as i64, y + m as i64, text, scale, rgb);
}

/// `left` with `right` beside it, scaled (nearest pixel) to `left`'s height: a camera frame and
/// its bird's-eye view as one video frame.
pub fn side_by_side(left: &Rgba8, right: &Rgba8) -> Rgba8 {
    let h = left.height as usize;
    let rw =
        ((right.width as f64 * left.height as f64 / right.height as f64).round() as usize).max(1);
    let w = left.width as usize + rw;
    let mut data = vec![0u8; 4 * w * h];
    for (y, row) in data.chunks_exact_mut(4 * w).enumerate() {
        let l = 4 * left.width as usize;
        row[..l].copy_from_slice(&left.data[y * l..(y + 1) * l]);
        let sy = (y * right.height as usize / h).min(right.height as usize - 1);
        for x in 0..rw {
            let sx = (x * right.width as usize / rw).min(right.width as usize - 1);
            let s = 4 * (sy * right.width as usize + sx);
            row[l + 4 * x..l + 4 * x + 4].copy_from_slice(&right.data[s..s + 4]);
        }
    }
    Rgba8 {
        width: w as u32,
        height: h as u32,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lit(img: &Rgba8, x: u32, y: u32) -> bool {
        img.data[4 * (y * img.width + x) as usize] == 255
    }

    #[test]
    fn text_draws_its_glyphs_scaled_and_clipped() {
        let mut img = Rgba8::from_vec(40, 20, vec![0; 40 * 20 * 4]).unwrap();
        draw_text(&mut img, 1, 2, "1-", 2, [255, 255, 255]);
        let one = glyph('1');
        for gy in 0..7 {
            for gx in 0..5 {
                let on = one[gy as usize] & (0x10 >> gx) != 0;
                for (dx, dy) in [(0, 0), (1, 1)] {
                    assert_eq!(lit(&img, 1 + 2 * gx + dx, 2 + 2 * gy + dy), on, "{gx},{gy}");
                }
            }
        }
        // The dash: the middle row of the second glyph, 12 pixels to the right.
        assert!(lit(&img, 13, 8) && lit(&img, 21, 9) && !lit(&img, 13, 6));
        assert_eq!(text_size("1-", 2), (22, 14));
        assert_eq!(text_size("ab\nc", 1), (11, 16));
        assert_eq!(glyph('m'), glyph('M'));
        assert_ne!(glyph('#'), glyph(' '));
        // Off the image on every side: nothing to draw, no panic.
        draw_text(&mut img, -100, -100, "WARNING", 3, [255, 0, 0]);
        draw_text(&mut img, 39, 19, "WARNING", 3, [255, 0, 0]);
        draw_label(&mut img, -5, 15, "X", 1, [0, 255, 0]);
    }

    #[test]
    fn side_by_side_scales_the_right_image_to_the_left_height() {
        let left = Rgba8::from_vec(4, 2, vec![10; 32]).unwrap();
        let mut right = Rgba8::from_vec(2, 4, vec![0; 32]).unwrap();
        right.data[4 * 4] = 200; // (0, 2): what the second row samples
        let both = side_by_side(&left, &right);
        assert_eq!((both.width, both.height), (5, 2));
        assert_eq!(both.data[0], 10);
        assert_eq!(both.data[4 * (5 + 4)], 200);
        assert_eq!(both.data[4 * 4], 0);
    }
}

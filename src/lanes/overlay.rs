//! Drawing a frame's lanes: on the bird's-eye view (features, windows, fits) and back on the
//! camera frame through the inverse of the bird's-eye homography.

use super::{LaneFrame, LaneLine};
use crate::calib::homography::{apply, Mat3};
use crate::camera::Lens;
use crate::departure::{DepartureRecord, Warning};
use crate::frame::Rgba8;
use crate::overlay::{draw_label, text_size};
use crate::stages::edge_list::unpack;
use crate::stages::warp::invert_homography;

const FEATURE: [u8; 3] = [255, 40, 40];
const WINDOW: [u8; 3] = [40, 255, 40];
const LEFT: [u8; 3] = [255, 230, 0];
const RIGHT: [u8; 3] = [0, 200, 255];
const AREA: [u8; 3] = [0, 255, 90];

fn put(img: &mut Rgba8, x: i64, y: i64, c: [u8; 3], alpha: u16) {
    if x < 0 || y < 0 || x >= img.width as i64 || y >= img.height as i64 {
        return;
    }
    let i = 4 * (y as usize * img.width as usize + x as usize);
    for (dst, &src) in img.data[i..i + 3].iter_mut().zip(&c) {
        *dst = ((*dst as u16 * (256 - alpha) + src as u16 * alpha) >> 8) as u8;
    }
}

fn dot(img: &mut Rgba8, x: f64, y: f64, radius: i64, c: [u8; 3]) {
    let (cx, cy) = (x.round() as i64, y.round() as i64);
    for dy in -radius..=radius {
        for dx in -radius..=radius {
            put(img, cx + dx, cy + dy, c, 256);
        }
    }
}

/// Features (red), the search windows (green outlines) and the fits (yellow left, blue right)
/// drawn on a bird's-eye image.
pub fn draw_bev(bev: &mut Rgba8, frame: &LaneFrame, points: &[u32]) {
    for &p in points {
        let (x, y) = unpack(p);
        put(bev, x as i64, y as i64, FEATURE, 256);
    }
    for (line, colour) in [(&frame.left, LEFT), (&frame.right, RIGHT)] {
        let Some(line) = line else { continue };
        for w in &line.windows {
            for x in w.x0..w.x1 {
                put(bev, x as i64, w.y0 as i64, WINDOW, 256);
                put(bev, x as i64, w.y1 as i64 - 1, WINDOW, 256);
            }
            for y in w.y0..w.y1 {
                put(bev, w.x0 as i64, y as i64, WINDOW, 256);
                put(bev, w.x1 as i64 - 1, y as i64, WINDOW, 256);
            }
        }
        for y in 0..bev.height {
            dot(bev, line.x_px(y as f64), y as f64, 1, colour);
        }
    }
}

/// The line in the source image: the fit sampled on bird's-eye rows `rows` (step 1/4 pixel)
/// and mapped by `bev_to_source` (the inverse of the bird's-eye homography); points the map
/// sends to infinity are left out.
pub fn line_in_source(line: &LaneLine, bev_to_source: &Mat3, rows: (f64, f64)) -> Vec<[f64; 2]> {
    let steps = ((rows.1 - rows.0) * 4.0).max(0.0) as usize;
    (0..=steps)
        .filter_map(|i| {
            let y = rows.0 + i as f64 / 4.0;
            apply(bev_to_source, [line.x_px(y), y])
        })
        .collect()
}

/// The lane area (green, translucent) and the lines drawn back on the camera frame.
pub fn draw_on_source(img: &mut Rgba8, frame: &LaneFrame, bev_to_source: &Mat3, bev_rows: u32) {
    // The area: every source pixel whose bird's-eye position lies between the lines.
    if let (Some(l), Some(r), Ok(to_bev)) = (
        &frame.left,
        &frame.right,
        invert_homography(bev_to_source, "bev_to_source"),
    ) {
        // Only the side of the horizon the view's bottom row lies on (the map folds the sky
        // onto the road otherwise).
        let w = |u: f64, v: f64| to_bev[2][0] * u + to_bev[2][1] * v + to_bev[2][2];
        let road_side = bev_to_source_w(bev_to_source, &to_bev, bev_rows);
        for v in 0..img.height {
            for u in 0..img.width {
                let (uf, vf) = (u as f64, v as f64);
                if w(uf, vf) * road_side <= 0.0 {
                    continue;
                }
                let Some([x, y]) = apply(&to_bev, [uf, vf]) else {
                    continue;
                };
                if (0.0..bev_rows as f64).contains(&y) && x >= l.x_px(y) && x <= r.x_px(y) {
                    put(img, u as i64, v as i64, AREA, 80);
                }
            }
        }
    }
    for (line, colour) in [(&frame.left, LEFT), (&frame.right, RIGHT)] {
        let Some(line) = line else { continue };
        for [u, v] in line_in_source(line, bev_to_source, (0.0, bev_rows as f64 - 1.0)) {
            dot(img, u, v, 2, colour);
        }
    }
}

/// [`draw_on_source`] on the frame as the camera recorded it, when the bird's-eye view was
/// warped from its undistorted image by `lens`: every point of the lines and of the lane
/// area's outline is pushed back through the lens model, so the drawing sits on the paint
/// near the frame's edges too. Without a lens, [`draw_on_source`].
pub fn draw_on_camera(
    img: &mut Rgba8,
    frame: &LaneFrame,
    bev_to_source: &Mat3,
    bev_rows: u32,
    lens: Option<&Lens>,
) {
    let Some(lens) = lens else {
        draw_on_source(img, frame, bev_to_source, bev_rows);
        return;
    };
    let rows = (0.0, bev_rows as f64 - 1.0);
    let recorded = |line: &LaneLine| -> Vec<[f64; 2]> {
        line_in_source(line, bev_to_source, rows)
            .into_iter()
            .map(|[u, v]| {
                let (x, y) = lens.distort_pixel(u, v);
                [x, y]
            })
            .filter(|p| p.iter().all(|c| c.is_finite()))
            .collect()
    };
    if let (Some(l), Some(r)) = (&frame.left, &frame.right) {
        // The area between the lines: the left line down, the right line back up.
        let mut outline = recorded(l);
        outline.extend(recorded(r).into_iter().rev());
        fill_polygon(img, &outline, AREA, 80);
    }
    for (line, colour) in [(&frame.left, LEFT), (&frame.right, RIGHT)] {
        let Some(line) = line else { continue };
        for [u, v] in recorded(line) {
            dot(img, u, v, 2, colour);
        }
    }
}

/// Blends `c` over the pixels whose centres lie inside the closed polygon (even-odd rule).
fn fill_polygon(img: &mut Rgba8, outline: &[[f64; 2]], c: [u8; 3], alpha: u16) {
    if outline.len() < 3 {
        return;
    }
    let (top, bottom) = outline.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
        (lo.min(p[1]), hi.max(p[1]))
    });
    let first = top.max(0.0).ceil() as i64;
    let last = bottom.min(img.height as f64 - 1.0).floor() as i64;
    let mut crossings = Vec::new();
    for y in first..=last {
        let yc = y as f64;
        crossings.clear();
        for (i, a) in outline.iter().enumerate() {
            let b = outline[(i + 1) % outline.len()];
            // Half-open in y, so a vertex on the scan line counts once.
            if (a[1] <= yc) != (b[1] <= yc) {
                crossings.push(a[0] + (yc - a[1]) / (b[1] - a[1]) * (b[0] - a[0]));
            }
        }
        crossings.sort_by(f64::total_cmp);
        for pair in crossings.chunks_exact(2) {
            let x0 = pair[0].max(0.0).ceil() as i64;
            let x1 = pair[1].min(img.width as f64 - 1.0).floor() as i64;
            for x in x0..=x1 {
                put(img, x, y, c, alpha);
            }
        }
    }
}

/// The sign of the homogeneous coordinate of `to_bev` on the road: at the source point of the
/// view's bottom-left pixel (any pixel of the view lies in front of the camera).
fn bev_to_source_w(bev_to_source: &Mat3, to_bev: &Mat3, bev_rows: u32) -> f64 {
    let bottom = [0.0, bev_rows as f64 - 1.0];
    match apply(bev_to_source, bottom) {
        Some([u, v]) => (to_bev[2][0] * u + to_bev[2][1] * v + to_bev[2][2]).signum(),
        None => 0.0,
    }
}

/// Colours of the measures' text: white, and red for a departure warning.
const TEXT: [u8; 3] = [255, 255, 255];
const ALERT: [u8; 3] = [255, 60, 40];

/// The frame's measures as text in the top-left corner (offset, lane width, curvature radius,
/// distances to the lines), and the departure warning in red under them when one is shown.
/// Sized to the frame: a font pixel is about 1/240 of its height.
pub fn draw_measures(img: &mut Rgba8, d: &DepartureRecord) {
    let scale = (img.height / 240).max(1);
    let metres = |v: Option<f64>| v.map_or("--".to_string(), |v| format!("{v:.2} M"));
    let offset = match d.lateral_offset_m {
        Some(v) if v > 0.005 => format!("{v:.2} M RIGHT"),
        Some(v) if v < -0.005 => format!("{:.2} M LEFT", -v),
        Some(_) => "CENTRED".to_string(),
        None => "--".to_string(),
    };
    let radius = match d.curvature_radius_m {
        Some(r) => format!("{r:.0} M"),
        None if d.lane_width_m.is_some() => "STRAIGHT".to_string(),
        None => "--".to_string(),
    };
    let text = format!(
        "OFFSET {offset}\nLANE WIDTH {}\nRADIUS {radius}\nTO LINES L {} R {}",
        metres(d.lane_width_m),
        metres(d.left_m),
        metres(d.right_m),
    );
    let m = 4 * scale as i64;
    draw_label(img, m, m, &text, scale, TEXT);
    let side = match d.warning {
        Warning::None => return,
        Warning::Left => "LEFT",
        Warning::Right => "RIGHT",
    };
    let (_, h) = text_size(&text, scale);
    draw_label(
        img,
        m,
        2 * m + h as i64 + 4 * scale as i64,
        &format!("LANE DEPARTURE {side}"),
        2 * scale,
        ALERT,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_polygon_fills_the_pixel_centres_inside_it_only() {
        let mut img = Rgba8::new(20, 10).unwrap();
        // A right triangle with legs along x = 2 and y = 8, hypotenuse from (2, 1) to (16, 8).
        fill_polygon(
            &mut img,
            &[[2.0, 1.0], [16.0, 8.0], [2.0, 8.0]],
            [255, 0, 0],
            256,
        );
        for y in 0..10 {
            for x in 0..20 {
                let inside =
                    (1..8).contains(&y) && x >= 2 && (x as f64) <= 2.0 + (y as f64 - 1.0) * 2.0;
                let red = img.data[4 * (y * 20 + x)];
                assert_eq!(red == 255, inside, "pixel ({x}, {y})");
            }
        }
        // Outlines leaving the image are clipped, degenerate ones draw nothing.
        fill_polygon(
            &mut img,
            &[[-5.0, -5.0], [50.0, -5.0], [50.0, 50.0]],
            [0, 9, 0],
            256,
        );
        fill_polygon(&mut img, &[[1.0, 1.0], [3.0, 3.0]], [0, 0, 9], 256);
        assert_eq!(img.data[4 * 19 + 1], 9);
        assert!(img.data.chunks_exact(4).all(|p| p[2] == 0));
    }
}

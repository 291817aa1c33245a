//! CPU twin of the Canny stage: row-streaming Sobel + NMS (three rows of magnitude in a ring,
//! as OpenCV does), then stack-based hysteresis over a bordered state map.

use super::{CannyParams, STATE_NONE, STATE_STRONG, STATE_WEAK, TG22};
use crate::error::Result;
use crate::frame::Gray8;

/// Edge map (0 or 255) of `img`, identical to `cv2.Canny(img, low, high, L2gradient=l2)`.
pub fn canny(img: &Gray8, params: &CannyParams) -> Result<Gray8> {
    let states = states(img, params)?;
    let (w, h) = (img.width as usize, img.height as usize);
    let mut out = vec![0u8; w * h];
    for y in 0..h {
        let src = &states[(y + 1) * (w + 2) + 1..(y + 1) * (w + 2) + 1 + w];
        for (o, &s) in out[y * w..(y + 1) * w].iter_mut().zip(src) {
            *o = if s == STATE_STRONG { 255 } else { 0 };
        }
    }
    Gray8::from_vec(img.width, img.height, out)
}

/// Sobel 3x3 (BORDER_REPLICATE) of one row: `dx`, `dy` as OpenCV's CV_16S results.
pub fn sobel_row(
    img: &Gray8,
    y: usize,
    vs: &mut [i16],
    vd: &mut [i16],
    dx: &mut [i16],
    dy: &mut [i16],
) {
    let (w, h) = (img.width as usize, img.height as usize);
    let up = img.row(y.saturating_sub(1) as u32);
    let mid = img.row(y as u32);
    let down = img.row((y + 1).min(h - 1) as u32);
    // Vertical smoothing / difference first, with one replicated column each side.
    for x in 0..w {
        let (a, b, c) = (up[x] as i16, mid[x] as i16, down[x] as i16);
        vs[x + 1] = a + 2 * b + c;
        vd[x + 1] = c - a;
    }
    vs[0] = vs[1];
    vd[0] = vd[1];
    vs[w + 1] = vs[w];
    vd[w + 1] = vd[w];
    for x in 0..w {
        dx[x] = vs[x + 2] - vs[x];
        dy[x] = vd[x] + 2 * vd[x + 1] + vd[x + 2];
    }
}

struct Row {
    dx: Vec<i16>,
    dy: Vec<i16>,
    /// Magnitude with one zero cell each side (index x + 1 is pixel x).
    mag: Vec<i32>,
}

/// The bordered state map after NMS and hysteresis: `(w + 2) x (h + 2)` bytes, pixel (x, y) at
/// `(y + 1) * (w + 2) + x + 1`, with [`STATE_STRONG`] for edges. Exposed for parity tests.
pub fn states(img: &Gray8, params: &CannyParams) -> Result<Vec<u8>> {
    let (low, high) = params.integer_thresholds()?;
    let mut map = nms(img, low, high, params.l2);
    hysteresis(&mut map, img.width as usize);
    Ok(map)
}

/// Candidate map before hysteresis: NONE, WEAK (`low < m <= high`) or STRONG (`m > high`).
pub fn nms(img: &Gray8, low: i32, high: i32, l2: bool) -> Vec<u8> {
    let (w, h) = (img.width as usize, img.height as usize);
    let mstep = w + 2;
    let mut map = vec![STATE_NONE; mstep * (h + 2)];
    let mut vs = vec![0i16; w + 2];
    let mut vd = vec![0i16; w + 2];
    let new_row = || Row {
        dx: vec![0; w],
        dy: vec![0; w],
        mag: vec![0; w + 2],
    };
    let fill = |row: &mut Row, y: usize, vs: &mut [i16], vd: &mut [i16]| {
        sobel_row(img, y, vs, vd, &mut row.dx, &mut row.dy);
        let mag = &mut row.mag[1..=w];
        if l2 {
            for ((m, &a), &b) in mag.iter_mut().zip(&row.dx).zip(&row.dy) {
                *m = a as i32 * a as i32 + b as i32 * b as i32;
            }
        } else {
            for ((m, &a), &b) in mag.iter_mut().zip(&row.dx).zip(&row.dy) {
                *m = (a as i32).abs() + (b as i32).abs();
            }
        }
    };
    let zero = new_row();
    let mut cur = new_row();
    let mut next = new_row();
    let mut prev = new_row();
    fill(&mut next, 0, &mut vs, &mut vd);
    for y in 0..h {
        std::mem::swap(&mut prev, &mut cur);
        std::mem::swap(&mut cur, &mut next);
        let has_next = y + 1 < h;
        if has_next {
            fill(&mut next, y + 1, &mut vs, &mut vd);
        }
        let p = if y == 0 { &zero.mag } else { &prev.mag };
        let n = if has_next { &next.mag } else { &zero.mag };
        let a = &cur.mag;
        let out = &mut map[(y + 1) * mstep + 1..(y + 1) * mstep + 1 + w];
        for x in 0..w {
            let m = a[x + 1];
            if m <= low {
                continue;
            }
            let (xs, ys) = (cur.dx[x] as i32, cur.dy[x] as i32);
            let ax = xs.abs();
            let ay = ys.abs() << 15;
            let tg22x = ax * TG22;
            let keep = if ay < tg22x {
                m > a[x] && m >= a[x + 2]
            } else if ay > tg22x + (ax << 16) {
                m > p[x + 1] && m >= n[x + 1]
            } else {
                // Same-sign gradients: the edge runs from top-left to bottom-right.
                let s: isize = if (xs ^ ys) < 0 { -1 } else { 1 };
                let c = x as isize + 1;
                m > p[(c - s) as usize] && m > n[(c + s) as usize]
            };
            if keep {
                out[x] = if m > high { STATE_STRONG } else { STATE_WEAK };
            }
        }
    }
    map
}

/// Promotes every WEAK pixel 8-connected to a STRONG one; the map border stays NONE.
pub fn hysteresis(map: &mut [u8], w: usize) {
    let mstep = w + 2;
    let mut stack: Vec<usize> = map
        .iter()
        .enumerate()
        .filter(|(_, &s)| s == STATE_STRONG)
        .map(|(i, _)| i)
        .collect();
    let offsets = [
        -(mstep as isize) - 1,
        -(mstep as isize),
        -(mstep as isize) + 1,
        -1,
        1,
        mstep as isize - 1,
        mstep as isize,
        mstep as isize + 1,
    ];
    while let Some(i) = stack.pop() {
        for off in offsets {
            // The one-cell NONE border keeps every neighbour index inside the map.
            let j = (i as isize + off) as usize;
            if map[j] == STATE_WEAK {
                map[j] = STATE_STRONG;
                stack.push(j);
            }
        }
    }
}

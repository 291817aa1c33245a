//! CPU twin of the Canny stage: row-streaming Sobel + NMS (three rows of magnitude in a ring,
//! as OpenCV does), then stack-based hysteresis over a bordered state map.

use super::{CannyConfig, STATE_NONE, STATE_STRONG, STATE_WEAK, TG22};
use crate::error::{Error, Result};
use crate::frame::Gray8;

/// Edge map (0 or 255) of `img`, identical to `cv2.Canny(img, low, high, L2gradient=l2)`.
pub fn canny(img: &Gray8, params: &CannyConfig) -> Result<Gray8> {
    let mut out = Gray8::new(img.width, img.height)?;
    canny_into(img, params, &mut out, &mut CannyScratch::default())?;
    Ok(out)
}

/// The working memory of [`canny_into`], kept between frames so a frame allocates nothing.
#[derive(Debug, Default)]
pub struct CannyScratch {
    map: Vec<u8>,
    strong: Vec<usize>,
    rows: NmsRows,
}

/// Edge map of `img` into `dst` (same size), reusing `scratch`.
pub fn canny_into(
    img: &Gray8,
    params: &CannyConfig,
    dst: &mut Gray8,
    scratch: &mut CannyScratch,
) -> Result<()> {
    if (dst.width, dst.height) != (img.width, img.height) || dst.data.len() != img.data.len() {
        return Err(Error::param(
            "canny destination",
            format!(
                "{}x{} for a {}x{} source",
                dst.width, dst.height, img.width, img.height
            ),
        ));
    }
    let (low, high) = params.integer_thresholds()?;
    let CannyScratch { map, strong, rows } = scratch;
    nms_into(img, low, high, params.l2, map, strong, rows);
    let w = img.width as usize;
    hysteresis_with(map, w, strong);
    for (y, out) in dst.data.chunks_exact_mut(w).enumerate() {
        let src = &map[(y + 1) * (w + 2) + 1..(y + 1) * (w + 2) + 1 + w];
        for (o, &s) in out.iter_mut().zip(src) {
            // STATE_STRONG (2) -> 255, NONE and WEAK -> 0, without a branch.
            *o = 0u8.wrapping_sub(s >> 1);
        }
    }
    Ok(())
}

/// Sobel 3x3 (BORDER_REPLICATE) of one row: `dx`, `dy` as OpenCV's CV_16S results.
#[inline(always)]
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
    for (((s, d), &a), (&b, &c)) in vs[1..=w]
        .iter_mut()
        .zip(vd[1..=w].iter_mut())
        .zip(up)
        .zip(mid.iter().zip(down))
    {
        let (a, b, c) = (a as i16, b as i16, c as i16);
        *s = a + 2 * b + c;
        *d = c - a;
    }
    vs[0] = vs[1];
    vd[0] = vd[1];
    vs[w + 1] = vs[w];
    vd[w + 1] = vd[w];
    for ((o, &r), &l) in dx[..w].iter_mut().zip(&vs[2..w + 2]).zip(&vs[..w]) {
        *o = r - l;
    }
    for (((o, &l), &c), &r) in dy[..w]
        .iter_mut()
        .zip(&vd[..w])
        .zip(&vd[1..w + 1])
        .zip(&vd[2..w + 2])
    {
        *o = l + 2 * c + r;
    }
}

/// The bordered state map after NMS and hysteresis: `(w + 2) x (h + 2)` bytes, pixel (x, y) at
/// `(y + 1) * (w + 2) + x + 1`, with [`STATE_STRONG`] for edges. Exposed for parity tests.
pub fn states(img: &Gray8, params: &CannyConfig) -> Result<Vec<u8>> {
    let (low, high) = params.integer_thresholds()?;
    let (mut map, strong) = nms(img, low, high, params.l2);
    hysteresis(&mut map, img.width as usize, strong);
    Ok(map)
}

/// Candidate map before hysteresis: NONE, WEAK (`low < m <= high`) or STRONG (`m > high`),
/// and the map indices of the STRONG pixels.
pub fn nms(img: &Gray8, low: i32, high: i32, l2: bool) -> (Vec<u8>, Vec<usize>) {
    let (mut map, mut strong) = (Vec::new(), Vec::new());
    nms_into(
        img,
        low,
        high,
        l2,
        &mut map,
        &mut strong,
        &mut NmsRows::default(),
    );
    (map, strong)
}

/// The row buffers of the NMS pass.
#[derive(Debug, Default)]
struct NmsRows {
    vs: Vec<i16>,
    vd: Vec<i16>,
    mags: Vec<i32>,
    dxs: [Vec<i16>; 2],
    dys: [Vec<i16>; 2],
}

// Compiled for AVX2 where the CPU has it (16-bit Sobel sums and 32-bit magnitudes in wider
// lanes); integer arithmetic, so the same map on every path.
crate::simd::avx2_dispatch! {
fn nms_into(
    img: &Gray8,
    low: i32,
    high: i32,
    l2: bool,
    map: &mut Vec<u8>,
    strong: &mut Vec<usize>,
    rows: &mut NmsRows,
) {
    let (w, h) = (img.width as usize, img.height as usize);
    let mstep = w + 2;
    map.clear();
    map.resize(mstep * (h + 2), STATE_NONE);
    strong.clear();
    let reset = |v: &mut Vec<i16>, n: usize| {
        v.clear();
        v.resize(n, 0);
    };
    reset(&mut rows.vs, w + 2);
    reset(&mut rows.vd, w + 2);
    for v in rows.dxs.iter_mut().chain(rows.dys.iter_mut()) {
        reset(v, w);
    }
    // Magnitude rows y % 3 (one zero cell each side), and a fourth all-zero row standing for
    // the rows outside the frame; gradient rows y % 2.
    rows.mags.clear();
    rows.mags.resize(4 * mstep, 0);
    const ZERO_ROW: usize = 3;
    let NmsRows {
        vs,
        vd,
        mags,
        dxs,
        dys,
    } = rows;
    let mut fill =
        |y: usize, mags: &mut [i32], dxs: &mut [Vec<i16>; 2], dys: &mut [Vec<i16>; 2]| {
            let (dx, dy) = (&mut dxs[y % 2], &mut dys[y % 2]);
            sobel_row(img, y, vs, vd, dx, dy);
            let row = &mut mags[(y % 3) * mstep + 1..(y % 3) * mstep + 1 + w];
            if l2 {
                for ((m, &a), &b) in row.iter_mut().zip(dx.iter()).zip(dy.iter()) {
                    *m = a as i32 * a as i32 + b as i32 * b as i32;
                }
            } else {
                for ((m, &a), &b) in row.iter_mut().zip(dx.iter()).zip(dy.iter()) {
                    *m = (a as i32).abs() + (b as i32).abs();
                }
            }
        };
    fill(0, mags, dxs, dys);
    for y in 0..h {
        if y + 1 < h {
            fill(y + 1, mags, dxs, dys);
        }
        let a_off = (y % 3) * mstep + 1;
        let p_off = if y == 0 { ZERO_ROW } else { (y - 1) % 3 } * mstep + 1;
        let n_off = if y + 1 < h { (y + 1) % 3 } else { ZERO_ROW } * mstep + 1;
        let (dx, dy) = (&dxs[y % 2], &dys[y % 2]);
        let row_start = (y + 1) * mstep + 1;
        for x0 in (0..w).step_by(16) {
            let x1 = (x0 + 16).min(w);
            // Most pixels are below the low threshold: a 16-bit mask of the candidates (built
            // without branches) skips them, and only its set bits are visited.
            let chunk = &mags[a_off + x0..a_off + x1];
            let mut mask = match <&[i32; 16]>::try_from(chunk) {
                // Fixed length: unrolled into vector compares and a move-mask.
                Ok(c) => candidates16(c, low),
                Err(_) => chunk
                    .iter()
                    .enumerate()
                    .fold(0u32, |acc, (i, &m)| acc | (((m > low) as u32) << i)),
            };
            while mask != 0 {
                let x = x0 + mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let m = mags[a_off + x];
                let (xs, ys) = (dx[x] as i32, dy[x] as i32);
                let ax = xs.abs();
                let ay = ys.abs() << 15;
                let tg22x = ax * TG22;
                // The neighbours across the edge, chosen without branches (inside a busy
                // chunk the sector and the thresholds are unpredictable): horizontal,
                // vertical, or the diagonal picked by the sign of dx * dy; only the diagonal
                // compares strictly on both sides.
                let horizontal = (ay < tg22x) as isize;
                let vertical = (1 - horizontal) * (ay > tg22x + (ax << 16)) as isize;
                let diagonal = 1 - horizontal - vertical;
                let s: isize = if (xs ^ ys) < 0 { -1 } else { 1 };
                let x = x as isize;
                let (a, p, n) = (a_off as isize + x, p_off as isize + x, n_off as isize + x);
                let before = horizontal * (a - 1) + vertical * p + diagonal * (p - s);
                let after = horizontal * (a + 1) + vertical * n + diagonal * (n + s);
                let (mb, ma) = (mags[before as usize], mags[after as usize]);
                let keep = (m > mb) & ((m > ma) | ((diagonal == 0) & (m == ma)));
                let state = keep as u8 * (1 + (m > high) as u8);
                let i = row_start + x as usize;
                map[i] = state;
                if state == STATE_STRONG {
                    strong.push(i);
                }
            }
        }
    }
}}

#[inline(always)]
fn candidates16(c: &[i32; 16], low: i32) -> u32 {
    let mut mask = 0u32;
    for (i, &m) in c.iter().enumerate() {
        mask |= ((m > low) as u32) << i;
    }
    mask
}

/// Promotes every WEAK pixel 8-connected to a STRONG one (`stack`: the STRONG pixels'
/// indices); the map border stays NONE.
pub fn hysteresis(map: &mut [u8], w: usize, mut stack: Vec<usize>) {
    hysteresis_with(map, w, &mut stack)
}

fn hysteresis_with(map: &mut [u8], w: usize, stack: &mut Vec<usize>) {
    let mstep = w + 2;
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

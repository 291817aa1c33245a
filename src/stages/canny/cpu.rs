//! CPU twin of the Canny stage: row-streaming Sobel + NMS (three rows of magnitude in a ring,
//! as OpenCV does), then stack-based hysteresis over a bordered state map.

use super::{CannyConfig, STATE_NONE, STATE_STRONG, STATE_WEAK, TG22};
use crate::error::{Error, Result};
use crate::frame::Gray8;
use crate::stages::bands::{band_rows, Threads};
use rayon::prelude::*;

/// Edge map (0 or 255) of `img`, identical to `cv2.Canny(img, low, high, L2gradient=l2)`.
pub fn canny(img: &Gray8, params: &CannyConfig) -> Result<Gray8> {
    let mut out = Gray8::new(img.width, img.height)?;
    canny_into(
        img,
        params,
        &mut out,
        &mut CannyScratch::default(),
        Threads::One,
    )?;
    Ok(out)
}

/// The working memory of [`canny_into`], kept between frames so a frame allocates nothing:
/// the state map, and per band of rows its NMS row ring and its STRONG pixels.
#[derive(Debug, Default)]
pub struct CannyScratch {
    map: Vec<u8>,
    bands: Vec<NmsBand>,
}

#[derive(Debug, Default)]
struct NmsBand {
    rows: NmsRows,
    strong: Vec<usize>,
}

/// Edge map of `img` into `dst` (same size), reusing `scratch`. With [`Threads::Pool`] the
/// Sobel + NMS pass runs in bands of rows on the pool (each band reads the source rows around
/// it, so the states are those of one pass); hysteresis then follows the edges across the
/// whole map on the calling thread. Its result is the set of WEAK pixels connected to a STRONG
/// one, whatever order the STRONG pixels come in, so every thread count gives the same map.
pub fn canny_into(
    img: &Gray8,
    params: &CannyConfig,
    dst: &mut Gray8,
    scratch: &mut CannyScratch,
    threads: Threads,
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
    let (w, h) = (img.width as usize, img.height as usize);
    let mstep = w + 2;
    let CannyScratch { map, bands } = scratch;
    map.clear();
    map.resize(mstep * (h + 2), STATE_NONE);
    let rows = match threads {
        Threads::One => h,
        Threads::Pool => band_rows(h),
    };
    let n_bands = h.div_ceil(rows);
    if bands.len() < n_bands {
        bands.resize_with(n_bands, NmsBand::default);
    }
    // The map's rows 1..=h hold the image's rows; band b writes image rows b*rows.. of them.
    let inner = &mut map[mstep..(h + 1) * mstep];
    let nms_band = |(b, (states, band)): (usize, (&mut [u8], &mut NmsBand))| {
        let y0 = b * rows;
        let y1 = (y0 + rows).min(h);
        band.strong.clear();
        let out = NmsOut {
            states,
            first: (y0 + 1) * mstep,
            strong: &mut band.strong,
        };
        nms_into(img, (low, high), params.l2, (y0, y1), out, &mut band.rows);
    };
    match threads {
        Threads::One => inner
            .chunks_mut(rows * mstep)
            .zip(bands.iter_mut())
            .enumerate()
            .for_each(nms_band),
        Threads::Pool => inner
            .par_chunks_mut(rows * mstep)
            .zip(bands.par_iter_mut())
            .enumerate()
            .for_each(nms_band),
    }
    let (first, rest) = bands.split_at_mut(1);
    let strong = &mut first[0].strong;
    for band in &rest[..n_bands - 1] {
        strong.extend_from_slice(&band.strong);
    }
    hysteresis_with(map, w, strong);
    let map = &*map;
    crate::stages::bands::for_each_band(&mut dst.data, w, threads, |y0, out| {
        for (y, out) in (y0..).zip(out.chunks_exact_mut(w)) {
            let src = &map[(y + 1) * mstep + 1..(y + 1) * mstep + 1 + w];
            for (o, &s) in out.iter_mut().zip(src) {
                // STATE_STRONG (2) -> 255, NONE and WEAK -> 0, without a branch.
                *o = 0u8.wrapping_sub(s >> 1);
            }
        }
    });
    Ok(())
}

/// Where one band's NMS writes: the map rows of its image rows (`states[0]` is map index
/// `first`), and its STRONG pixels' map indices.
struct NmsOut<'a> {
    states: &'a mut [u8],
    first: usize,
    strong: &'a mut Vec<usize>,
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
    let (w, h) = (img.width as usize, img.height as usize);
    let mut map = vec![STATE_NONE; (w + 2) * (h + 2)];
    let mut strong = Vec::new();
    let out = NmsOut {
        states: &mut map[w + 2..(h + 1) * (w + 2)],
        first: w + 2,
        strong: &mut strong,
    };
    nms_into(img, (low, high), l2, (0, h), out, &mut NmsRows::default());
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
    thresholds: (i32, i32),
    l2: bool,
    band: (usize, usize),
    out: NmsOut,
    rows: &mut NmsRows,
) {
    let ((low, high), (y0, y1)) = (thresholds, band);
    let (w, h) = (img.width as usize, img.height as usize);
    let mstep = w + 2;
    let NmsOut {
        states: map,
        first: map_first,
        strong,
    } = out;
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
    // A band's first row needs the magnitudes of the row above it.
    if y0 > 0 {
        fill(y0 - 1, mags, dxs, dys);
    }
    fill(y0, mags, dxs, dys);
    let simd = avx2_available();
    for y in y0..y1 {
        if y + 1 < h {
            fill(y + 1, mags, dxs, dys);
        }
        let a_off = (y % 3) * mstep + 1;
        let p_off = if y == 0 { ZERO_ROW } else { (y - 1) % 3 } * mstep + 1;
        let n_off = if y + 1 < h { (y + 1) % 3 } else { ZERO_ROW } * mstep + 1;
        let (dx, dy) = (&dxs[y % 2], &dys[y % 2]);
        // The row's pixel 0: its map index, and where it is in this band's states.
        let row_start = (y + 1) * mstep + 1;
        let local = row_start - map_first;
        // Whole blocks of eight pixels in vector lanes (every neighbour a plain vector load),
        // the rest of the row by the candidate loop below; the same states either way.
        let vector_end = if simd {
            let rows = NmsRowView {
                at: &mags[a_off - 1..a_off + w + 1],
                above: &mags[p_off - 1..p_off + w + 1],
                below: &mags[n_off - 1..n_off + w + 1],
                dx,
                dy,
            };
            // SAFETY: AVX2 is present (`simd`).
            unsafe {
                nms_row_avx2(
                    &rows,
                    (low, high),
                    &mut map[local..local + w],
                    row_start,
                    strong,
                )
            }
        } else {
            0
        };
        for x0 in (vector_end..w).step_by(16) {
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
                map[local + x as usize] = state;
                if state == STATE_STRONG {
                    strong.push(row_start + x as usize);
                }
            }
        }
    }
}}

fn avx2_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// One row's magnitudes with their zero border cells (`at[0]` is left of pixel 0), the rows
/// above and below likewise, and the row's gradients.
struct NmsRowView<'a> {
    at: &'a [i32],
    above: &'a [i32],
    below: &'a [i32],
    dx: &'a [i16],
    dy: &'a [i16],
}

/// NMS of the row's whole blocks of eight pixels: the loop's test, lane by lane. The sector
/// picks one of four neighbour pairs, each a vector load of a shifted row (no gather); blocks
/// without a candidate are skipped. Writes the states of those pixels into `states` (pixel 0
/// first, NONE already there), pushes the STRONG ones' map indices (`first` is pixel 0's) in
/// order, and returns the first pixel it left to the caller.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn nms_row_avx2(
    rows: &NmsRowView,
    (low, high): (i32, i32),
    states: &mut [u8],
    first: usize,
    strong: &mut Vec<usize>,
) -> usize {
    use std::arch::x86_64::*;
    let w = states.len();
    assert!(rows.at.len() == w + 2 && rows.above.len() == w + 2 && rows.below.len() == w + 2);
    assert!(rows.dx.len() >= w && rows.dy.len() >= w);
    let load = |row: &[i32], i: usize| {
        assert!(i + 8 <= row.len());
        // SAFETY: 8 values from i (asserted).
        unsafe { _mm256_loadu_si256(row.as_ptr().add(i) as *const __m256i) }
    };
    let (low_v, high_v) = (_mm256_set1_epi32(low), _mm256_set1_epi32(high));
    let tg22 = _mm256_set1_epi32(TG22);
    let blocks = w / 8;
    for b in 0..blocks {
        let x = 8 * b;
        // Pixel x + k sits at index x + k + 1 of the bordered rows.
        let m = load(rows.at, x + 1);
        let candidate = _mm256_cmpgt_epi32(m, low_v);
        if _mm256_testz_si256(candidate, candidate) == 1 {
            continue;
        }
        // SAFETY: 8 gradients from x < w (x + 8 <= w, asserted lengths).
        let (gx, gy) = unsafe {
            (
                _mm256_cvtepi16_epi32(_mm_loadu_si128(rows.dx.as_ptr().add(x) as *const __m128i)),
                _mm256_cvtepi16_epi32(_mm_loadu_si128(rows.dy.as_ptr().add(x) as *const __m128i)),
            )
        };
        let ax = _mm256_abs_epi32(gx);
        let ay = _mm256_slli_epi32::<15>(_mm256_abs_epi32(gy));
        let tg22x = _mm256_mullo_epi32(ax, tg22);
        let horizontal = _mm256_cmpgt_epi32(tg22x, ay);
        let vertical = _mm256_andnot_si256(
            horizontal,
            _mm256_cmpgt_epi32(ay, _mm256_add_epi32(tg22x, _mm256_slli_epi32::<16>(ax))),
        );
        let diagonal = _mm256_andnot_si256(_mm256_or_si256(horizontal, vertical), candidate);
        // The diagonal through (x - 1, y - 1) and (x + 1, y + 1) when dx and dy share a sign,
        // else the other one.
        let same_sign = _mm256_cmpgt_epi32(_mm256_xor_si256(gx, gy), _mm256_set1_epi32(-1));
        let (left, right) = (load(rows.at, x), load(rows.at, x + 2));
        let (up, down) = (load(rows.above, x + 1), load(rows.below, x + 1));
        let diag_before =
            _mm256_blendv_epi8(load(rows.above, x + 2), load(rows.above, x), same_sign);
        let diag_after =
            _mm256_blendv_epi8(load(rows.below, x), load(rows.below, x + 2), same_sign);
        let pick = |h: __m256i, v: __m256i, d: __m256i| {
            _mm256_blendv_epi8(_mm256_blendv_epi8(d, v, vertical), h, horizontal)
        };
        let before = pick(left, up, diag_before);
        let after = pick(right, down, diag_after);
        let above_before = _mm256_cmpgt_epi32(m, before);
        let equal_ok = _mm256_andnot_si256(diagonal, _mm256_cmpeq_epi32(m, after));
        let keep = _mm256_and_si256(
            _mm256_and_si256(above_before, candidate),
            _mm256_or_si256(_mm256_cmpgt_epi32(m, after), equal_ok),
        );
        // WEAK (1) where kept, STRONG (2) where also above `high`.
        let one = _mm256_set1_epi32(1);
        let state = _mm256_and_si256(
            keep,
            _mm256_add_epi32(one, _mm256_and_si256(_mm256_cmpgt_epi32(m, high_v), one)),
        );
        let words = _mm256_packs_epi32(state, state);
        let bytes = _mm256_packus_epi16(words, words);
        let lo = _mm256_cvtsi256_si32(bytes) as u32;
        let hi = _mm256_extract_epi32::<4>(bytes) as u32;
        states[x..x + 4].copy_from_slice(&lo.to_le_bytes());
        states[x + 4..x + 8].copy_from_slice(&hi.to_le_bytes());
        let mut is_strong = _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(
            state,
            _mm256_set1_epi32(STATE_STRONG as i32),
        ))) as u32;
        while is_strong != 0 {
            strong.push(first + x + is_strong.trailing_zeros() as usize);
            is_strong &= is_strong - 1;
        }
    }
    8 * blocks
}

#[cfg(not(target_arch = "x86_64"))]
unsafe fn nms_row_avx2(
    _: &NmsRowView,
    _: (i32, i32),
    _: &mut [u8],
    _: usize,
    _: &mut Vec<usize>,
) -> usize {
    0
}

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

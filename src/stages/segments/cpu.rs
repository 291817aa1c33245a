//! OpenCV's progressive probabilistic Hough transform (see the module notes).

use super::{Segment, SegmentConfig};
use crate::error::{Error, Result};
use crate::frame::Gray8;
use crate::stages::edge_list::{self, unpack};
use crate::stages::hough::round_half_even;

/// `cv2.HoughLinesP`: segments of an edge map.
pub fn segments(edges: &Gray8, params: &SegmentConfig) -> Result<Vec<Segment>> {
    let points = edge_list::cpu::edge_points(edges, None)?;
    segments_from_points(edges.width, edges.height, &points, params)
}

/// OpenCV's random generator (`cv::RNG`): multiply-with-carry.
struct CvRng(u64);

impl CvRng {
    fn next(&mut self) -> u32 {
        self.0 = (self.0 as u32 as u64)
            .wrapping_mul(4_164_903_690)
            .wrapping_add(self.0 >> 32);
        self.0 as u32
    }
    fn uniform(&mut self, a: u32, b: u32) -> u32 {
        if a == b {
            a
        } else {
            self.next() % (b - a) + a
        }
    }
}

/// Segments from edge pixels packed `x | y << 16` in raster order (the order matters: it is
/// the order OpenCV draws from).
pub fn segments_from_points(
    width: u32,
    height: u32,
    points: &[u32],
    params: &SegmentConfig,
) -> Result<Vec<Segment>> {
    params.check()?;
    crate::frame::check_size(width, height)?;
    let p = &params.hough;
    if !(p.rho.is_finite() && p.rho > 0.0) {
        return Err(Error::param("rho", format!("{} (must be > 0)", p.rho)));
    }
    if !(p.theta.is_finite() && p.theta > 0.0) {
        return Err(Error::param("theta", format!("{} (must be > 0)", p.theta)));
    }
    let (w, h) = (width as i32, height as i32);
    let irho = 1.0f32 / p.rho;
    let numangle_f = std::f64::consts::PI / p.theta as f64;
    let numrho_f = ((width + height) * 2 + 1) as f32 / p.rho;
    if !(numangle_f.is_finite() && numrho_f.is_finite())
        || (numangle_f + 0.5) * (numrho_f as f64 + 0.5) > super::super::hough::MAX_CELLS as f64
    {
        return Err(Error::param("rho/theta", "accumulator too large"));
    }
    let numangle = (numangle_f.round() as usize).max(1);
    let numrho = round_half_even(numrho_f).max(1) as usize;
    let offset = (numrho as i32 - 1) / 2;
    let tab: Vec<(f32, f32)> = (0..numangle)
        .map(|n| {
            let a = n as f64 * p.theta as f64;
            (
                (a.cos() * irho as f64) as f32,
                (a.sin() * irho as f64) as f32,
            )
        })
        .collect();
    let (tab_cos, tab_sin): (Vec<f32>, Vec<f32>) = tab.iter().copied().unzip();
    let mut mask = vec![0u8; (w * h) as usize];
    let mut loc: Vec<(i32, i32)> = Vec::with_capacity(points.len());
    for &pt in points {
        let (x, y) = unpack(pt);
        if (x as i32) < w && (y as i32) < h {
            mask[(y * width + x) as usize] = 1;
            loc.push((x as i32, y as i32));
        }
    }
    let threshold = p.threshold.min(i32::MAX as u32) as i32;
    let line_gap = params.max_gap.floor() as i32;
    let line_length = params.min_length.ceil() as i32;
    const SHIFT: i32 = 16;
    let mut rng = CvRng(u64::MAX);
    // Votes lie in [-points, points] (a cleared pixel's votes are removed even when it never
    // voted, as in OpenCV): 16-bit cells when that fits, half the memory traffic.
    let mut accum = if loc.len() < i16::MAX as usize {
        Accumulator::Narrow(vec![0; numangle * numrho])
    } else {
        Accumulator::Wide(vec![0; numangle * numrho])
    };
    let mut cell = vec![0u32; numangle];
    let mut out = Vec::new();
    let mut count = loc.len();
    while count > 0 {
        let idx = rng.uniform(0, count as u32) as usize;
        let (j, i) = loc[idx];
        loc[idx] = loc[count - 1];
        count -= 1;
        if mask[(i * w + j) as usize] == 0 {
            continue;
        }
        cells(&tab_cos, &tab_sin, j, i, offset, numrho, &mut cell);
        let (mut max_val, mut max_n) = (threshold - 1, 0);
        for (n, &c) in cell.iter().enumerate() {
            let a = accum.add(c as usize, 1);
            if max_val < a {
                max_val = a;
                max_n = n;
            }
        }
        if max_val < threshold {
            continue;
        }
        // Direction of the line through (j, i) at the best angle, in 16.16 fixed point.
        let a = -tab[max_n].1;
        let b = tab[max_n].0;
        let (mut x0, mut y0) = (j, i);
        let (dx0, dy0, xflag);
        if a.abs() > b.abs() {
            xflag = true;
            dx0 = if a > 0.0 { 1 } else { -1 };
            dy0 = round_half_even(b * (1 << SHIFT) as f32 / a.abs());
            y0 = (y0 << SHIFT) + (1 << (SHIFT - 1));
        } else {
            xflag = false;
            dy0 = if b > 0.0 { 1 } else { -1 };
            dx0 = round_half_even(a * (1 << SHIFT) as f32 / b.abs());
            x0 = (x0 << SHIFT) + (1 << (SHIFT - 1));
        }
        let pixel = |x: i32, y: i32| {
            if xflag {
                (x, y >> SHIFT)
            } else {
                (x >> SHIFT, y)
            }
        };
        let mut ends = [(j, i); 2];
        for (k, end) in ends.iter_mut().enumerate() {
            let (mut x, mut y) = (x0, y0);
            let (dx, dy) = if k == 0 { (dx0, dy0) } else { (-dx0, -dy0) };
            let mut gap = 0;
            loop {
                let (j1, i1) = pixel(x, y);
                if j1 < 0 || j1 >= w || i1 < 0 || i1 >= h {
                    break;
                }
                if mask[(i1 * w + j1) as usize] != 0 {
                    gap = 0;
                    *end = (j1, i1);
                } else {
                    gap += 1;
                    if gap > line_gap {
                        break;
                    }
                }
                x += dx;
                y += dy;
            }
        }
        let good = (ends[1].0 - ends[0].0).abs() >= line_length
            || (ends[1].1 - ends[0].1).abs() >= line_length;
        for (k, end) in ends.iter().enumerate() {
            let (mut x, mut y) = (x0, y0);
            let (dx, dy) = if k == 0 { (dx0, dy0) } else { (-dx0, -dy0) };
            loop {
                let (j1, i1) = pixel(x, y);
                let m = &mut mask[(i1 * w + j1) as usize];
                if *m != 0 {
                    if good {
                        cells(&tab_cos, &tab_sin, j1, i1, offset, numrho, &mut cell);
                        for &c in cell.iter() {
                            accum.add(c as usize, -1);
                        }
                    }
                    *m = 0;
                }
                if (j1, i1) == *end {
                    break;
                }
                x += dx;
                y += dy;
            }
        }
        if good {
            out.push(Segment {
                x1: ends[0].0 as f32,
                y1: ends[0].1 as f32,
                x2: ends[1].0 as f32,
                y2: ends[1].1 as f32,
            });
            if out.len() >= p.max_lines {
                break;
            }
        }
    }
    Ok(out)
}

/// The vote counts, angle-major like OpenCV's.
enum Accumulator {
    Narrow(Vec<i16>),
    Wide(Vec<i32>),
}

impl Accumulator {
    /// Adds `d` to cell `i` and returns the new count.
    #[inline(always)]
    fn add(&mut self, i: usize, d: i32) -> i32 {
        match self {
            Accumulator::Narrow(a) => {
                a[i] += d as i16;
                a[i] as i32
            }
            Accumulator::Wide(a) => {
                a[i] += d;
                a[i]
            }
        }
    }
}

crate::simd::avx2_dispatch! {
/// Accumulator cell of (x, y) at every angle: `n * numrho + clamp(cvRound(x cos + y sin) +
/// offset)`, the expression OpenCV uses, in one vectorized loop.
fn cells(tab_cos: &[f32], tab_sin: &[f32], x: i32, y: i32, offset: i32, numrho: usize, out: &mut [u32]) {
    let (xf, yf) = (x as f32, y as f32);
    let last = numrho as i32 - 1;
    for (n, ((o, &c), &s)) in out.iter_mut().zip(tab_cos).zip(tab_sin).enumerate() {
        let r = (round_half_even(xf * c + yf * s) + offset).clamp(0, last);
        *o = (n * numrho) as u32 + r as u32;
    }
}
}

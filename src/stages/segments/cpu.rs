//! Segments from Hough peaks and edge pixels (see the module notes for the algorithm).

use super::{Segment, SegmentParams, BAND};
use crate::error::Result;
use crate::frame::Gray8;
use crate::stages::edge_list::{self, unpack};
use crate::stages::hough::{self, HoughGrid, HoughLine};

/// `cv2.HoughLinesP`-like segments of an edge map.
pub fn segments(edges: &Gray8, params: &SegmentParams) -> Result<Vec<Segment>> {
    params.check()?;
    let grid = HoughGrid::new(edges.width, edges.height, &params.hough)?;
    let points = edge_list::cpu::edge_points(edges, None)?;
    let accum = hough::cpu::accumulate(&grid, &points);
    let lines = hough::cpu::lines(&grid, &accum, params.hough.threshold, usize::MAX);
    segments_from_lines(edges.width, edges.height, &points, &lines, params)
}

/// The segment search proper, from any source of peaks (CPU or GPU) and edge pixels.
pub fn segments_from_lines(
    width: u32,
    height: u32,
    points: &[u32],
    lines: &[HoughLine],
    params: &SegmentParams,
) -> Result<Vec<Segment>> {
    params.check()?;
    crate::frame::check_size(width, height)?;
    let (w, h) = (width as usize, height as usize);
    // 1: unused edge pixel, 0: none or used.
    let mut free = vec![0u8; w * h];
    for &p in points {
        let (x, y) = unpack(p);
        if (x as usize) < w && (y as usize) < h {
            free[y as usize * w + x as usize] = 1;
        }
    }
    let max_step = params.max_gap.floor() as i64 + 1;
    let mut out = Vec::new();
    let mut hits: Vec<Hit> = Vec::new();
    for line in lines {
        let walk = Walk::new(line, w, h);
        hits.clear();
        let mut total = 0u32;
        walk.for_each_step(|t, lo, hi| {
            let mut hit = Hit { t, n: 0, sum: 0.0 };
            for c in lo..=hi {
                let (x, y) = walk.pixel(t, c);
                if free[y * w + x] != 0 {
                    hit.n += 1;
                    hit.sum += c as f32;
                }
            }
            if hit.n > 0 {
                total += hit.n;
                hits.push(hit);
            }
        });
        if total <= params.hough.threshold {
            continue;
        }
        let mut start = 0;
        for i in 1..=hits.len() {
            if i < hits.len() && (hits[i].t - hits[i - 1].t) as i64 <= max_step {
                continue;
            }
            let (first, last) = (&hits[start], &hits[i - 1]);
            if (last.t - first.t) as f32 >= params.min_length {
                let (x1, y1) = walk.point(first.t, first.sum / first.n as f32);
                let (x2, y2) = walk.point(last.t, last.sum / last.n as f32);
                out.push(Segment { x1, y1, x2, y2 });
                for hit in &hits[start..i] {
                    let (lo, hi) = walk.band(hit.t);
                    for c in lo..=hi {
                        let (x, y) = walk.pixel(hit.t, c);
                        free[y * w + x] = 0;
                    }
                }
            }
            start = i;
        }
    }
    Ok(out)
}

struct Hit {
    /// Step along the major axis.
    t: usize,
    /// Unused pixels found across the band, and the sum of their minor coordinates.
    n: u32,
    sum: f32,
}

/// A line walked along its major axis: at step `t` the minor coordinate is `a + b t`.
struct Walk {
    /// Major axis is x (line closer to horizontal).
    along_x: bool,
    a: f32,
    b: f32,
    major_len: usize,
    minor_len: usize,
}

impl Walk {
    fn new(line: &HoughLine, w: usize, h: usize) -> Self {
        let (s, c) = line.theta.sin_cos();
        // x c + y s = rho: horizontal-ish when |s| >= |c|.
        if s.abs() >= c.abs() {
            Self {
                along_x: true,
                a: line.rho / s,
                b: -c / s,
                major_len: w,
                minor_len: h,
            }
        } else {
            Self {
                along_x: false,
                a: line.rho / c,
                b: -s / c,
                major_len: h,
                minor_len: w,
            }
        }
    }

    /// Minor-axis range of the band at step t, clipped to the image (`lo > hi` when outside).
    fn band(&self, t: usize) -> (usize, usize) {
        let m = self.a + self.b * t as f32;
        let half = BAND * self.b.hypot(1.0);
        let lo = (m - half).ceil().max(0.0);
        let hi = (m + half).floor().min(self.minor_len as f32 - 1.0);
        if hi < lo || !lo.is_finite() || !hi.is_finite() {
            return (1, 0);
        }
        (lo as usize, hi as usize)
    }

    fn for_each_step(&self, mut f: impl FnMut(usize, usize, usize)) {
        for t in 0..self.major_len {
            let (lo, hi) = self.band(t);
            if lo <= hi {
                f(t, lo, hi);
            }
        }
    }

    fn pixel(&self, t: usize, c: usize) -> (usize, usize) {
        if self.along_x {
            (t, c)
        } else {
            (c, t)
        }
    }

    fn point(&self, t: usize, c: f32) -> (f32, f32) {
        if self.along_x {
            (t as f32, c)
        } else {
            (c, t as f32)
        }
    }
}

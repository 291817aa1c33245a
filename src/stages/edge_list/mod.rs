//! `edge_list`: an edge map (any non-zero byte is an edge) to the list of its pixels, packed
//! `x | y << 16`, plus their count, for the Hough, segment and histogram consumers. The GPU
//! appends with an atomic counter (so its order varies); the CPU twin lists in raster order,
//! and parity is checked on the sorted lists. An optional [`Roi`] keeps only the pixels inside
//! a polygon mask and/or a set of rectangles (e.g. sliding windows).

pub mod cpu;
pub mod gpu;

use crate::error::{Error, Result};
use crate::frame::Gray8;

pub const SHADER: &str = include_str!("../../../shaders/edge_list.wgsl");

/// Most rectangles a region of interest may hold.
pub const MAX_RECTS: usize = 64;

pub fn pack(x: u32, y: u32) -> u32 {
    x | (y << 16)
}

pub fn unpack(p: u32) -> (u32, u32) {
    (p & 0xffff, p >> 16)
}

/// Half-open pixel rectangle `[x0, x1) x [y0, y1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

/// Where votes count: inside the mask (if any) and inside one of the rectangles (if any).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Roi {
    pub mask: Option<Gray8>,
    pub rects: Vec<Rect>,
}

impl Roi {
    /// A filled polygon (vertices in pixel coordinates) as the mask, like `cv2.fillPoly`: a
    /// pixel is inside when its centre is inside or within half a pixel of the outline.
    pub fn polygon(width: u32, height: u32, vertices: &[[f64; 2]]) -> Result<Self> {
        Ok(Self {
            mask: Some(fill_polygon(width, height, vertices)?),
            rects: Vec::new(),
        })
    }

    pub fn rects(rects: Vec<Rect>) -> Result<Self> {
        let roi = Self { mask: None, rects };
        roi.check_rects()?;
        Ok(roi)
    }

    pub fn check(&self, width: u32, height: u32) -> Result<()> {
        if let Some(m) = &self.mask {
            if m.width != width || m.height != height {
                return Err(Error::SizeMismatch {
                    expected_width: width,
                    expected_height: height,
                    width: m.width,
                    height: m.height,
                });
            }
        }
        self.check_rects()
    }

    fn check_rects(&self) -> Result<()> {
        if self.rects.len() > MAX_RECTS {
            return Err(Error::param(
                "roi",
                format!("{} rectangles (at most {MAX_RECTS})", self.rects.len()),
            ));
        }
        if let Some(r) = self.rects.iter().find(|r| r.x0 > r.x1 || r.y0 > r.y1) {
            return Err(Error::param(
                "roi",
                format!("rectangle {r:?} has min > max"),
            ));
        }
        Ok(())
    }

    #[inline]
    pub fn contains(&self, x: u32, y: u32) -> bool {
        let in_mask = self.mask.as_ref().is_none_or(|m| m.get(x, y) != 0);
        let in_rects = self.rects.is_empty()
            || self
                .rects
                .iter()
                .any(|r| x >= r.x0 && x < r.x1 && y >= r.y0 && y < r.y1);
        in_mask && in_rects
    }
}

fn fill_polygon(width: u32, height: u32, v: &[[f64; 2]]) -> Result<Gray8> {
    if v.len() < 3 {
        return Err(Error::param(
            "roi polygon",
            format!("{} vertices (need 3 or more)", v.len()),
        ));
    }
    if v.iter().flatten().any(|c| !c.is_finite()) {
        return Err(Error::param("roi polygon", "non-finite vertex"));
    }
    let mut mask = Gray8::new(width, height)?;
    for y in 0..height {
        for x in 0..width {
            let p = [x as f64, y as f64];
            if inside(v, p) || near_outline(v, p, 0.5) {
                mask.data[(y * width + x) as usize] = 255;
            }
        }
    }
    Ok(mask)
}

fn inside(v: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut c = false;
    let mut j = v.len() - 1;
    for i in 0..v.len() {
        let (a, b) = (v[i], v[j]);
        if (a[1] > p[1]) != (b[1] > p[1])
            && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0]
        {
            c = !c;
        }
        j = i;
    }
    c
}

fn near_outline(v: &[[f64; 2]], p: [f64; 2], tol: f64) -> bool {
    (0..v.len()).any(|i| {
        let (a, b) = (v[i], v[(i + 1) % v.len()]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = dx * dx + dy * dy;
        let t = if len2 > 0.0 {
            (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (qx, qy) = (a[0] + t * dx - p[0], a[1] + t * dy - p[1]);
        qx * qx + qy * qy <= tol * tol
    })
}

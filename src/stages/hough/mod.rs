//! `hough`: the standard Hough transform for lines, like `cv2.HoughLines` (srn = stn = 0).
//!
//! The accumulator is OpenCV's: `numangle + 2` rows of `numrho + 2` counters (a zero border so
//! the peak test needs no bounds checks), `numrho = cvRound((2 (w + h) + 1) / rho)`, angle `n`
//! at `min_theta + n * theta`. A point (x, y) votes in every angle row at
//! `r = round_half_even(x * cos_n + y * sin_n) + (numrho - 1) / 2`, where `cos_n`, `sin_n` come
//! from one f32 table ([`HoughGrid`], OpenCV's `createTrigTable`: an f32 angle accumulated by
//! `+= theta`, `(float)(cos((double)ang) * irho)`). Both products are rounded to f32 on their own
//! and then added once, in that order, on the CPU and on the GPU (the GPU reads the products
//! from a table built on the CPU, so no fused multiply-add can change a bin). A peak is a cell
//! with `votes > threshold`, `> left, >= right` in rho and `> previous, >= next` in angle;
//! peaks are sorted by votes (descending), ties by accumulator index, as OpenCV does.

pub mod cpu;
pub mod gpu;

pub use gpu::GPU_MAX_LINES;

use crate::error::{Error, Result};

pub const SHADER: &str = include_str!("../../../shaders/hough.wgsl");

/// Largest accumulator accepted on the CPU (cells); the GPU is also bounded by its limits.
pub const MAX_CELLS: u64 = 1 << 27;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HoughConfig {
    /// Distance resolution in pixels.
    pub rho: f32,
    /// Angle resolution in radians.
    pub theta: f32,
    /// A line needs more than this many votes.
    pub threshold: u32,
    pub min_theta: f32,
    pub max_theta: f32,
    /// At most this many lines (the strongest) are returned.
    pub max_lines: usize,
}

impl Default for HoughConfig {
    fn default() -> Self {
        Self {
            rho: 1.0,
            theta: std::f32::consts::PI / 180.0,
            threshold: 100,
            min_theta: 0.0,
            max_theta: std::f32::consts::PI,
            max_lines: usize::MAX,
        }
    }
}

/// One line `x cos(theta) + y sin(theta) = rho`, with its accumulator votes.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HoughLine {
    pub rho: f32,
    pub theta: f32,
    pub votes: u32,
}

/// The accumulator geometry and the shared trigonometric table for one image size.
#[derive(Clone, Debug)]
pub struct HoughGrid {
    pub width: u32,
    pub height: u32,
    pub numangle: u32,
    pub numrho: u32,
    pub rho: f32,
    pub theta: f32,
    pub min_theta: f32,
    pub tab_sin: Vec<f32>,
    pub tab_cos: Vec<f32>,
}

/// OpenCV's `cvRound` of a float: round half to even. Exact for |v| < 2^22 (checked by
/// [`HoughGrid::new`]); the same rule as WGSL's `round`.
#[inline]
pub fn round_half_even(v: f32) -> i32 {
    const MAGIC: f32 = super::ROUNDING_MAGIC;
    ((v + MAGIC).to_bits() as i32) - (MAGIC.to_bits() as i32)
}

impl HoughGrid {
    pub fn new(width: u32, height: u32, p: &HoughConfig) -> Result<Self> {
        crate::frame::check_size(width, height)?;
        if !(p.rho.is_finite() && p.rho > 0.0) {
            return Err(Error::param("rho", format!("{} (must be > 0)", p.rho)));
        }
        if !(p.theta.is_finite() && p.theta > 0.0) {
            return Err(Error::param("theta", format!("{} (must be > 0)", p.theta)));
        }
        if !(p.min_theta.is_finite() && p.max_theta.is_finite()) || p.min_theta > p.max_theta {
            return Err(Error::param(
                "theta range",
                format!(
                    "[{}, {}] (must be finite with min <= max)",
                    p.min_theta, p.max_theta
                ),
            ));
        }
        if p.max_lines == 0 {
            return Err(Error::param("max_lines", "0 (must be at least 1)"));
        }
        let theta = p.theta as f64;
        let span = (p.max_theta as f64 - p.min_theta as f64) / theta;
        if span > MAX_CELLS as f64 {
            return Err(Error::param(
                "theta",
                format!("{} gives too many angles", p.theta),
            ));
        }
        let mut numangle = span.floor() as i64 + 1;
        // A range of exactly pi would hold the same line twice (theta = 0 and theta = pi).
        if numangle > 1
            && (std::f64::consts::PI - (numangle - 1) as f64 * theta).abs() < theta / 2.0
        {
            numangle -= 1;
        }
        let max_rho = (width + height) as f32;
        let numrho_f = (2.0 * max_rho + 1.0) / p.rho;
        // rho is finite and positive here, so numrho_f is a positive number or infinity.
        if numrho_f >= (1u32 << 22) as f32 {
            return Err(Error::param(
                "rho",
                format!("{} gives too many distance bins", p.rho),
            ));
        }
        let numrho = round_half_even(numrho_f).max(1) as i64;
        let cells = (numangle + 2) as u64 * (numrho + 2) as u64;
        if cells > MAX_CELLS {
            return Err(Error::param(
                "rho/theta",
                format!(
                    "accumulator of {numangle} x {numrho} cells is too large (max {MAX_CELLS})"
                ),
            ));
        }
        let irho = 1.0f32 / p.rho;
        let mut tab_sin = Vec::with_capacity(numangle as usize);
        let mut tab_cos = Vec::with_capacity(numangle as usize);
        let mut ang = p.min_theta;
        for _ in 0..numangle {
            tab_sin.push(((ang as f64).sin() * irho as f64) as f32);
            tab_cos.push(((ang as f64).cos() * irho as f64) as f32);
            ang += p.theta;
        }
        Ok(Self {
            width,
            height,
            numangle: numangle as u32,
            numrho: numrho as u32,
            rho: p.rho,
            theta: p.theta,
            min_theta: p.min_theta,
            tab_sin,
            tab_cos,
        })
    }

    /// Row length of the accumulator (with its border).
    pub fn stride(&self) -> usize {
        self.numrho as usize + 2
    }

    pub fn cells(&self) -> usize {
        (self.numangle as usize + 2) * self.stride()
    }

    /// Offset that makes bin indices non-negative.
    pub fn rho_offset(&self) -> i32 {
        (self.numrho as i32 - 1) / 2
    }

    /// Rho bin of point (x, y) at angle n, before the offset.
    #[inline]
    pub fn bin(&self, n: usize, x: u32, y: u32) -> i32 {
        round_half_even(x as f32 * self.tab_cos[n] + y as f32 * self.tab_sin[n])
    }

    /// The products `x * cos_n` (numangle rows of `width`) then `y * sin_n` (numangle rows of
    /// `height`), each rounded to f32: the GPU's voting table.
    pub fn product_table(&self) -> Vec<f32> {
        let mut t =
            Vec::with_capacity(self.numangle as usize * (self.width + self.height) as usize);
        for &c in &self.tab_cos {
            t.extend((0..self.width).map(|x| x as f32 * c));
        }
        for &s in &self.tab_sin {
            t.extend((0..self.height).map(|y| y as f32 * s));
        }
        t
    }

    /// The line of accumulator cell `idx`, as OpenCV converts it.
    pub fn line(&self, idx: usize, votes: u32) -> HoughLine {
        let stride = self.stride();
        let n = idx / stride - 1;
        let r = idx - (n + 1) * stride - 1;
        HoughLine {
            rho: (r as f32 - (self.numrho as f32 - 1.0) * 0.5) * self.rho,
            theta: self.min_theta + n as f32 * self.theta,
            votes,
        }
    }
}

//! The pinhole camera with OpenCV's lens distortion, and the camera file every command reads.
//!
//! Conventions (OpenCV's): pixel centres at integer coordinates, u right, v down;
//! K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]; distortion (k1, k2, p1, p2, k3) applied to
//! normalized coordinates (x, y) = ((u - cx) / fx, (v - cy) / fy) of the undistorted image.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// OpenCV's Brown–Conrady coefficients.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Distortion {
    pub k1: f64,
    pub k2: f64,
    pub p1: f64,
    pub p2: f64,
    pub k3: f64,
}

impl Distortion {
    pub fn is_zero(&self) -> bool {
        self.to_array().iter().all(|&c| c == 0.0)
    }

    pub fn to_array(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// From OpenCV's coefficient vector: 4 (k3 = 0) or 5 values; longer vectors are refused
    /// unless the extra (rational / thin-prism) terms are zero.
    pub fn from_slice(c: &[f64]) -> Result<Self> {
        if c.len() < 4 {
            return Err(Error::param(
                "dist_coeffs",
                format!("{} values (need k1, k2, p1, p2[, k3])", c.len()),
            ));
        }
        if c.iter().any(|v| !v.is_finite()) {
            return Err(Error::param("dist_coeffs", "NaN or infinite value"));
        }
        if c.len() > 5 && c[5..].iter().any(|&v| v != 0.0) {
            return Err(Error::param(
                "dist_coeffs",
                "only OpenCV's 5-term model (k1, k2, p1, p2, k3) is supported",
            ));
        }
        Ok(Self {
            k1: c[0],
            k2: c[1],
            p1: c[2],
            p2: c[3],
            k3: c.get(4).copied().unwrap_or(0.0),
        })
    }

    /// Distorts a normalized point (OpenCV's model).
    #[inline]
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let xd = x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
        (xd, yd)
    }

    /// Inverts [`distort`](Self::distort) by fixed-point iteration, as cv::undistortPoints does.
    pub fn undistort(&self, xd: f64, yd: f64) -> (f64, f64) {
        self.undistort_iterations(xd, yd, 20)
    }

    /// cv::undistortPoints' fixed-point iteration with a given count (OpenCV's own default is
    /// 5, which stereoRectify relies on); like OpenCV it gives up, returning the distorted
    /// point, where the radial factor turns negative.
    pub fn undistort_iterations(&self, xd: f64, yd: f64, iterations: usize) -> (f64, f64) {
        let (mut x, mut y) = (xd, yd);
        for _ in 0..iterations {
            let r2 = x * x + y * y;
            let icdist = 1.0 / (1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3)));
            if icdist < 0.0 {
                return (xd, yd);
            }
            let dx = 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
            let dy = self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
            x = (xd - dx) * icdist;
            y = (yd - dy) * icdist;
        }
        (x, y)
    }
}

/// Intrinsics plus distortion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lens {
    /// Row-major camera matrix.
    pub k: [[f64; 3]; 3],
    pub dist: Distortion,
}

impl Lens {
    pub fn new(k: [[f64; 3]; 3], dist: Distortion) -> Result<Self> {
        if k.iter().flatten().any(|v| !v.is_finite()) {
            return Err(Error::matrix("camera_matrix", "NaN or infinite entry"));
        }
        if k[0][0] <= 0.0 || k[1][1] <= 0.0 {
            return Err(Error::matrix("camera_matrix", "fx and fy must be positive"));
        }
        if k[1][0] != 0.0 || k[2][0] != 0.0 || k[2][1] != 0.0 || k[2][2] != 1.0 {
            return Err(Error::matrix(
                "camera_matrix",
                "expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]]",
            ));
        }
        Ok(Self { k, dist })
    }

    pub fn fx(&self) -> f64 {
        self.k[0][0]
    }
    pub fn fy(&self) -> f64 {
        self.k[1][1]
    }
    pub fn cx(&self) -> f64 {
        self.k[0][2]
    }
    pub fn cy(&self) -> f64 {
        self.k[1][2]
    }
    pub fn skew(&self) -> f64 {
        self.k[0][1]
    }

    /// Undistorted pixel to distorted (as recorded) pixel.
    pub fn distort_pixel(&self, u: f64, v: f64) -> (f64, f64) {
        let y = (v - self.cy()) / self.fy();
        let x = (u - self.cx() - self.skew() * y) / self.fx();
        let (xd, yd) = self.dist.distort(x, y);
        (
            self.fx() * xd + self.skew() * yd + self.cx(),
            self.fy() * yd + self.cy(),
        )
    }

    /// Distorted (as recorded) pixel to undistorted pixel.
    pub fn undistort_pixel(&self, u: f64, v: f64) -> (f64, f64) {
        let yd = (v - self.cy()) / self.fy();
        let xd = (u - self.cx() - self.skew() * yd) / self.fx();
        let (x, y) = self.dist.undistort(xd, yd);
        (
            self.fx() * x + self.skew() * y + self.cx(),
            self.fy() * y + self.cy(),
        )
    }
}

/// `camera.json`: what every command that needs a camera reads. Fields other commands add
/// (RMS, per-view errors, roll/tilt/pan, height, ...) are kept in `extra` and written back.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CameraFile {
    /// Row-major 3x3.
    pub camera_matrix: [[f64; 3]; 3],
    /// [k1, k2, p1, p2, k3] (4 values mean k3 = 0).
    pub dist_coeffs: Vec<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image_size: Option<[u32; 2]>,
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

impl CameraFile {
    pub fn load(path: &Path) -> Result<Self> {
        crate::json::read_json(path)
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        crate::json::write_json(path, self)
    }

    pub fn lens(&self) -> Result<Lens> {
        Lens::new(
            self.camera_matrix,
            Distortion::from_slice(&self.dist_coeffs)?,
        )
    }

    pub fn from_lens(lens: &Lens, image_size: Option<[u32; 2]>) -> Self {
        Self {
            camera_matrix: lens.k,
            dist_coeffs: lens.dist.to_array().to_vec(),
            image_size,
            extra: Default::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undistort_inverts_distort() {
        let d = Distortion {
            k1: -0.2467,
            k2: -0.0254,
            p1: -0.00067,
            p2: 0.000134,
            k3: 0.01067,
        };
        for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.5, 0.3), (0.55, 0.3)] {
            let (xd, yd) = d.distort(x, y);
            let (xu, yu) = d.undistort(xd, yd);
            assert!((xu - x).abs() < 1e-6 && (yu - y).abs() < 1e-6, "{x},{y}");
        }
    }

    #[test]
    fn rejects_bad_camera_matrix() {
        let nan = [[f64::NAN, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]];
        assert!(Lens::new(nan, Distortion::default()).is_err());
        let neg = [[-1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]];
        assert!(Lens::new(neg, Distortion::default()).is_err());
    }
}

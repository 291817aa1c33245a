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

/// Plausible ranges for a camera read from a file; anything outside is a typo, a unit mistake
/// or a diverged calibration, and would give an all-black warp or a hanging solver.
pub mod limits {
    /// Focal length in pixels, as a multiple of the image's larger side (a 170° fisheye is about
    /// 0.15, a long telephoto 30).
    pub const FOCAL_PER_SIDE: (f64, f64) = (0.05, 100.0);
    /// Focal length in pixels when the file gives no image size.
    pub const FOCAL_PX: (f64, f64) = (1.0, 100.0 * crate::frame::MAX_SIDE as f64);
    /// fy / fx.
    pub const ASPECT: (f64, f64) = (0.1, 10.0);
    /// The principal point may lie at most this many image sizes outside the image.
    pub const PRINCIPAL_MARGIN: f64 = 0.5;
    /// |k1|, |k2|, |k3| (radial) and |p1|, |p2| (tangential) on normalized coordinates.
    pub const K1: f64 = 10.0;
    pub const K2: f64 = 100.0;
    pub const K3: f64 = 1000.0;
    pub const TANGENTIAL: f64 = 1.0;
    /// Pose fields other commands add: angles in degrees, camera height in metres.
    pub const ANGLE_DEG: f64 = 180.0;
    pub const HEIGHT_M: (f64, f64) = (0.0, 10_000.0);
}

/// A number as people write it: plain when moderate, in exponent form when huge or tiny.
fn short_number(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

fn json_type(v: &serde_json::Value) -> &'static str {
    match v {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "a list",
        serde_json::Value::Object(_) => "an object",
    }
}

fn wrong_type(path: &Path, field: &str, expected: &str, v: &serde_json::Value) -> Error {
    Error::file(
        path,
        field,
        format!("wrong type: expected {expected}, found {}", json_type(v)),
    )
}

/// A list of `len` numbers (any length when `None`) in field `field`.
fn number_list(
    v: &serde_json::Value,
    path: &Path,
    field: &str,
    len: Option<usize>,
) -> Result<Vec<f64>> {
    let Some(items) = v.as_array() else {
        return Err(wrong_type(path, field, "a list of numbers", v));
    };
    if let Some(n) = len {
        if items.len() != n {
            return Err(Error::file(
                path,
                field,
                format!("{} values, expected {n}", items.len()),
            ));
        }
    }
    items
        .iter()
        .enumerate()
        .map(|(i, x)| {
            x.as_f64()
                .ok_or_else(|| wrong_type(path, &format!("{field}[{i}]"), "a number", x))
        })
        .collect()
}

/// Checks a lens against [`limits`] (and `image_size` when given); errors name `path` and the
/// field (`camera_matrix` or `dist_coeffs`) with the allowed range.
pub fn check_plausible(lens: &Lens, image_size: Option<[u32; 2]>, path: &Path) -> Result<()> {
    let k_err = |reason: String| Error::file(path, "camera_matrix", reason);
    let (fx, fy) = (lens.fx(), lens.fy());
    let (lo, hi, unit) = match image_size {
        Some([w, h]) => {
            let side = w.max(h) as f64;
            let (a, b) = limits::FOCAL_PER_SIDE;
            (
                a * side,
                b * side,
                format!(" ({a} to {b} times the image's {side} px side)"),
            )
        }
        None => (limits::FOCAL_PX.0, limits::FOCAL_PX.1, String::new()),
    };
    for (name, f) in [("fx", fx), ("fy", fy)] {
        if !(lo..=hi).contains(&f) {
            return Err(k_err(format!(
                "{name} = {f:e} px is implausible: allowed {lo} to {hi} px{unit}"
            )));
        }
    }
    let aspect = fy / fx;
    if !(limits::ASPECT.0..=limits::ASPECT.1).contains(&aspect) {
        return Err(k_err(format!(
            "fy / fx = {aspect:e} is implausible: allowed {} to {}",
            limits::ASPECT.0,
            limits::ASPECT.1
        )));
    }
    if lens.skew().abs() > fx {
        return Err(k_err(format!(
            "skew {:e} is implausible: allowed |skew| <= fx ({fx})",
            lens.skew()
        )));
    }
    let (w, h) = match image_size {
        Some([w, h]) => (w as f64, h as f64),
        None => {
            let m = crate::frame::MAX_SIDE as f64;
            (m, m)
        }
    };
    let m = limits::PRINCIPAL_MARGIN;
    for (name, c, side) in [("cx", lens.cx(), w), ("cy", lens.cy(), h)] {
        let (lo, hi) = (-m * side, (1.0 + m) * side);
        if !(lo..=hi).contains(&c) {
            return Err(k_err(format!(
                "{name} = {c:e} px is implausible: the principal point must lie within {lo} to {hi} px (the image {} half an image)",
                if image_size.is_some() { "plus" } else { "of the largest frame plus" }
            )));
        }
    }
    let d = lens.dist;
    for (name, v, bound) in [
        ("k1", d.k1, limits::K1),
        ("k2", d.k2, limits::K2),
        ("k3", d.k3, limits::K3),
        ("p1", d.p1, limits::TANGENTIAL),
        ("p2", d.p2, limits::TANGENTIAL),
    ] {
        if v.abs() > bound {
            return Err(Error::file(
                path,
                "dist_coeffs",
                format!("{name} = {v:e} is implausible: allowed |{name}| <= {bound}"),
            ));
        }
    }
    Ok(())
}

/// Shape and type checks that name the field (serde's messages only give a column): a
/// string where a number belongs is "wrong type", an absent field "missing".
fn check_json_fields(v: &serde_json::Value, path: &Path) -> Result<()> {
    let Some(obj) = v.as_object() else {
        return Err(Error::file(
            path,
            "(top level)",
            format!("expected a JSON object, found {}", json_type(v)),
        ));
    };
    match obj.get("camera_matrix") {
        None => return Err(Error::file(path, "camera_matrix", "missing")),
        Some(m) => {
            let rows = m
                .as_array()
                .ok_or_else(|| wrong_type(path, "camera_matrix", "3 rows of 3 numbers", m))?;
            if rows.len() != 3 {
                return Err(Error::file(
                    path,
                    "camera_matrix",
                    format!("{} rows, expected 3 rows of 3 numbers", rows.len()),
                ));
            }
            for (r, row) in rows.iter().enumerate() {
                number_list(row, path, &format!("camera_matrix[{r}]"), Some(3))?;
            }
        }
    }
    match obj.get("dist_coeffs") {
        None => return Err(Error::file(path, "dist_coeffs", "missing")),
        Some(d) => {
            number_list(d, path, "dist_coeffs", None)?;
        }
    }
    if let Some(s) = obj.get("image_size") {
        let max = crate::frame::MAX_SIDE as u64;
        let ok = s.as_array().is_some_and(|a| {
            a.len() == 2
                && a.iter()
                    .all(|n| n.as_u64().is_some_and(|x| x > 0 && x <= max))
        });
        if !ok {
            return Err(Error::file(
                path,
                "image_size",
                format!("expected [width, height], integers from 1 to {max}"),
            ));
        }
    }
    for (field, lo, hi) in [
        ("roll_deg", -limits::ANGLE_DEG, limits::ANGLE_DEG),
        ("tilt_deg", -limits::ANGLE_DEG, limits::ANGLE_DEG),
        ("pan_deg", -limits::ANGLE_DEG, limits::ANGLE_DEG),
        ("height_m", limits::HEIGHT_M.0, limits::HEIGHT_M.1),
        ("rms", 0.0, f64::MAX),
    ] {
        let Some(x) = obj.get(field) else { continue };
        let value = x
            .as_f64()
            .ok_or_else(|| wrong_type(path, field, "a number", x))?;
        let inside = if field == "height_m" {
            value > lo && value <= hi
        } else {
            (lo..=hi).contains(&value)
        };
        if !inside {
            return Err(Error::file(
                path,
                field,
                format!(
                    "{} is out of range: allowed {lo} to {}",
                    short_number(value),
                    short_number(hi)
                ),
            ));
        }
    }
    Ok(())
}

impl CameraFile {
    /// Reads and validates a camera: `camera.json`, or OpenCV FileStorage YAML (`.yml` /
    /// `.yaml`, as `calibrate` writes and `cv2.FileStorage` reads). Every command that takes a
    /// camera goes through here, so every command applies the same checks: the fields' types
    /// and shapes, finite values, and [`check_plausible`]'s ranges. Errors name the file and
    /// the field.
    pub fn load(path: &Path) -> Result<Self> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        if ext == "yml" || ext == "yaml" {
            let (lens, size) = crate::calib::files::read_camera_yaml(path)?;
            return Ok(Self::from_lens(&lens, size));
        }
        Self::from_json_str(&crate::json::read_text(path)?, path)
    }

    /// Parses and validates the JSON form (`path` names the file in errors).
    pub fn from_json_str(text: &str, path: &Path) -> Result<Self> {
        let v: serde_json::Value = serde_json::from_str(text).map_err(|e| Error::json(path, e))?;
        check_json_fields(&v, path)?;
        let file: Self = serde_json::from_value(v).map_err(|e| Error::json(path, e))?;
        file.checked_lens(path)?;
        Ok(file)
    }

    /// The lens after every check, errors naming `path` and the field.
    pub fn checked_lens(&self, path: &Path) -> Result<Lens> {
        let dist = Distortion::from_slice(&self.dist_coeffs)
            .map_err(|e| Error::file(path, "dist_coeffs", e.to_string()))?;
        let lens = Lens::new(self.camera_matrix, dist)
            .map_err(|e| Error::file(path, "camera_matrix", e.to_string()))?;
        check_plausible(&lens, self.image_size, path)?;
        Ok(lens)
    }

    /// Writes the file atomically, refusing a NaN or infinite value in any numeric field (no
    /// reader would accept it back).
    pub fn save(&self, path: &Path) -> Result<()> {
        let numbers = self
            .camera_matrix
            .iter()
            .flatten()
            .enumerate()
            .map(|(i, &v)| (format!("camera_matrix[{}][{}]", i / 3, i % 3), v))
            .chain(
                self.dist_coeffs
                    .iter()
                    .enumerate()
                    .map(|(i, &v)| (format!("dist_coeffs[{i}]"), v)),
            );
        for (field, value) in numbers {
            if !value.is_finite() {
                return Err(Error::NonFinite {
                    path: path.to_path_buf(),
                    field,
                    value,
                });
            }
        }
        // serde_json turns NaN into null: a null pose field was a NaN.
        for field in ["roll_deg", "tilt_deg", "pan_deg", "height_m", "rms"] {
            if self.extra.get(field).is_some_and(|v| v.is_null()) {
                return Err(Error::NonFinite {
                    path: path.to_path_buf(),
                    field: field.into(),
                    value: f64::NAN,
                });
            }
        }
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

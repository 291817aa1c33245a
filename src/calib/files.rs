//! Calibration files: `camera.json` (see `camera::CameraFile`) with the calibration report in
//! its extra fields, the stereo JSON file, and OpenCV FileStorage YAML (`%YAML:1.0` with
//! `!!opencv-matrix` nodes) that `cv2.FileStorage` reads and writes. Errors name the file and
//! the field.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::json;

use super::dataset::SetCalibration;
use super::stereo::{Rectification, RectifyWarp, StereoCalibration};
use super::CalibError;
use crate::camera::{CameraFile, Distortion, Lens};
use crate::error::{Error, Result};

fn file_err(path: &Path, field: &str, reason: impl Into<String>) -> Error {
    Error::Calib(CalibError::File {
        path: path.display().to_string(),
        field: field.to_string(),
        reason: reason.into(),
    })
}

/// `camera.json` for a calibrated photo set: K, distortion, size, RMS, per-view RMS, the
/// parameters' standard deviations and the images used and rejected.
pub fn camera_file(set: &SetCalibration, pattern: super::Pattern, square: f64) -> CameraFile {
    let c = &set.calibration;
    let mut f = CameraFile::from_lens(&c.lens, Some(c.image_size));
    let sd = c.std_dev_intrinsics;
    let names = ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"];
    let sd_map: serde_json::Map<String, serde_json::Value> = names
        .iter()
        .zip(sd)
        .map(|(n, v)| (n.to_string(), json!(v)))
        .collect();
    let e = &mut f.extra;
    e.insert("rms".into(), json!(c.rms));
    e.insert("per_view_rms".into(), json!(c.per_view_rms));
    e.insert(
        "std_dev_intrinsics".into(),
        serde_json::Value::Object(sd_map),
    );
    e.insert("pattern".into(), json!([pattern.cols, pattern.rows]));
    e.insert("square_size".into(), json!(square));
    e.insert(
        "images_used".into(),
        json!(set
            .used
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()),
    );
    e.insert(
        "images_rejected".into(),
        json!(set
            .rejected
            .iter()
            .map(|(p, r)| json!({"image": p.display().to_string(), "reason": r}))
            .collect::<Vec<_>>()),
    );
    if !set.size_adjusted.is_empty() {
        e.insert("images_size_adjusted".into(), json!(set.size_adjusted));
    }
    e.insert(
        "poses".into(),
        json!(c
            .poses
            .iter()
            .map(|p| json!({"rvec": p.rvec, "tvec": p.t}))
            .collect::<Vec<_>>()),
    );
    f
}

/// Reads a camera from `camera.json` or FileStorage YAML (by extension: .yml / .yaml) with
/// every check of [`CameraFile::load`].
pub fn load_camera(path: &Path) -> Result<(Lens, Option<[u32; 2]>)> {
    let f = CameraFile::load(path)?;
    Ok((f.checked_lens(path)?, f.image_size))
}

// ---------------------------------------------------------------- FileStorage YAML

/// A node of the FileStorage subset we read: scalars and `!!opencv-matrix` nodes.
#[derive(Clone, Debug, PartialEq)]
pub enum YamlNode {
    Scalar(String),
    Matrix {
        rows: usize,
        cols: usize,
        data: Vec<f64>,
    },
}

/// Writes FileStorage YAML entries in order.
#[derive(Debug, Default)]
pub struct YamlWriter {
    text: String,
    /// The first entry holding NaN or infinity: `save` refuses to write it.
    non_finite: Option<(String, f64)>,
}

fn num(v: f64) -> String {
    // OpenCV prints doubles with %.16e; any strtod-readable form is accepted back.
    format!("{v:.16e}")
}

impl YamlWriter {
    pub fn new() -> Self {
        Self {
            text: "%YAML:1.0\n---\n".into(),
            non_finite: None,
        }
    }

    pub fn int(&mut self, key: &str, v: i64) -> &mut Self {
        let _ = writeln!(self.text, "{key}: {v}");
        self
    }

    fn note_finite(&mut self, key: &str, values: &[f64]) {
        if self.non_finite.is_none() {
            if let Some(&v) = values.iter().find(|v| !v.is_finite()) {
                self.non_finite = Some((key.to_string(), v));
            }
        }
    }

    pub fn real(&mut self, key: &str, v: f64) -> &mut Self {
        self.note_finite(key, &[v]);
        let _ = writeln!(self.text, "{key}: {}", num(v));
        self
    }

    pub fn string(&mut self, key: &str, v: &str) -> &mut Self {
        let _ = writeln!(self.text, "{key}: \"{}\"", v.replace('"', "'"));
        self
    }

    pub fn matrix(&mut self, key: &str, rows: usize, cols: usize, data: &[f64]) -> &mut Self {
        self.note_finite(key, data);
        let _ = writeln!(self.text, "{key}: !!opencv-matrix");
        let _ = writeln!(self.text, "   rows: {rows}\n   cols: {cols}\n   dt: d");
        let items: Vec<String> = data.iter().map(|&v| num(v)).collect();
        let mut line = String::from("   data: [ ");
        for (i, it) in items.iter().enumerate() {
            line.push_str(it);
            if i + 1 < items.len() {
                line.push_str(", ");
                if (i + 1) % 3 == 0 {
                    self.text.push_str(line.trim_end());
                    self.text.push('\n');
                    line = String::from("       ");
                }
            }
        }
        line.push_str(" ]");
        self.text.push_str(&line);
        self.text.push('\n');
        self
    }

    /// Writes the file atomically; refuses when an entry holds NaN or infinity.
    pub fn save(&self, path: &Path) -> Result<()> {
        if let Some((field, value)) = &self.non_finite {
            return Err(Error::NonFinite {
                path: path.to_path_buf(),
                field: field.clone(),
                value: *value,
            });
        }
        crate::json::write_atomic(path, self.text.as_bytes())
    }

    pub fn text(&self) -> &str {
        &self.text
    }
}

/// Parses the top-level entries of a FileStorage YAML file.
pub fn parse_yaml(text: &str, path: &Path) -> Result<BTreeMap<String, YamlNode>> {
    let mut out = BTreeMap::new();
    let lines: Vec<&str> = text.lines().collect();
    if !lines
        .first()
        .is_some_and(|l| l.trim_start().starts_with("%YAML"))
    {
        return Err(file_err(
            path,
            "header",
            "not an OpenCV FileStorage file (no %YAML line)",
        ));
    }
    let mut i = 1;
    while i < lines.len() {
        let raw = lines[i];
        let line = raw.split('#').next().unwrap_or("").trim_end();
        i += 1;
        if line.trim().is_empty() || line.trim() == "---" || line.starts_with(' ') {
            continue;
        }
        let Some((key, value)) = line.split_once(':') else {
            return Err(file_err(path, line.trim(), "expected `key: value`"));
        };
        let key = key.trim().to_string();
        let value = value.trim();
        if value.starts_with("!!opencv-matrix") {
            let mut fields: BTreeMap<String, String> = BTreeMap::new();
            while i < lines.len() && (lines[i].starts_with(' ') || lines[i].trim().is_empty()) {
                let l = lines[i].trim();
                i += 1;
                if l.is_empty() {
                    continue;
                }
                let Some((k, v)) = l.split_once(':') else {
                    return Err(file_err(path, &key, format!("bad matrix line {l:?}")));
                };
                let mut v = v.trim().to_string();
                if k.trim() == "data" {
                    // Only the line just added can close the list (keeps this linear).
                    let mut closed = v.contains(']');
                    while !closed && i < lines.len() {
                        let next = lines[i].trim();
                        closed = next.contains(']');
                        v.push(' ');
                        v.push_str(next);
                        i += 1;
                    }
                }
                fields.insert(k.trim().to_string(), v);
            }
            let get = |k: &str| {
                fields
                    .get(k)
                    .ok_or_else(|| file_err(path, &key, format!("matrix without `{k}`")))
            };
            let rows: usize = get("rows")?
                .parse()
                .map_err(|_| file_err(path, &key, "rows is not a number"))?;
            let cols: usize = get("cols")?
                .parse()
                .map_err(|_| file_err(path, &key, "cols is not a number"))?;
            let d = get("data")?;
            let inner = d
                .trim()
                .strip_prefix('[')
                .and_then(|s| s.strip_suffix(']'))
                .ok_or_else(|| file_err(path, &key, "data is not a [ ... ] list"))?;
            let data = inner
                .split(',')
                .map(|t| t.trim())
                .filter(|t| !t.is_empty())
                .map(|t| {
                    t.parse::<f64>()
                        .map_err(|_| file_err(path, &key, format!("bad number {t:?} in data")))
                })
                .collect::<Result<Vec<f64>>>()?;
            if rows.checked_mul(cols) != Some(data.len()) {
                return Err(file_err(
                    path,
                    &key,
                    format!("{} values for a {rows}x{cols} matrix", data.len()),
                ));
            }
            if data.iter().any(|v| !v.is_finite()) {
                return Err(file_err(path, &key, "NaN or infinite value"));
            }
            out.insert(key, YamlNode::Matrix { rows, cols, data });
        } else {
            out.insert(key, YamlNode::Scalar(value.trim_matches('"').to_string()));
        }
    }
    Ok(out)
}

pub fn read_yaml(path: &Path) -> Result<BTreeMap<String, YamlNode>> {
    let text = crate::json::read_text(path)?;
    parse_yaml(&text, path)
}

fn yaml_matrix(
    m: &BTreeMap<String, YamlNode>,
    path: &Path,
    key: &str,
    shapes: &[(usize, usize)],
) -> Result<Vec<f64>> {
    match m.get(key) {
        Some(YamlNode::Matrix { rows, cols, data }) => {
            if shapes.contains(&(*rows, *cols)) {
                Ok(data.clone())
            } else {
                Err(file_err(
                    path,
                    key,
                    format!("{rows}x{cols} matrix, expected {shapes:?}"),
                ))
            }
        }
        Some(_) => Err(file_err(path, key, "not an opencv-matrix")),
        None => Err(file_err(path, key, "missing")),
    }
}

/// An optional positive size field; present but not an integer from 1 to MAX_SIDE is an error.
fn yaml_side(m: &BTreeMap<String, YamlNode>, path: &Path, key: &str) -> Result<Option<u32>> {
    let max = crate::frame::MAX_SIDE;
    match m.get(key) {
        None => Ok(None),
        Some(YamlNode::Scalar(s)) => match s.parse::<u32>() {
            Ok(v) if (1..=max).contains(&v) => Ok(Some(v)),
            _ => Err(file_err(
                path,
                key,
                format!("{s:?}: expected an integer from 1 to {max}"),
            )),
        },
        Some(_) => Err(file_err(
            path,
            key,
            "wrong type: expected an integer, found a matrix",
        )),
    }
}

fn k_of(v: &[f64]) -> [[f64; 3]; 3] {
    [[v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]]]
}

fn lens_from_yaml(m: &BTreeMap<String, YamlNode>, path: &Path, k: &str, d: &str) -> Result<Lens> {
    let kv = yaml_matrix(m, path, k, &[(3, 3)])?;
    let dv = yaml_matrix(
        m,
        path,
        d,
        &[(1, 4), (1, 5), (4, 1), (5, 1), (1, 8), (8, 1)],
    )?;
    let dist = Distortion::from_slice(&dv).map_err(|e| file_err(path, d, e.to_string()))?;
    Lens::new(k_of(&kv), dist).map_err(|e| file_err(path, k, e.to_string()))
}

/// FileStorage YAML like OpenCV's calibration sample writes: image_width, image_height,
/// camera_matrix, distortion_coefficients, avg_reprojection_error.
pub fn write_camera_yaml(
    path: &Path,
    lens: &Lens,
    size: Option<[u32; 2]>,
    rms: Option<f64>,
) -> Result<()> {
    let mut w = YamlWriter::new();
    if let Some(s) = size {
        w.int("image_width", s[0] as i64)
            .int("image_height", s[1] as i64);
    }
    w.matrix("camera_matrix", 3, 3, &lens.k.concat());
    w.matrix("distortion_coefficients", 1, 5, &lens.dist.to_array());
    if let Some(r) = rms {
        w.real("avg_reprojection_error", r);
    }
    w.save(path)
}

pub fn read_camera_yaml(path: &Path) -> Result<(Lens, Option<[u32; 2]>)> {
    camera_from_yaml_str(&crate::json::read_text(path)?, path)
}

/// A camera from FileStorage YAML text (`path` names it in errors), with the checks of
/// [`CameraFile::load`].
pub fn camera_from_yaml_str(text: &str, path: &Path) -> Result<(Lens, Option<[u32; 2]>)> {
    let m = parse_yaml(text, path)?;
    let lens = lens_from_yaml(&m, path, "camera_matrix", "distortion_coefficients")?;
    let size = match (
        yaml_side(&m, path, "image_width")?,
        yaml_side(&m, path, "image_height")?,
    ) {
        (Some(w), Some(h)) => Some([w, h]),
        _ => None,
    };
    crate::camera::check_plausible(&lens, size, path)?;
    Ok((lens, size))
}

// ---------------------------------------------------------------- stereo files

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CameraBlock {
    pub camera_matrix: [[f64; 3]; 3],
    pub dist_coeffs: Vec<f64>,
}

/// The warp a GPU stage applies per camera (see [`RectifyWarp`]).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct WarpBlock {
    /// Output pixel (u, v, 1) -> normalized source ray (before distortion), row-major.
    pub out_to_normalized: [[f64; 3]; 3],
    pub camera_matrix: [[f64; 3]; 3],
    pub dist_coeffs: Vec<f64>,
    pub size: [u32; 2],
}

impl WarpBlock {
    pub fn from_warp(w: &RectifyWarp) -> Self {
        Self {
            out_to_normalized: w.out_to_normalized,
            camera_matrix: w.lens.k,
            dist_coeffs: w.lens.dist.to_array().to_vec(),
            size: w.size,
        }
    }
}

/// `stereo.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[allow(non_snake_case)]
pub struct StereoFile {
    pub image_size: [u32; 2],
    pub left: CameraBlock,
    pub right: CameraBlock,
    pub R: [[f64; 3]; 3],
    pub T: [f64; 3],
    pub E: [[f64; 3]; 3],
    pub F: [[f64; 3]; 3],
    pub R1: [[f64; 3]; 3],
    pub R2: [[f64; 3]; 3],
    pub P1: [[f64; 4]; 3],
    pub P2: [[f64; 4]; 3],
    pub Q: [[f64; 4]; 4],
    /// Valid pixels [x, y, w, h] of each rectified image.
    pub roi1: [i64; 4],
    pub roi2: [i64; 4],
    pub alpha: f64,
    pub rms: f64,
    pub per_view_rms: Vec<[f64; 2]>,
    pub rectify_left: WarpBlock,
    pub rectify_right: WarpBlock,
}

impl StereoFile {
    pub fn new(s: &StereoCalibration, r: &Rectification, alpha: f64) -> Result<Self> {
        let block = |l: &Lens| CameraBlock {
            camera_matrix: l.k,
            dist_coeffs: l.dist.to_array().to_vec(),
        };
        Ok(Self {
            image_size: s.image_size,
            left: block(&s.left),
            right: block(&s.right),
            R: s.r,
            T: s.t,
            E: s.e,
            F: s.f,
            R1: r.r1,
            R2: r.r2,
            P1: r.p1,
            P2: r.p2,
            Q: r.q,
            roi1: r.roi1,
            roi2: r.roi2,
            alpha,
            rms: s.rms,
            per_view_rms: s.per_view_rms.clone(),
            rectify_left: WarpBlock::from_warp(&RectifyWarp::left(s, r)?),
            rectify_right: WarpBlock::from_warp(&RectifyWarp::right(s, r)?),
        })
    }

    pub fn load(path: &Path) -> Result<Self> {
        Self::from_json_str(&crate::json::read_text(path)?, path)
    }

    /// Parses and checks `stereo.json` text (`path` names it in errors).
    pub fn from_json_str(text: &str, path: &Path) -> Result<Self> {
        let f: Self = serde_json::from_str(text).map_err(|e| Error::json(path, e))?;
        for (name, b) in [("left", &f.left), ("right", &f.right)] {
            let lens = Lens::new(
                b.camera_matrix,
                Distortion::from_slice(&b.dist_coeffs)
                    .map_err(|e| file_err(path, name, e.to_string()))?,
            )
            .map_err(|e| file_err(path, name, e.to_string()))?;
            crate::camera::check_plausible(&lens, Some(f.image_size), path)?;
        }
        let all =
            f.R.iter()
                .chain(&f.E)
                .chain(&f.F)
                .chain(&f.R1)
                .chain(&f.R2)
                .flatten()
                .chain(f.T.iter());
        if all.into_iter().any(|v| !v.is_finite()) {
            return Err(file_err(path, "R/T/E/F/R1/R2", "NaN or infinite value"));
        }
        Ok(f)
    }

    /// Writes the file atomically; refuses NaN or infinity anywhere (serde_json would write
    /// null, which no reader accepts back).
    pub fn save(&self, path: &Path) -> Result<()> {
        self.check_finite(path)?;
        crate::json::write_json(path, self)
    }

    fn check_finite(&self, path: &Path) -> Result<()> {
        let m3 = |name: &'static str, m: &[[f64; 3]; 3]| {
            m.iter()
                .flatten()
                .map(move |&v| (name, v))
                .collect::<Vec<_>>()
        };
        let m4 = |name: &'static str, m: &[[f64; 4]]| {
            m.iter()
                .flatten()
                .map(move |&v| (name, v))
                .collect::<Vec<_>>()
        };
        let mut all = Vec::new();
        all.extend(m3("left.camera_matrix", &self.left.camera_matrix));
        all.extend(m3("right.camera_matrix", &self.right.camera_matrix));
        all.extend(
            self.left
                .dist_coeffs
                .iter()
                .map(|&v| ("left.dist_coeffs", v)),
        );
        all.extend(
            self.right
                .dist_coeffs
                .iter()
                .map(|&v| ("right.dist_coeffs", v)),
        );
        all.extend(m3("R", &self.R));
        all.extend(self.T.iter().map(|&v| ("T", v)));
        all.extend(m3("E", &self.E));
        all.extend(m3("F", &self.F));
        all.extend(m3("R1", &self.R1));
        all.extend(m3("R2", &self.R2));
        all.extend(m4("P1", &self.P1));
        all.extend(m4("P2", &self.P2));
        all.extend(m4("Q", &self.Q));
        all.push(("alpha", self.alpha));
        all.push(("rms", self.rms));
        all.extend(
            self.per_view_rms
                .iter()
                .flatten()
                .map(|&v| ("per_view_rms", v)),
        );
        for (name, b) in [
            ("rectify_left", &self.rectify_left),
            ("rectify_right", &self.rectify_right),
        ] {
            all.extend(m3(name, &b.out_to_normalized));
            all.extend(m3(name, &b.camera_matrix));
            all.extend(b.dist_coeffs.iter().map(|&v| (name, v)));
        }
        match all.into_iter().find(|(_, v)| !v.is_finite()) {
            Some((field, value)) => Err(Error::NonFinite {
                path: path.to_path_buf(),
                field: field.into(),
                value,
            }),
            None => Ok(()),
        }
    }

    /// The same content as FileStorage YAML (OpenCV's stereo sample names: M1, D1, M2, D2,
    /// R, T, E, F, R1, R2, P1, P2, Q).
    pub fn save_yaml(&self, path: &Path) -> Result<()> {
        let mut w = YamlWriter::new();
        w.int("image_width", self.image_size[0] as i64)
            .int("image_height", self.image_size[1] as i64)
            .matrix("M1", 3, 3, &self.left.camera_matrix.concat())
            .matrix("D1", 1, self.left.dist_coeffs.len(), &self.left.dist_coeffs)
            .matrix("M2", 3, 3, &self.right.camera_matrix.concat())
            .matrix(
                "D2",
                1,
                self.right.dist_coeffs.len(),
                &self.right.dist_coeffs,
            )
            .matrix("R", 3, 3, &self.R.concat())
            .matrix("T", 3, 1, &self.T)
            .matrix("E", 3, 3, &self.E.concat())
            .matrix("F", 3, 3, &self.F.concat())
            .matrix("R1", 3, 3, &self.R1.concat())
            .matrix("R2", 3, 3, &self.R2.concat())
            .matrix("P1", 3, 4, &self.P1.concat())
            .matrix("P2", 3, 4, &self.P2.concat())
            .matrix("Q", 4, 4, &self.Q.concat())
            .real("rms", self.rms);
        w.save(path)
    }
}

/// Left lens, right lens, R and T of a stereo FileStorage YAML.
pub type StereoYaml = (Lens, Lens, [[f64; 3]; 3], [f64; 3]);

/// Reads the left and right lenses of a stereo FileStorage YAML (M1, D1, M2, D2) with R, T.
pub fn read_stereo_yaml(path: &Path) -> Result<StereoYaml> {
    let m = read_yaml(path)?;
    let l = lens_from_yaml(&m, path, "M1", "D1")?;
    let r = lens_from_yaml(&m, path, "M2", "D2")?;
    let rv = yaml_matrix(&m, path, "R", &[(3, 3)])?;
    let tv = yaml_matrix(&m, path, "T", &[(3, 1), (1, 3)])?;
    Ok((l, r, k_of(&rv), [tv[0], tv[1], tv[2]]))
}

// ---------------------------------------------------------------- homography and line files

fn value_type(v: &serde_json::Value) -> &'static str {
    match v {
        serde_json::Value::Null => "null",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "a list",
        serde_json::Value::Object(_) => "an object",
    }
}

fn parse_json_object(
    text: &str,
    path: &Path,
) -> Result<serde_json::Map<String, serde_json::Value>> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| Error::json(path, e))?;
    match v {
        serde_json::Value::Object(m) => Ok(m),
        other => Err(Error::file(
            path,
            "(top level)",
            format!("expected a JSON object, found {}", value_type(&other)),
        )),
    }
}

/// `n` finite numbers from a JSON list in field `field`.
fn finite_numbers<const N: usize>(
    v: &serde_json::Value,
    path: &Path,
    field: &str,
) -> Result<[f64; N]> {
    let items = v.as_array().ok_or_else(|| {
        Error::file(
            path,
            field,
            format!(
                "wrong type: expected a list of {N} numbers, found {}",
                value_type(v)
            ),
        )
    })?;
    if items.len() != N {
        return Err(Error::file(
            path,
            field,
            format!("{} values, expected {N}", items.len()),
        ));
    }
    let mut out = [0.0; N];
    for (i, (o, x)) in out.iter_mut().zip(items).enumerate() {
        let value = x.as_f64().ok_or_else(|| {
            Error::file(
                path,
                format!("{field}[{i}]"),
                format!("wrong type: expected a number, found {}", value_type(x)),
            )
        })?;
        if !value.is_finite() {
            return Err(Error::file(path, format!("{field}[{i}]"), "not finite"));
        }
        *o = value;
    }
    Ok(out)
}

/// Why `h` cannot serve as a homography (NaN, infinity, or singular), if it cannot. The test
/// is scale-free and translation-free: |det H| / (|h1| |h2| |h3|) over the columns is 1 for
/// any rotation or pure translation's linear part and 0 for a singular matrix, so a shift of
/// 10^6 pixels is not mistaken for a singular matrix.
pub fn homography_defect(h: &[[f64; 3]; 3]) -> Option<String> {
    if h.iter().flatten().any(|v| !v.is_finite()) {
        return Some("NaN or infinite entry".into());
    }
    let m = nalgebra::Matrix3::from_fn(|r, c| h[r][c]);
    let scale = m.amax();
    if scale == 0.0 {
        return Some("all entries are zero".into());
    }
    let m = m / scale;
    let columns: f64 = (0..3).map(|c| m.column(c).norm()).product();
    let ratio = m.determinant().abs() / columns;
    if ratio.is_nan() || ratio <= 1e-12 {
        return Some(format!(
            "singular (|det| / product of column norms = {ratio:.3e}, needs > 1e-12)"
        ));
    }
    None
}

/// `H.json`: `{"H": [[...], [...], [...]]}`, source pixel to output pixel, row-major; other
/// fields (`calibrate homography` adds n_inliers, rms, inliers) are kept in `extra`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HomographyFile {
    #[serde(rename = "H")]
    pub h: [[f64; 3]; 3],
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

impl HomographyFile {
    pub fn new(h: [[f64; 3]; 3]) -> Self {
        Self {
            h,
            extra: Default::default(),
        }
    }

    /// Reads and validates `H.json`: three rows of three finite numbers, not singular (a pure
    /// translation is fine). Errors name the file and the field.
    pub fn load(path: &Path) -> Result<Self> {
        Self::from_json_str(&crate::json::read_text(path)?, path)
    }

    pub fn from_json_str(text: &str, path: &Path) -> Result<Self> {
        let mut obj = parse_json_object(text, path)?;
        let Some(hv) = obj.remove("H") else {
            return Err(Error::file(path, "H", "missing"));
        };
        let rows = hv.as_array().ok_or_else(|| {
            Error::file(
                path,
                "H",
                format!(
                    "wrong type: expected 3 rows of 3 numbers, found {}",
                    value_type(&hv)
                ),
            )
        })?;
        if rows.len() != 3 {
            return Err(Error::file(
                path,
                "H",
                format!("{} rows, expected 3 rows of 3 numbers", rows.len()),
            ));
        }
        let mut h = [[0.0; 3]; 3];
        for (r, row) in rows.iter().enumerate() {
            h[r] = finite_numbers::<3>(row, path, &format!("H[{r}]"))?;
        }
        if let Some(reason) = homography_defect(&h) {
            return Err(Error::file(path, "H", reason));
        }
        Ok(Self { h, extra: obj })
    }

    /// Writes the file atomically; refuses a matrix no reader would accept.
    pub fn save(&self, path: &Path) -> Result<()> {
        if let Some(&value) = self.h.iter().flatten().find(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                path: path.to_path_buf(),
                field: "H".into(),
                value,
            });
        }
        if let Some(reason) = homography_defect(&self.h) {
            return Err(Error::file(path, "H", reason));
        }
        crate::json::write_json(path, self)
    }
}

/// Most segments a line file may hold (hand-marked files hold tens; detection hundreds).
pub const MAX_LINE_SEGMENTS: usize = 100_000;

/// Reads and validates `lines.json` (a [`LineSet`](crate::scene::vp_calibration::LineSet)):
/// `image_size` of two integers from 1 to MAX_SIDE, `road` and `vertical` lists of
/// `[x1, y1, x2, y2]` finite numbers with endpoints within ten image sizes of the image and
/// distinct. Errors name the file and the field (`road[3][1]`).
pub fn load_line_set(path: &Path) -> Result<crate::scene::vp_calibration::LineSet> {
    line_set_from_json_str(&crate::json::read_text(path)?, path)
}

pub fn line_set_from_json_str(
    text: &str,
    path: &Path,
) -> Result<crate::scene::vp_calibration::LineSet> {
    let obj = parse_json_object(text, path)?;
    let max = crate::frame::MAX_SIDE as f64;
    let size = match obj.get("image_size") {
        None => return Err(Error::file(path, "image_size", "missing")),
        Some(v) => finite_numbers::<2>(v, path, "image_size")?,
    };
    if size
        .iter()
        .any(|&s| !(s >= 1.0 && s <= max && s.fract() == 0.0))
    {
        return Err(Error::file(
            path,
            "image_size",
            format!("{size:?}: expected two integers from 1 to {max}"),
        ));
    }
    let image_size = [size[0] as u32, size[1] as u32];
    let mut lists = Vec::new();
    for field in ["road", "vertical"] {
        let Some(v) = obj.get(field) else {
            return Err(Error::file(path, field, "missing"));
        };
        let items = v.as_array().ok_or_else(|| {
            Error::file(
                path,
                field,
                format!(
                    "wrong type: expected a list of [x1, y1, x2, y2], found {}",
                    value_type(v)
                ),
            )
        })?;
        if items.len() > MAX_LINE_SEGMENTS {
            return Err(Error::file(
                path,
                field,
                format!("{} segments: at most {MAX_LINE_SEGMENTS}", items.len()),
            ));
        }
        let (w, h) = (size[0], size[1]);
        let mut segs = Vec::with_capacity(items.len());
        for (i, item) in items.iter().enumerate() {
            let name = format!("{field}[{i}]");
            let s = finite_numbers::<4>(item, path, &name)?;
            let inside = |x: f64, side: f64| x >= -10.0 * side && x <= 11.0 * side;
            if !(inside(s[0], w) && inside(s[1], h) && inside(s[2], w) && inside(s[3], h)) {
                return Err(Error::file(
                    path,
                    name,
                    format!(
                        "{s:?}: endpoints must lie within ten image sizes of the {w}x{h} image"
                    ),
                ));
            }
            if s[0] == s[2] && s[1] == s[3] {
                return Err(Error::file(
                    path,
                    name,
                    "zero-length segment (both ends equal)",
                ));
            }
            segs.push(s);
        }
        lists.push(segs);
    }
    let vertical = lists.pop().unwrap_or_default();
    let road = lists.pop().unwrap_or_default();
    Ok(crate::scene::vp_calibration::LineSet {
        image_size,
        road,
        vertical,
    })
}

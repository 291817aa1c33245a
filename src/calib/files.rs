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

/// Reads a camera from `camera.json` or FileStorage YAML (by extension: .yml / .yaml).
pub fn load_camera(path: &Path) -> Result<(Lens, Option<[u32; 2]>)> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if ext == "yml" || ext == "yaml" {
        return read_camera_yaml(path);
    }
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| Error::Json {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    check_json_fields(&v, path)?;
    let f: CameraFile = serde_json::from_value(v).map_err(|e| Error::Json {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    let lens = f.lens().map_err(|e| {
        let field = if e.to_string().contains("dist_coeffs") {
            "dist_coeffs"
        } else {
            "camera_matrix"
        };
        file_err(path, field, e.to_string())
    })?;
    Ok((lens, f.image_size))
}

/// Shape and type checks that name the field (serde's messages only give a column).
fn check_json_fields(v: &serde_json::Value, path: &Path) -> Result<()> {
    let numbers = |x: &serde_json::Value| x.as_array().map(|a| a.iter().all(|n| n.is_number()));
    let Some(obj) = v.as_object() else {
        return Err(file_err(path, "(top level)", "expected a JSON object"));
    };
    match obj.get("camera_matrix").and_then(|m| m.as_array()) {
        Some(rows)
            if rows.len() == 3
                && rows.iter().all(|r| {
                    r.as_array().is_some_and(|c| c.len() == 3) && numbers(r) == Some(true)
                }) => {}
        Some(_) => {
            return Err(file_err(
                path,
                "camera_matrix",
                "expected 3 rows of 3 numbers",
            ))
        }
        None => return Err(file_err(path, "camera_matrix", "missing or not a list")),
    }
    match obj.get("dist_coeffs") {
        Some(d) if numbers(d) == Some(true) => {}
        Some(_) => return Err(file_err(path, "dist_coeffs", "expected a list of numbers")),
        None => return Err(file_err(path, "dist_coeffs", "missing")),
    }
    if let Some(s) = obj.get("image_size") {
        let ok = s.as_array().is_some_and(|a| {
            a.len() == 2
                && a.iter()
                    .all(|n| n.as_u64().is_some_and(|x| x > 0 && x <= u32::MAX as u64))
        });
        if !ok {
            return Err(file_err(
                path,
                "image_size",
                "expected [width, height], positive integers",
            ));
        }
    }
    Ok(())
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
}

fn num(v: f64) -> String {
    // OpenCV prints doubles with %.16e; any strtod-readable form is accepted back.
    format!("{v:.16e}")
}

impl YamlWriter {
    pub fn new() -> Self {
        Self {
            text: "%YAML:1.0\n---\n".into(),
        }
    }

    pub fn int(&mut self, key: &str, v: i64) -> &mut Self {
        let _ = writeln!(self.text, "{key}: {v}");
        self
    }

    pub fn real(&mut self, key: &str, v: f64) -> &mut Self {
        let _ = writeln!(self.text, "{key}: {}", num(v));
        self
    }

    pub fn string(&mut self, key: &str, v: &str) -> &mut Self {
        let _ = writeln!(self.text, "{key}: \"{}\"", v.replace('"', "'"));
        self
    }

    pub fn matrix(&mut self, key: &str, rows: usize, cols: usize, data: &[f64]) -> &mut Self {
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

    pub fn save(&self, path: &Path) -> Result<()> {
        std::fs::write(path, &self.text).map_err(|e| Error::io(path, e))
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
                    while !v.contains(']') && i < lines.len() {
                        v.push(' ');
                        v.push_str(lines[i].trim());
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
            if data.len() != rows * cols {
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
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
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

fn yaml_uint(m: &BTreeMap<String, YamlNode>, key: &str) -> Option<u32> {
    match m.get(key) {
        Some(YamlNode::Scalar(s)) => s.parse().ok(),
        _ => None,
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
    let m = read_yaml(path)?;
    let lens = lens_from_yaml(&m, path, "camera_matrix", "distortion_coefficients")?;
    let size = match (yaml_uint(&m, "image_width"), yaml_uint(&m, "image_height")) {
        (Some(w), Some(h)) if w > 0 && h > 0 => Some([w, h]),
        _ => None,
    };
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
        let f: Self = crate::json::read_json(path)?;
        for (name, b) in [("left", &f.left), ("right", &f.right)] {
            Lens::new(
                b.camera_matrix,
                Distortion::from_slice(&b.dist_coeffs)
                    .map_err(|e| file_err(path, name, e.to_string()))?,
            )
            .map_err(|e| file_err(path, name, e.to_string()))?;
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

    pub fn save(&self, path: &Path) -> Result<()> {
        crate::json::write_json(path, self)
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

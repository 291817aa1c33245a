//! Streaming reader of the IMU attitude CSV (see `docs/imu.md`): a header naming the columns,
//! then one sample a line. Two layouts, told apart by the header's names (any order, other
//! columns ignored):
//! - `t,roll,pitch,yaw`: seconds and degrees, the IMU's roll, pitch and yaw in the camera's angle
//!   conventions (`docs/conventions.md`: roll about the forward axis, pitch = tilt about the
//!   right axis, yaw = pan about the vertical), i.e. what `scene::imu_csv` writes;
//! - `t,qw,qx,qy,qz`: seconds and the Hamilton unit quaternion that rotates IMU-frame vectors
//!   into the world frame (the usual IMU/ROS orientation output).
//!
//! Lines are read one at a time (at most [`MAX_LINE_BYTES`] each), so memory stays bounded
//! however long the log is.

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use nalgebra::{Quaternion, UnitQuaternion};

use super::euler_attitude;
use crate::error::{Error, Result};

/// The longest line accepted; longer ones are an error rather than an unbounded allocation.
pub const MAX_LINE_BYTES: usize = 4096;

/// How far a quaternion's norm may be from 1 before the row is rejected (it is normalized).
pub const QUATERNION_NORM_TOLERANCE: f64 = 0.01;

/// Which layout the header names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImuFormat {
    /// `t,roll,pitch,yaw` in degrees.
    Euler,
    /// `t,qw,qx,qy,qz`.
    Quaternion,
}

/// One sample: its time and the attitude `M`, the rotation from world coordinates to IMU
/// coordinates (`x_imu = M x_world`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuRow {
    /// 1-based line number in the file.
    pub line: usize,
    pub t: f64,
    pub attitude: UnitQuaternion<f64>,
}

/// Reads samples one line at a time.
#[derive(Debug)]
pub struct ImuCsvReader<R> {
    reader: R,
    path: PathBuf,
    line: usize,
    format: ImuFormat,
    /// Column index of each value: t then roll, pitch, yaw or qw, qx, qy, qz.
    columns: Vec<usize>,
    names: &'static [&'static str],
    header_fields: usize,
    buf: String,
}

const EULER: &[&str] = &["t", "roll", "pitch", "yaw"];
const QUATERNION: &[&str] = &["t", "qw", "qx", "qy", "qz"];

impl ImuCsvReader<BufReader<File>> {
    pub fn open(path: &Path) -> Result<Self> {
        let file = File::open(path).map_err(|e| Error::io(path, e))?;
        Self::new(BufReader::new(file), path)
    }
}

impl<R: BufRead> ImuCsvReader<R> {
    /// Reads the header from `reader`; `path` names the source in errors.
    pub fn new(reader: R, path: &Path) -> Result<Self> {
        let mut this = Self {
            reader,
            path: path.to_path_buf(),
            line: 0,
            format: ImuFormat::Euler,
            columns: Vec::new(),
            names: EULER,
            header_fields: 0,
            buf: String::new(),
        };
        let header = loop {
            if !this.read_line()? {
                return Err(Error::param(
                    "IMU CSV",
                    format!("{} is empty (no header line)", path.display()),
                ));
            }
            let text = this.buf.trim();
            if !text.is_empty() {
                break text.to_string();
            }
        };
        let fields: Vec<String> = header
            .split(',')
            .map(|s| s.trim().to_ascii_lowercase())
            .collect();
        let find = |names: &'static [&'static str]| -> Result<Option<Vec<usize>>> {
            let mut idx = Vec::with_capacity(names.len());
            for n in names {
                let hits: Vec<usize> = (0..fields.len()).filter(|&k| fields[k] == *n).collect();
                match hits.len() {
                    0 => return Ok(None),
                    1 => idx.push(hits[0]),
                    _ => {
                        return Err(Error::input_line(
                            path,
                            this.line,
                            format!("the header names column `{n}` twice"),
                        ))
                    }
                }
            }
            Ok(Some(idx))
        };
        let euler = find(EULER)?;
        let quat = find(QUATERNION)?;
        let (format, columns, names) = match (euler, quat) {
            (Some(e), None) => (ImuFormat::Euler, e, EULER),
            (None, Some(q)) => (ImuFormat::Quaternion, q, QUATERNION),
            (Some(_), Some(_)) => {
                return Err(Error::input_line(
                    path,
                    this.line,
                    "the header names both roll,pitch,yaw and qw,qx,qy,qz: keep one layout",
                ))
            }
            (None, None) => {
                return Err(Error::input_line(
                    path,
                    this.line,
                    format!(
                    "header {header:?} names neither t,roll,pitch,yaw (degrees) nor t,qw,qx,qy,qz"
                ),
                ))
            }
        };
        this.format = format;
        this.columns = columns;
        this.names = names;
        this.header_fields = fields.len();
        Ok(this)
    }

    pub fn format(&self) -> ImuFormat {
        self.format
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Reads one line into `buf` (without its newline); false at the end of the input.
    fn read_line(&mut self) -> Result<bool> {
        self.buf.clear();
        let limit = MAX_LINE_BYTES as u64 + 1;
        let n = (&mut self.reader)
            .take(limit)
            .read_line(&mut self.buf)
            .map_err(|e| Error::io(&self.path, e))?;
        if n == 0 {
            return Ok(false);
        }
        self.line += 1;
        if self.buf.ends_with('\n') {
            self.buf.pop();
            if self.buf.ends_with('\r') {
                self.buf.pop();
            }
        } else if n as u64 == limit {
            return Err(Error::input_line(
                &self.path,
                self.line,
                format!("longer than {MAX_LINE_BYTES} bytes"),
            ));
        }
        Ok(true)
    }

    /// The next sample, or `None` at the end. Blank lines and lines starting with `#` are skipped.
    pub fn next_row(&mut self) -> Result<Option<ImuRow>> {
        loop {
            if !self.read_line()? {
                return Ok(None);
            }
            let text = self.buf.trim();
            if text.is_empty() || text.starts_with('#') {
                continue;
            }
            return self.parse_row().map(Some);
        }
    }

    fn parse_row(&self) -> Result<ImuRow> {
        let fields: Vec<&str> = self.buf.split(',').map(str::trim).collect();
        if fields.len() != self.header_fields {
            return Err(Error::input_line(
                &self.path,
                self.line,
                format!(
                    "{} fields, the header has {}",
                    fields.len(),
                    self.header_fields
                ),
            ));
        }
        let mut v = [0.0f64; 5];
        for (k, (&col, &name)) in self.columns.iter().zip(self.names).enumerate() {
            let text = fields[col];
            let x: f64 = text.parse().map_err(|e| Error::InputLine {
                path: self.path.clone(),
                line: self.line,
                reason: format!(
                    "column `{name}` (field {}): {text:?} is not a number",
                    col + 1
                ),
                source: Some(Box::new(e)),
            })?;
            if !x.is_finite() {
                return Err(Error::input_line(
                    &self.path,
                    self.line,
                    format!("column `{name}` (field {}): {text} is not finite", col + 1),
                ));
            }
            v[k] = x;
        }
        let attitude = match self.format {
            ImuFormat::Euler => euler_attitude(v[1], v[2], v[3]),
            ImuFormat::Quaternion => {
                let q = Quaternion::new(v[1], v[2], v[3], v[4]);
                let norm = q.norm();
                if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                    return Err(Error::input_line(
                        &self.path,
                        self.line,
                        format!("quaternion (qw,qx,qy,qz) has norm {norm:.4}, not 1"),
                    ));
                }
                // The file's quaternion takes IMU vectors to the world: M is its inverse.
                UnitQuaternion::new_normalize(q).inverse()
            }
        };
        Ok(ImuRow {
            line: self.line,
            t: v[0],
            attitude,
        })
    }
}

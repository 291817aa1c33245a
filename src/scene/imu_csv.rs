//! The IMU attitude CSV: a header `t,roll,pitch,yaw` and one sample a line, time in seconds and
//! angles in degrees. The synthetic sequences write the camera's own roll, tilt (as pitch) and
//! pan (as yaw) in the conventions of [`super`], i.e. an IMU aligned with the camera.

use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuSample {
    pub t: f64,
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
}

pub fn write(path: &Path, samples: &[ImuSample]) -> Result<()> {
    let mut out = String::from("t,roll,pitch,yaw\n");
    for s in samples {
        out.push_str(&format!(
            "{:.6},{:.9},{:.9},{:.9}\n",
            s.t, s.roll, s.pitch, s.yaw
        ));
    }
    let mut f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    f.write_all(out.as_bytes()).map_err(|e| Error::io(path, e))
}

/// Reads the CSV back; a malformed line names its number.
pub fn read(path: &Path) -> Result<Vec<ImuSample>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or("");
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    if cols != ["t", "roll", "pitch", "yaw"] {
        return Err(Error::param(
            "IMU CSV header",
            format!("{header:?}, expected t,roll,pitch,yaw"),
        ));
    }
    let mut out = Vec::new();
    for (k, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let v: Vec<f64> = line
            .split(',')
            .map(|s| s.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| Error::param("IMU CSV", format!("line {}: not four numbers", k + 2)))?;
        if v.len() != 4 || v.iter().any(|x| !x.is_finite()) {
            return Err(Error::param(
                "IMU CSV",
                format!("line {}: need four finite numbers", k + 2),
            ));
        }
        out.push(ImuSample {
            t: v[0],
            roll: v[1],
            pitch: v[2],
            yaw: v[3],
        });
    }
    Ok(out)
}

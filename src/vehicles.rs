//! Vehicles ahead from a detector's boxes: `--vehicles boxes.jsonl`, one JSON object a line,
//! `{"frame": N, "boxes": [[x, y, w, h], ...]}` with recorded (distorted) pixel boxes as
//! `measure --vehicle-box` takes them, and the distance to each (Xu & Wang eq. 20,
//! [`scene::measure::vehicle_distance`](crate::scene::measure::vehicle_distance)).
//!
//! Policy: a malformed line, a repeated frame, or a box with a non-finite value or a width or
//! height that is not positive is an error naming the file and line. A frame index the input
//! does not have is an error from [`VehicleBoxes::check_frames`] once the frame count is
//! known. A box that is not inside the image gets a per-frame warning and no distance.

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::scene::measure::vehicle_distance;
use crate::scene::RoadCamera;

/// The longest line accepted (bytes).
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// How far (pixels) a box may reach past the image border before it counts as outside.
pub const BORDER_TOLERANCE_PX: f64 = 1.0;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxesLine {
    frame: u64,
    boxes: Vec<[f64; 4]>,
}

/// The boxes of every frame that has some.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VehicleBoxes {
    path: PathBuf,
    frames: BTreeMap<u64, Vec<[f64; 4]>>,
}

impl VehicleBoxes {
    pub fn load(path: &Path) -> Result<Self> {
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        Self::parse(BufReader::new(file), path)
    }

    /// Reads JSON Lines from `reader`; `path` names the source in errors.
    pub fn parse(mut reader: impl BufRead, path: &Path) -> Result<Self> {
        let mut frames = BTreeMap::new();
        let mut buf = String::new();
        let mut line = 0usize;
        loop {
            buf.clear();
            let limit = MAX_LINE_BYTES as u64 + 1;
            let n = (&mut reader)
                .take(limit)
                .read_line(&mut buf)
                .map_err(|e| Error::io(path, e))?;
            if n == 0 {
                break;
            }
            line += 1;
            if !buf.ends_with('\n') && n as u64 == limit {
                return Err(Error::input_line(
                    path,
                    line,
                    format!("longer than {MAX_LINE_BYTES} bytes"),
                ));
            }
            let text = buf.trim();
            if text.is_empty() {
                continue;
            }
            let parsed: BoxesLine = serde_json::from_str(text).map_err(|e| Error::InputLine {
                path: path.to_path_buf(),
                line,
                reason: "expected {\"frame\": N, \"boxes\": [[x, y, w, h], ...]}".into(),
                source: Some(Box::new(e)),
            })?;
            for (k, b) in parsed.boxes.iter().enumerate() {
                if b.iter().any(|v| !v.is_finite()) || b[2] <= 0.0 || b[3] <= 0.0 {
                    return Err(Error::input_line(
                        path,
                        line,
                        format!(
                            "box {k} {b:?} of frame {}: needs finite values and a positive width and height",
                            parsed.frame
                        ),
                    ));
                }
            }
            if frames.insert(parsed.frame, parsed.boxes).is_some() {
                return Err(Error::input_line(
                    path,
                    line,
                    format!("frame {} is listed twice", parsed.frame),
                ));
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            frames,
        })
    }

    /// The boxes of frame `index` (empty when it has none).
    pub fn boxes(&self, index: u64) -> &[[f64; 4]] {
        self.frames.get(&index).map(Vec::as_slice).unwrap_or(&[])
    }

    /// Frame indices in the file that an input of `frame_count` frames does not have.
    pub fn unknown_frames(&self, frame_count: u64) -> Vec<u64> {
        self.frames.range(frame_count..).map(|(k, _)| *k).collect()
    }

    /// An error naming the first frame index beyond an input of `frame_count` frames.
    pub fn check_frames(&self, frame_count: u64) -> Result<()> {
        match self.unknown_frames(frame_count).first() {
            None => Ok(()),
            Some(k) => Err(Error::param(
                "vehicle boxes",
                format!(
                    "{}: frame {k} does not exist (the input has {frame_count} frames, 0 to {})",
                    self.path.display(),
                    frame_count.saturating_sub(1)
                ),
            )),
        }
    }
}

/// One vehicle's measure for a frame's record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VehicleRecord {
    /// The box (x, y, w, h), recorded pixels.
    pub bbox: [f64; 4],
    /// From the car's front to the vehicle's rear, metres.
    pub distance_m: Option<f64>,
    /// The road point (X, Y) taken for the vehicle's rear, metres.
    pub road_point: Option<[f64; 2]>,
    /// Why there is no distance (box outside the image, above the horizon, ...).
    pub warning: Option<String>,
}

/// Why a box is not inside a `width x height` image, if it is not.
pub fn outside_image(bbox: &[f64; 4], width: u32, height: u32) -> Option<String> {
    let [x, y, w, h] = *bbox;
    let t = BORDER_TOLERANCE_PX;
    let inside = x >= -t && y >= -t && x + w <= width as f64 + t && y + h <= height as f64 + t;
    (!inside).then(|| format!("box {bbox:?} is not inside the {width}x{height} image"))
}

/// Distances to the vehicles of one frame seen by `camera` (the frame's camera, IMU-corrected
/// where there is an IMU); `front_offset_m` is the camera-to-front-bumper distance.
pub fn measure(
    camera: &RoadCamera,
    boxes: &[[f64; 4]],
    image_size: (u32, u32),
    front_offset_m: f64,
) -> Vec<VehicleRecord> {
    boxes
        .iter()
        .map(|b| {
            if let Some(why) = outside_image(b, image_size.0, image_size.1) {
                return VehicleRecord {
                    bbox: *b,
                    distance_m: None,
                    road_point: None,
                    warning: Some(why),
                };
            }
            match vehicle_distance(camera, *b, front_offset_m) {
                Ok(d) => VehicleRecord {
                    bbox: *b,
                    distance_m: Some(d.distance_m),
                    road_point: Some(d.road_point),
                    warning: None,
                },
                Err(e) => VehicleRecord {
                    bbox: *b,
                    distance_m: None,
                    road_point: None,
                    warning: Some(e.to_string()),
                },
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_rejects_with_the_line() {
        let p = Path::new("boxes.jsonl");
        let ok = "{\"frame\": 0, \"boxes\": [[10, 20, 30, 40]]}\n\n{\"frame\": 3, \"boxes\": []}\n";
        let v = VehicleBoxes::parse(ok.as_bytes(), p).unwrap();
        assert_eq!(v.boxes(0), &[[10.0, 20.0, 30.0, 40.0]]);
        assert!(v.boxes(1).is_empty());
        assert_eq!(v.unknown_frames(3), vec![3]);
        let e = v.check_frames(3).unwrap_err().to_string();
        assert!(e.contains("frame 3 does not exist"), "{e}");
        for (bad, what) in [
            ("{\"frame\": 0, \"boxes\": [[1, 2, 3]]}", "line 1"),
            (
                "{\"frame\": 0, \"boxes\": []}\n{\"frame\": 0, \"boxes\": []}",
                "twice",
            ),
            (
                "{\"frame\": 0, \"boxes\": [[1, 2, -3, 4]]}",
                "positive width",
            ),
            ("{\"frame\": 0, \"box\": []}", "line 1"),
        ] {
            let e = VehicleBoxes::parse(bad.as_bytes(), p)
                .unwrap_err()
                .to_string();
            assert!(e.contains("boxes.jsonl") && e.contains(what), "{e}");
        }
        assert!(outside_image(&[1270.0, 10.0, 20.0, 10.0], 1280, 720).is_some());
        assert!(outside_image(&[0.0, 0.0, 1280.0, 720.0], 1280, 720).is_none());
    }
}

//! The built-in drive: a short synthetic sequence from a known dash camera (1280x720, with lens
//! distortion) on a three-lane road, with everything the whole job measures and its truth:
//! - a curve: straight at first, then bending right to a radius of 700 m;
//! - a slow drift to the right across the dashed line and back, so a departure warning fires
//!   and is released;
//! - a vehicle ahead in the ego lane, closing in, with its pixel box per frame;
//! - the camera's pitch and roll oscillating on its mount, with the IMU log that records it.
//!
//! Frames are rendered one at a time ([`Drive::frames`]), so memory stays bounded. The car
//! moves along the lane (the dashes and the asphalt move under it) and drifts sideways without
//! turning. Lane lines are the markings' centre lines; in the car's frame (x right of the car's
//! centre, y ahead) frame k's lines are exactly `x = κ/2·y² ± w/2 − d`, with κ the lane's
//! curvature and d the car's offset right of the lane centre (see [`DriveTruth`]).

use std::io::Write;
use std::path::Path;
use std::sync::{Arc, OnceLock};

use serde::{Deserialize, Serialize};

use super::imu_csv::{self, ImuSample};
use super::pose::{Pose, RoadCamera};
use super::synth::{self, Marking, PixelCorners, Pole, RenderConfig, Scene, Vehicle};
use crate::camera::{Distortion, Lens};
use crate::departure::{DepartureRecord, Warning, DEFAULT_HALF_WIDTH_M};
use crate::error::{Error, Result};
use crate::frame::Rgba8;

/// What the drive is made of; [`DriveConfig::default`] is the built-in drive.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DriveConfig {
    pub frames: usize,
    pub fps: f64,
    pub width: u32,
    pub height: u32,
    /// Rays per pixel along each axis.
    pub supersample: u32,
    pub noise_sigma: f64,
    /// Forward speed, m/s.
    pub speed_mps: f64,
    pub lane_width_m: f64,
    /// Half the car's width, metres (for the departure distances of the truth).
    pub half_width_m: f64,
    /// The drift: offset `d(t) = base + amplitude · sin²(π t / duration)` right of the lane
    /// centre, metres.
    pub drift_base_m: f64,
    pub drift_amplitude_m: f64,
    /// Curvature ramps (cosine) from 0 at `curve_start_s` to `curve_per_m` at `curve_full_s`.
    pub curve_start_s: f64,
    pub curve_full_s: f64,
    pub curve_per_m: f64,
    /// Vehicle ahead: distance of its rear at t = 0 and its closing speed.
    pub vehicle_distance_m: f64,
    pub vehicle_closing_mps: f64,
    /// Mount oscillation (zero phase at t = 0, so the IMU's first sample is the calibrated
    /// attitude): pitch (tilt) and roll amplitudes in degrees and frequencies in Hz.
    pub pitch_amplitude_deg: f64,
    pub pitch_hz: f64,
    pub roll_amplitude_deg: f64,
    pub roll_hz: f64,
    /// IMU sampling rate, Hz (not a multiple of the frame rate, as with a real IMU).
    pub imu_hz: f64,
}

impl Default for DriveConfig {
    fn default() -> Self {
        Self {
            frames: 75,
            fps: 25.0,
            width: 1280,
            height: 720,
            supersample: 1,
            noise_sigma: 2.0,
            speed_mps: 20.0,
            lane_width_m: 3.6,
            half_width_m: DEFAULT_HALF_WIDTH_M,
            drift_base_m: 0.2,
            drift_amplitude_m: 0.8,
            curve_start_s: 0.8,
            curve_full_s: 1.8,
            curve_per_m: 1.0 / 700.0,
            vehicle_distance_m: 30.0,
            vehicle_closing_mps: 3.0,
            pitch_amplitude_deg: 0.8,
            pitch_hz: 1.5,
            roll_amplitude_deg: 0.5,
            roll_hz: 0.9,
            imu_hz: 90.0,
        }
    }
}

/// The vehicle ahead in one frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VehicleTruthFrame {
    /// Its bounding box (x, y, w, h), recorded pixels, as a detector would give it.
    pub bbox: [f64; 4],
    /// Ground distance from the camera's foot to the middle of its rear's bottom edge, metres
    /// (Xu & Wang eq. 20 before subtracting the bumper offset).
    pub range_m: f64,
}

/// The truth of one frame (all in the car's frame at y = 0, the camera's foot point).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DriveTruth {
    pub index: usize,
    pub t: f64,
    /// The camera's roll, tilt and pan, degrees, as the frame was rendered.
    pub pose_deg: [f64; 3],
    /// The car's centre right of the lane centre, metres.
    pub lateral_offset_m: f64,
    pub lane_width_m: f64,
    /// Car's left side to the left line and right side to the right line, metres.
    pub left_m: f64,
    pub right_m: f64,
    /// The ego lane's lines as metric fits `x = a·y² + b·y + c`.
    pub left_line_m: [f64; 3],
    pub right_line_m: [f64; 3],
    /// Signed curvature, 1/m (positive: bends right), and its radius (None when straight).
    pub curvature_per_m: f64,
    pub curvature_radius_m: Option<f64>,
    /// Which side of the car is over its line (a true line crossing).
    pub crossing: Warning,
    pub vehicle: Option<VehicleTruthFrame>,
}

/// The built-in drive: its camera, IMU log and truth; frames are rendered on demand.
#[derive(Clone, Debug)]
pub struct Drive {
    pub spec: DriveConfig,
    /// The calibrated camera (lens and the mount's rest pose), the IMU's reference attitude.
    pub camera: RoadCamera,
    /// The IMU log (`t,roll,pitch,yaw`, the camera's own angles: an IMU aligned with it).
    pub imu: Vec<ImuSample>,
    pub truth: Vec<DriveTruth>,
    /// The lens's pixel corners, computed at the first render and shared by every frame (and
    /// clone): the camera pitches and rolls, its lens stays.
    corners: Arc<OnceLock<PixelCorners>>,
}

impl Drive {
    /// The drive `run` uses without `--input`.
    pub fn builtin() -> Result<Self> {
        Self::new(DriveConfig::default())
    }

    /// The dash camera of the built-in drive: f = 1000 px (65° across), barrel distortion,
    /// 1.4 m high, tilted 5.5° down, panned 0.8° left, rolled 0.4°.
    pub fn dash_camera(spec: &DriveConfig) -> Result<RoadCamera> {
        let lens = Lens::new(
            [
                [1000.0, 0.0, (spec.width as f64 - 1.0) / 2.0],
                [0.0, 1000.0, (spec.height as f64 - 1.0) / 2.0],
                [0.0, 0.0, 1.0],
            ],
            Distortion {
                k1: -0.28,
                k2: 0.09,
                p1: 0.0,
                p2: 0.0,
                k3: 0.0,
            },
        )?;
        RoadCamera::new(lens, Pose::from_degrees(0.4, 5.5, -0.8, 1.4))
    }

    pub fn new(spec: DriveConfig) -> Result<Self> {
        if spec.frames == 0 {
            return Err(Error::param("drive frames", "must be at least 1"));
        }
        for (name, v) in [
            ("drive fps", spec.fps),
            ("IMU rate", spec.imu_hz),
            ("lane width", spec.lane_width_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::param(name, format!("{v}: must be positive")));
            }
        }
        let ramp_s = spec.curve_full_s - spec.curve_start_s;
        if ramp_s.is_nan() || ramp_s <= 0.0 {
            return Err(Error::param(
                "drive curve",
                "needs curve_full_s > curve_start_s",
            ));
        }
        crate::frame::check_size(spec.width, spec.height)?;
        let camera = Self::dash_camera(&spec)?;
        let mut drive = Self {
            spec,
            camera,
            imu: Vec::new(),
            truth: Vec::with_capacity(spec.frames),
            corners: Arc::default(),
        };
        let last = drive.time(spec.frames - 1);
        let n = (last * spec.imu_hz).ceil() as usize + 1;
        drive.imu = (0..n)
            .map(|k| {
                let t = k as f64 / spec.imu_hz;
                let [roll, pitch, yaw] = drive.pose_at(t).degrees();
                ImuSample {
                    t,
                    roll,
                    pitch,
                    yaw,
                }
            })
            .collect();
        for k in 0..spec.frames {
            let tr = drive.frame_truth(k)?;
            drive.truth.push(tr);
        }
        Ok(drive)
    }

    pub fn frame_count(&self) -> usize {
        self.spec.frames
    }

    /// Frame k's time, seconds.
    pub fn time(&self, k: usize) -> f64 {
        k as f64 / self.spec.fps
    }

    fn duration(&self) -> f64 {
        self.spec.frames as f64 / self.spec.fps
    }

    /// The car's offset right of the lane centre at time t, metres.
    pub fn offset_at(&self, t: f64) -> f64 {
        let s = (std::f64::consts::PI * t / self.duration()).sin();
        self.spec.drift_base_m + self.spec.drift_amplitude_m * s * s
    }

    /// The lane's curvature at time t, 1/m.
    pub fn curvature_at(&self, t: f64) -> f64 {
        let s = &self.spec;
        let u = ((t - s.curve_start_s) / (s.curve_full_s - s.curve_start_s)).clamp(0.0, 1.0);
        s.curve_per_m * 0.5 * (1.0 - (std::f64::consts::PI * u).cos())
    }

    /// The camera's pose at time t: the rest pose plus the mount's oscillation.
    pub fn pose_at(&self, t: f64) -> Pose {
        let s = &self.spec;
        let tau = std::f64::consts::TAU;
        let base = self.camera.pose;
        Pose {
            tilt: base.tilt + s.pitch_amplitude_deg.to_radians() * (tau * s.pitch_hz * t).sin(),
            roll: base.roll + s.roll_amplitude_deg.to_radians() * (tau * s.roll_hz * t).sin(),
            ..base
        }
    }

    /// The camera frame k was rendered with.
    pub fn true_camera(&self, k: usize) -> Result<RoadCamera> {
        RoadCamera::new(self.camera.lens, self.pose_at(self.time(k)))
    }

    /// What is on the road in frame k, in the car's frame.
    pub fn scene(&self, k: usize) -> Scene {
        let t = self.time(k);
        let d = self.offset_at(t);
        let kappa = self.curvature_at(t);
        let travelled = self.spec.speed_mps * t;
        let w = self.spec.lane_width_m;
        let marking = |x: f64, dash: Option<[f64; 2]>| Marking {
            x: x - d,
            width: 0.15,
            dash,
        };
        // Poles every 16 m on the left verge, fixed to the road.
        let phase = travelled.rem_euclid(16.0);
        let poles = (1..=8)
            .map(|j| {
                let y = 16.0 * j as f64 - phase;
                Pole {
                    x: -0.5 * w - 3.0 - d + 0.5 * kappa * y * y,
                    y,
                    radius: 0.08,
                    height: 5.0,
                }
            })
            .collect();
        let distance = self.spec.vehicle_distance_m - self.spec.vehicle_closing_mps * t;
        let vehicle = (distance > 1.0).then(|| Vehicle {
            x: -d + 0.5 * kappa * distance * distance,
            distance,
            width: 1.8,
            height: 1.5,
            length: 4.5,
            color: [150, 30, 35],
        });
        Scene {
            markings: vec![
                marking(-0.5 * w, None),
                marking(0.5 * w, Some([3.0, 6.0])),
                marking(1.5 * w, None),
            ],
            poles,
            vehicle,
            curvature: kappa,
            texture_seed: 11,
            travelled,
        }
    }

    fn frame_truth(&self, k: usize) -> Result<DriveTruth> {
        let t = self.time(k);
        let d = self.offset_at(t);
        let kappa = self.curvature_at(t);
        let w = self.spec.lane_width_m;
        let hw = self.spec.half_width_m;
        let (xl, xr) = (-0.5 * w - d, 0.5 * w - d);
        let (left_m, right_m) = (-hw - xl, xr - hw);
        let crossing = if left_m <= 0.0 {
            Warning::Left
        } else if right_m <= 0.0 {
            Warning::Right
        } else {
            Warning::None
        };
        let cam = self.true_camera(k)?;
        let scene = self.scene(k);
        let vehicle = match &scene.vehicle {
            None => None,
            Some(_) => synth::truth(&cam, &scene, self.spec.width, self.spec.height)?
                .vehicle
                .map(|v| VehicleTruthFrame {
                    bbox: v.bbox,
                    range_m: v.range_m,
                }),
        };
        Ok(DriveTruth {
            index: k,
            t,
            pose_deg: cam.pose.degrees(),
            lateral_offset_m: d,
            lane_width_m: w,
            left_m,
            right_m,
            left_line_m: [0.5 * kappa, 0.0, xl],
            right_line_m: [0.5 * kappa, 0.0, xr],
            curvature_per_m: kappa,
            curvature_radius_m: (kappa.abs() > 1e-9).then(|| 1.0 / kappa.abs()),
            crossing,
            vehicle,
        })
    }

    fn render_params(&self, k: usize) -> RenderConfig {
        RenderConfig {
            supersample: self.spec.supersample,
            noise_sigma: self.spec.noise_sigma,
            noise_seed: 1000 + k as u64,
            ..RenderConfig::new(self.spec.width, self.spec.height)
        }
    }

    /// Renders frame k as the camera records it.
    pub fn render_frame(&self, k: usize) -> Result<Rgba8> {
        if k >= self.spec.frames {
            return Err(Error::param(
                "drive frame",
                format!("{k} is past the last frame {}", self.spec.frames - 1),
            ));
        }
        let cam = self.true_camera(k)?;
        let params = self.render_params(k);
        let corners = match self.corners.get() {
            Some(c) => c,
            None => {
                let c = PixelCorners::new(&cam.lens, params.width, params.height)?;
                self.corners.get_or_init(|| c)
            }
        };
        if !corners.fits(&cam.lens, params.width, params.height) {
            // `camera` (a public field) was given another lens after the first render.
            return synth::render(&cam, &self.scene(k), &params);
        }
        synth::render_with_corners(&cam, &self.scene(k), &params, corners)
    }

    /// Every frame with its time, rendered one at a time.
    pub fn frames(&self) -> impl Iterator<Item = Result<(f64, Rgba8)>> + '_ {
        (0..self.spec.frames).map(move |k| self.render_frame(k).map(|img| (self.time(k), img)))
    }

    /// The vehicle boxes of every frame, as a `--vehicles` file holds them.
    pub fn vehicle_boxes(&self) -> Vec<(u64, Vec<[f64; 4]>)> {
        self.truth
            .iter()
            .map(|tr| (tr.index as u64, tr.vehicle.iter().map(|v| v.bbox).collect()))
            .collect()
    }

    /// Writes the IMU log as `imu.csv` (`t,roll,pitch,yaw`).
    pub fn write_imu_csv(&self, path: &Path) -> Result<()> {
        imu_csv::write(path, &self.imu)
    }

    /// Writes the vehicle boxes as JSON Lines (`{"frame": N, "boxes": [[x, y, w, h]]}`).
    pub fn write_vehicles_jsonl(&self, path: &Path) -> Result<()> {
        let mut out = String::new();
        for (frame, boxes) in self.vehicle_boxes() {
            let line = serde_json::json!({ "frame": frame, "boxes": boxes });
            out.push_str(&line.to_string());
            out.push('\n');
        }
        let mut f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        f.write_all(out.as_bytes()).map_err(|e| Error::io(path, e))
    }
}

/// The bounds for the built-in drive: offset and departure distances within 5 cm,
/// curvature radius within 10 % where the true radius is under 2 km, warnings within 2 frames.
pub const OFFSET_TOLERANCE_M: f64 = 0.05;
pub const CURVATURE_TOLERANCE: f64 = 0.10;
pub const CURVED_BELOW_M: f64 = 2000.0;
pub const WARNING_TOLERANCE_FRAMES: usize = 2;

/// A run's errors against the drive's truth (frames without a measure count as failures).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DriveScore {
    /// Frames scored (those the run covered), of the drive's.
    pub frames: usize,
    #[serde(default)]
    pub frames_in_drive: usize,
    /// Frames with a lateral offset measured.
    pub frames_measured: usize,
    pub max_offset_error_m: f64,
    pub mean_offset_error_m: f64,
    /// Largest error of `left_m` or `right_m`.
    pub max_departure_error_m: f64,
    /// Frames whose true radius is under 2 km, and the largest relative radius error there
    /// (a frame without a radius fails the score).
    pub frames_curved: usize,
    pub max_curvature_error: f64,
    /// True line crossings as `[first, end)` frame ranges, and the warnings shown.
    pub true_crossings: Vec<[usize; 2]>,
    pub warnings: Vec<[usize; 2]>,
    /// Frames whose warning differs from the truth by more than 2 frames from a crossing's
    /// start or end (a missed or a false warning).
    pub warning_errors: usize,
    /// Everything within the bounds.
    pub pass: bool,
}

/// `[first, end)` ranges of the frames where `on` holds.
fn ranges(on: impl Iterator<Item = bool>) -> Vec<[usize; 2]> {
    let mut out = Vec::new();
    let mut start = None;
    let mut n = 0;
    for (k, f) in on.enumerate() {
        n = k + 1;
        match (f, start) {
            (true, None) => start = Some(k),
            (false, Some(s)) => {
                out.push([s, k]);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push([s, n]);
    }
    out
}

impl Drive {
    /// Scores per-frame departure records (index k for frame k; `None` for a failed frame)
    /// against the truth.
    pub fn score(&self, records: &[Option<DepartureRecord>]) -> DriveScore {
        let all: Vec<usize> = (0..self.truth.len()).collect();
        self.score_frames(records, &all)
    }

    /// The same on the frames a run covered (`--start`, `--every`, `--frames`), ascending:
    /// frames it skipped are not counted missing, and the true crossings are clipped to the
    /// covered span.
    pub fn score_frames(
        &self,
        records: &[Option<DepartureRecord>],
        frames: &[usize],
    ) -> DriveScore {
        let n = self.truth.len();
        let frames: Vec<usize> = frames.iter().copied().filter(|&k| k < n).collect();
        let get = |k: usize| records.get(k).and_then(|r| r.as_ref());
        let (mut measured, mut sum, mut max_off, mut max_dep) = (0, 0.0, 0.0f64, 0.0f64);
        let (mut curved, mut max_curv, mut missing_measure) = (0, 0.0f64, false);
        for &k in &frames {
            let tr = &self.truth[k];
            let rec = get(k);
            match rec.and_then(|r| r.lateral_offset_m) {
                Some(off) => {
                    measured += 1;
                    let e = (off - tr.lateral_offset_m).abs();
                    sum += e;
                    max_off = max_off.max(e);
                }
                None => missing_measure = true,
            }
            for (got, want) in [
                (rec.and_then(|r| r.left_m), tr.left_m),
                (rec.and_then(|r| r.right_m), tr.right_m),
            ] {
                match got {
                    Some(g) => max_dep = max_dep.max((g - want).abs()),
                    None => missing_measure = true,
                }
            }
            if let Some(r) = tr.curvature_radius_m.filter(|r| *r < CURVED_BELOW_M) {
                curved += 1;
                match rec.and_then(|x| x.curvature_radius_m) {
                    Some(g) => max_curv = max_curv.max((g - r).abs() / r),
                    None => missing_measure = true,
                }
            }
        }
        let crossings = ranges(self.truth.iter().map(|t| t.crossing != Warning::None));
        let warnings = ranges((0..n).map(|k| get(k).is_some_and(|r| r.warning != Warning::None)));
        // A frame's warning is an error when it disagrees with the truth (side included) and no
        // true crossing starts or ends within the tolerance of it.
        let edges: Vec<usize> = crossings.iter().flat_map(|r| [r[0], r[1]]).collect();
        let span = frames.first().map_or(0, |&f| f)..frames.last().map_or(0, |&l| l + 1);
        let true_crossings = crossings
            .iter()
            .map(|r| [r[0].max(span.start), r[1].min(span.end)])
            .filter(|r| r[0] < r[1])
            .collect();
        let warning_errors = frames
            .iter()
            .copied()
            .filter(|&k| {
                let shown = get(k).map_or(Warning::None, |r| r.warning);
                shown != self.truth[k].crossing
                    && !edges
                        .iter()
                        .any(|&e| e.abs_diff(k) <= WARNING_TOLERANCE_FRAMES)
            })
            .count();
        let pass = !missing_measure
            && max_off <= OFFSET_TOLERANCE_M
            && max_dep <= OFFSET_TOLERANCE_M
            && max_curv <= CURVATURE_TOLERANCE
            && warning_errors == 0;
        DriveScore {
            frames: frames.len(),
            frames_in_drive: n,
            frames_measured: measured,
            max_offset_error_m: max_off,
            mean_offset_error_m: if measured > 0 {
                sum / measured as f64
            } else {
                0.0
            },
            max_departure_error_m: max_dep,
            frames_curved: curved,
            max_curvature_error: max_curv,
            true_crossings,
            warnings,
            warning_errors,
            pass,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small_drive() -> Drive {
        Drive::new(DriveConfig {
            frames: 3,
            width: 320,
            height: 180,
            supersample: 1,
            ..DriveConfig::default()
        })
        .unwrap()
    }

    #[test]
    fn frames_from_the_shared_pixel_corners_equal_a_fresh_render() {
        let drive = small_drive();
        for k in [2, 0, 1] {
            let fresh = synth::render(
                &drive.true_camera(k).unwrap(),
                &drive.scene(k),
                &drive.render_params(k),
            )
            .unwrap();
            assert!(drive.render_frame(k).unwrap() == fresh, "frame {k}");
        }
        // A lens given after the first render is rendered with its own corners.
        let mut other = drive.clone();
        other.camera.lens.dist.k1 -= 0.05;
        let cam = other.true_camera(1).unwrap();
        let fresh = synth::render(&cam, &other.scene(1), &other.render_params(1)).unwrap();
        let frame = other.render_frame(1).unwrap();
        assert!(frame == fresh);
        assert!(frame != drive.render_frame(1).unwrap());
    }
}

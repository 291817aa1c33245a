//! The per-drive lane job on top of [`super::FramePipeline`]: for each frame, the homography
//! (from the IMU's attitude at the frame's time when there is one), then, in order as the
//! pipeline returns outputs, the lane fit, the departure measures and the vehicles ahead, as
//! one [`FrameRecord`]. `run` and the batch command both drive it; the CLI only writes files.

use std::collections::VecDeque;
use std::io::BufReader;

use serde::Serialize;

use super::FrameOutput;
use crate::departure::{DepartureOptions, DepartureRecord, DepartureTracker, LaneLines, Warning};
use crate::error::{Error, Result};
use crate::imu::{ImuCorrection, ImuTimeline};
use crate::lanes::{
    drop_occluded, BevGeometry, LaneFinder, LaneFinderConfig, LaneFrame, LaneLine,
    OCCLUSION_MARGIN_PX,
};
use crate::scene::pose::{to_rows, RoadCamera, RoadRect};
use crate::stages::warp::{invert_homography, WarpConfig};
use crate::vehicles::{VehicleBoxes, VehicleRecord};

/// An IMU timeline read from a file.
pub type ImuFile = ImuTimeline<BufReader<std::fs::File>>;

/// What the job needs besides the pipeline's own configuration.
#[derive(Debug)]
pub struct LaneJobConfig {
    pub finder: LaneFinderConfig,
    pub geometry: BevGeometry,
    pub departure: DepartureOptions,
    /// The calibrated road camera and the road rectangle of a metric view (needed for the IMU
    /// correction and the vehicle distances); `None` with a plain homography.
    pub camera: Option<(RoadCamera, RoadRect)>,
    /// The frame's warp before any IMU correction.
    pub warp: WarpConfig,
    /// The source frame size (vehicle boxes are checked against it).
    pub frame_size: (u32, u32),
    /// From the camera to the car's front bumper, metres (vehicle distances).
    pub front_offset_m: f64,
}

/// Roll, tilt and pan of the frame's camera, degrees.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct PoseRecord {
    pub roll: f64,
    pub tilt: f64,
    pub pan: f64,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct LinesRecord {
    pub left: Option<LaneLine>,
    pub right: Option<LaneLine>,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct DepartureSummary {
    pub left_m: Option<f64>,
    pub right_m: Option<f64>,
    pub time_to_crossing_s: Option<f64>,
    pub warning: Warning,
}

/// One line of `--results`.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct FrameRecord {
    pub index: u64,
    /// The frame's file, or `video.mp4#N`.
    pub name: String,
    /// Seconds (video timestamp, `--fps`, a timestamps file, or the built-in drive's clock).
    pub t: Option<f64>,
    pub pose: Option<PoseRecord>,
    /// Undistorted source pixel to bird's-eye pixel, row-major, for this frame.
    pub homography: [[f64; 3]; 3],
    pub lanes: LinesRecord,
    pub lane_width_m: Option<f64>,
    pub curvature_radius_m: Option<f64>,
    pub lateral_offset_m: Option<f64>,
    pub departure: DepartureSummary,
    pub vehicles: Vec<VehicleRecord>,
    /// Sanity checks that failed, and whether the windows were searched afresh.
    pub search: crate::lanes::SearchMode,
    pub sanity_failed: Vec<crate::lanes::SanityCheck>,
    pub feature_points: u32,
    pub edge_count: u32,
    /// IMU gaps, frames outside its span, vehicles outside the image, ...
    pub warnings: Vec<String>,
    pub error: Option<String>,
    /// Stage times (`--timings` only: times differ between runs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timings_ms: Option<super::drive::StageTimes>,
}

/// What is known of a frame when it is submitted, kept until its output comes back.
#[derive(Debug)]
struct Pending {
    index: u64,
    name: String,
    t: Option<f64>,
    camera: Option<RoadCamera>,
    homography: [[f64; 3]; 3],
    warnings: Vec<String>,
}

#[derive(Debug)]
pub struct LaneJob {
    config: LaneJobConfig,
    finder: LaneFinder,
    tracker: DepartureTracker,
    imu: Option<(ImuFile, ImuCorrection)>,
    vehicles: Option<VehicleBoxes>,
    pending: VecDeque<Pending>,
}

impl LaneJob {
    pub fn new(
        config: LaneJobConfig,
        imu: Option<ImuFile>,
        vehicles: Option<VehicleBoxes>,
    ) -> Result<Self> {
        let imu = match imu {
            None => None,
            Some(timeline) => {
                let Some((camera, _)) = &config.camera else {
                    return Err(Error::param(
                        "imu",
                        "the IMU correction needs a camera file with a pose (roll_deg, tilt_deg, pan_deg, height_m)",
                    ));
                };
                Some((timeline, ImuCorrection::new(*camera)))
            }
        };
        if vehicles.is_some() && config.camera.is_none() {
            return Err(Error::param(
                "vehicles",
                "distances to vehicles need a camera file with a pose",
            ));
        }
        Ok(Self {
            finder: LaneFinder::new(config.finder, config.geometry)?,
            tracker: DepartureTracker::new(config.departure)?,
            config,
            imu,
            vehicles,
            pending: VecDeque::new(),
        })
    }

    /// Before frame `index` is submitted: its warp (IMU-corrected at time `t` when there is
    /// an IMU) and what the record will need.
    pub fn prepare(&mut self, index: u64, name: &str, t: Option<f64>) -> Result<WarpConfig> {
        let mut warp = self.config.warp.clone();
        let mut warnings = Vec::new();
        let mut camera = self.config.camera.map(|(c, _)| c);
        if let (Some((timeline, correction)), Some((_, rect))) =
            (self.imu.as_mut(), self.config.camera.as_ref())
        {
            let t = t.ok_or_else(|| {
                Error::param(
                    "imu",
                    "frames need timestamps (a video's, --fps or --timestamps)",
                )
            })?;
            let attitude = timeline.attitude_at(t)?;
            warnings.extend(attitude.warnings);
            let view = correction.view(&attitude.delta, *rect, warp.out_width, warp.out_height)?;
            warp.homography = to_rows(&view.homography);
            camera = Some(view.camera);
        }
        self.pending.push_back(Pending {
            index,
            name: name.to_string(),
            t,
            camera,
            homography: warp.homography,
            warnings,
        });
        Ok(warp)
    }

    /// A frame that was prepared but failed in the pipeline: its record is dropped.
    pub fn forget(&mut self, index: u64) {
        self.pending.retain(|p| p.index != index);
    }

    /// The record of a frame's output (outputs come back in submission order), with the lane
    /// fit for overlays.
    pub fn record(&mut self, out: &FrameOutput) -> Result<(FrameRecord, LaneFrame)> {
        while self.pending.front().is_some_and(|p| p.index != out.index) {
            self.pending.pop_front();
        }
        let meta = self.pending.pop_front().ok_or_else(|| {
            Error::param(
                "frame",
                format!("output of frame {} was never prepared", out.index),
            )
        })?;
        let lanes = if out.lane_point_count as usize > crate::lanes::MAX_FEATURE_POINTS {
            self.finder.overflowed(out.lane_point_count as usize)
        } else {
            let boxes = self
                .vehicles
                .as_ref()
                .map_or(&[][..], |v| v.boxes(out.index));
            if boxes.is_empty() {
                self.finder.process(&out.lane_points)?
            } else {
                let mut points = out.lane_points.clone();
                let bev_to_source = invert_homography(&meta.homography, "homography")?;
                drop_occluded(
                    &mut points,
                    boxes,
                    &bev_to_source,
                    self.config.warp.lens.as_ref(),
                    OCCLUSION_MARGIN_PX,
                );
                self.finder.process(&points)?
            }
        };
        let t = meta.t.unwrap_or(out.index as f64);
        let departure: DepartureRecord = self.tracker.update(
            t,
            LaneLines {
                left: lanes.left.as_ref().map(|l| l.fit_m),
                right: lanes.right.as_ref().map(|l| l.fit_m),
            },
        )?;
        let mut warnings = meta.warnings;
        let vehicles = match (&self.vehicles, &meta.camera) {
            (Some(v), Some(camera)) => {
                let records = crate::vehicles::measure(
                    camera,
                    v.boxes(out.index),
                    self.config.frame_size,
                    self.config.front_offset_m,
                );
                warnings.extend(records.iter().filter_map(|r| r.warning.clone()));
                records
            }
            _ => Vec::new(),
        };
        if let Some(n) = lanes.overflow {
            warnings.push(format!(
                "{n} lane-feature pixels exceed {}: not fitted",
                crate::lanes::MAX_FEATURE_POINTS
            ));
        }
        let record = FrameRecord {
            index: out.index,
            name: meta.name,
            t: meta.t,
            pose: meta.camera.map(|c| {
                let [roll, tilt, pan] = c.pose.degrees();
                PoseRecord { roll, tilt, pan }
            }),
            homography: meta.homography,
            lanes: LinesRecord {
                left: lanes.left.clone(),
                right: lanes.right.clone(),
            },
            lane_width_m: departure.lane_width_m,
            curvature_radius_m: departure.curvature_radius_m,
            lateral_offset_m: departure.lateral_offset_m,
            departure: DepartureSummary {
                left_m: departure.left_m,
                right_m: departure.right_m,
                time_to_crossing_s: departure.time_to_crossing_s,
                warning: departure.warning,
            },
            vehicles,
            search: lanes.search,
            sanity_failed: lanes.sanity.failed.clone(),
            feature_points: out.lane_point_count,
            edge_count: out.edge_count,
            warnings,
            error: None,
            timings_ms: None,
        };
        Ok((record, lanes))
    }

    pub fn geometry(&self) -> &BevGeometry {
        &self.config.geometry
    }
}

/// The record of a frame that could not be read or processed.
pub fn failed_record(index: u64, name: &str, error: &Error) -> serde_json::Value {
    serde_json::json!({ "index": index, "name": name, "error": error.to_string() })
}

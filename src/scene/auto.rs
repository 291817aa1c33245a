//! Automatic calibration (the paper's future work): detect segments in the front view, sort
//! them into lane-like and near-vertical lines, find both vanishing points by RANSAC and
//! calibrate with no manual marking; over a sequence, pool the lines for a refined estimate and
//! report the per-frame spread.
//!
//! The segment detector is a parameter ([`SegmentSource`]): the edge and Hough stages of the
//! crate, or anything else that returns `[x1, y1, x2, y2]` segments in undistorted pixels.

use serde::{Deserialize, Serialize};

use super::pose::Pose;
use super::vanishing::{RansacConfig, Segment};
use super::vp_calibration::{
    self, Calibration, CalibrationStats, Estimator, HeightEstimate, LineSet, Provenance,
    RollChoice, Source,
};
use super::SceneError;
use crate::error::Result;
use crate::frame::Gray8;

/// Finds line segments in a gray frame.
pub trait SegmentSource {
    fn segments(&self, frame: &Gray8) -> Result<Vec<Segment>>;
}

impl<F: Fn(&Gray8) -> Result<Vec<Segment>>> SegmentSource for F {
    fn segments(&self, frame: &Gray8) -> Result<Vec<Segment>> {
        self(frame)
    }
}

#[derive(Clone, Copy, Debug)]
pub struct AutoConfig {
    /// Segments shorter than this (pixels) are ignored.
    pub min_length: f64,
    /// Near-vertical: within this angle of the image vertical (allows for roll).
    pub vertical_max_deg: f64,
    /// Lane-like: at least this far from the image horizontal ...
    pub lane_min_deg: f64,
    /// ... and from the image vertical.
    pub lane_from_vertical_min_deg: f64,
    /// Lane-like segments must have their midpoint below this fraction of the image height
    /// (the road is in the lower part of a front view).
    pub lane_below_fraction: f64,
    pub ransac: RansacConfig,
}

impl Default for AutoConfig {
    fn default() -> Self {
        Self {
            min_length: 25.0,
            vertical_max_deg: 8.0,
            lane_min_deg: 12.0,
            lane_from_vertical_min_deg: 12.0,
            lane_below_fraction: 0.35,
            ransac: RansacConfig {
                max_angle: 0.6f64.to_radians(),
                iterations: 2000,
                min_inliers: 3,
                seed: 1,
                weight_by_length: true,
            },
        }
    }
}

/// Sorts segments into lane-like and near-vertical ones.
pub fn classify(segs: &[Segment], image_size: [u32; 2], p: &AutoConfig) -> LineSet {
    let mut out = LineSet {
        image_size,
        ..Default::default()
    };
    let h = image_size[1] as f64;
    for s in segs {
        if !s.iter().all(|v| v.is_finite()) {
            continue;
        }
        let (dx, dy) = (s[2] - s[0], s[3] - s[1]);
        let len = dx.hypot(dy);
        if len < p.min_length {
            continue;
        }
        // Angle from the image horizontal, 0..90 degrees.
        let a = dy.abs().atan2(dx.abs()).to_degrees();
        if 90.0 - a <= p.vertical_max_deg {
            out.vertical.push(*s);
        } else if a >= p.lane_min_deg
            && 90.0 - a >= p.lane_from_vertical_min_deg
            && 0.5 * (s[1] + s[3]) >= p.lane_below_fraction * h
        {
            out.road.push(*s);
        }
    }
    out
}

/// One frame's automatic result.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AutoFrame {
    pub calibration: Calibration,
    pub lines: LineSet,
    pub road_inliers: usize,
    pub vertical_inliers: usize,
}

/// Calibrates one frame with no manual marking.
pub fn calibrate_frame(
    frame: &Gray8,
    source: &dyn SegmentSource,
    principal_point: Option<(f64, f64)>,
    height: f64,
    known_focal: Option<f64>,
    p: &AutoConfig,
) -> Result<AutoFrame> {
    let segs = source.segments(frame)?;
    calibrate_segments(
        &segs,
        [frame.width, frame.height],
        principal_point,
        height,
        known_focal,
        p,
    )
}

/// Calibrates from already detected segments.
pub fn calibrate_segments(
    segs: &[Segment],
    image_size: [u32; 2],
    principal_point: Option<(f64, f64)>,
    height: f64,
    known_focal: Option<f64>,
    p: &AutoConfig,
) -> Result<AutoFrame> {
    let lines = classify(segs, image_size, p);
    let est = Estimator::Ransac(p.ransac);
    let rv = vp_calibration::vanishing_point(&lines.road, &est, "lane-like")?;
    let pp = principal_point.unwrap_or((
        (image_size[0] as f64 - 1.0) / 2.0,
        (image_size[1] as f64 - 1.0) / 2.0,
    ));
    let vertical_vp = vp_calibration::vanishing_point(&lines.vertical, &est, "near-vertical");
    let vv =
        vp_calibration::vertical_point(&lines.vertical, &est, "near-vertical", pp, known_focal)?;
    let calibration = vp_calibration::calibrate((rv.u, rv.v), vv, pp, height, known_focal)?;
    // Detected lines can meet anywhere: refuse a focal length no road camera has (a horizontal
    // field of view outside about 6 to 150 degrees).
    let w = image_size[0].max(image_size[1]) as f64;
    if calibration.focal < 0.13 * w || calibration.focal > 10.0 * w {
        return Err(SceneError::param(
            "focal length",
            format!(
                "{:.1} px from {} lane-like and {} near-vertical lines is implausible for a {}x{} image (field of view outside 6..150 degrees): too few real vertical edges?",
                calibration.focal,
                rv.inliers.len(),
                vertical_vp.as_ref().map_or(lines.vertical.len(), |v| v.inliers.len()),
                image_size[0],
                image_size[1]
            ),
        )
        .into());
    }
    // Keep only the inlier lines, so a caller can pool them over frames.
    let inl = LineSet {
        image_size,
        road: rv.inliers.iter().map(|&i| lines.road[i]).collect(),
        vertical: match &vertical_vp {
            Ok(v) => v.inliers.iter().map(|&i| lines.vertical[i]).collect(),
            Err(_) => lines.vertical.clone(),
        },
    };
    Ok(AutoFrame {
        calibration,
        road_inliers: inl.road.len(),
        vertical_inliers: inl.vertical.len(),
        lines: inl,
    })
}

/// A sequence's automatic result: the pooled estimate, and the per-frame spread.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AutoSequence {
    /// From the inlier lines of every frame together (the refined estimate).
    pub pooled: Calibration,
    /// Mean and standard deviation of the frames that calibrated.
    pub stats: CalibrationStats,
    /// Frames that failed, with the reason.
    pub failed: Vec<(usize, String)>,
    /// Inlier lines pooled.
    pub road_lines: usize,
    pub vertical_lines: usize,
    /// Each calibrated frame's inlier lines (for the height from the lane width).
    pub frame_lines: Vec<LineSet>,
}

/// Calibrates each frame's segments, then pools the inlier lines of all frames.
pub fn calibrate_sequence(
    frames: &[(Vec<Segment>, [u32; 2])],
    principal_point: Option<(f64, f64)>,
    height: f64,
    known_focal: Option<f64>,
    p: &AutoConfig,
) -> Result<AutoSequence> {
    if frames.is_empty() {
        return Err(SceneError::NoFrames.into());
    }
    let mut ok = Vec::new();
    let mut failed = Vec::new();
    for (k, (segs, size)) in frames.iter().enumerate() {
        match calibrate_segments(segs, *size, principal_point, height, known_focal, p) {
            Ok(r) => ok.push(r),
            Err(e) => failed.push((k, e.to_string())),
        }
    }
    if ok.is_empty() {
        let why = failed.first().map(|f| f.1.clone()).unwrap_or_default();
        return Err(
            SceneError::param("frames", format!("no frame calibrated (first: {why})")).into(),
        );
    }
    let sets: Vec<LineSet> = ok.iter().map(|r| r.lines.clone()).collect();
    // The pooled inliers already agree; least squares on all of them.
    let pooled = vp_calibration::calibrate_pooled(
        &sets,
        principal_point,
        height,
        known_focal,
        &Estimator::LeastSquares,
    )?;
    let stats = vp_calibration::statistics(&ok.iter().map(|r| r.calibration).collect::<Vec<_>>())?;
    Ok(AutoSequence {
        pooled,
        stats,
        failed,
        road_lines: sets.iter().map(|s| s.road.len()).sum(),
        vertical_lines: sets.iter().map(|s| s.vertical.len()).sum(),
        frame_lines: sets,
    })
}

// ---------------------------------------------------------------------------------------------
// Road-only: the focal length known, one road vanishing point per frame, pooled over a drive

/// Whether a frame's lane markings are straight: the road vanishing point of their near parts
/// against that of their far parts (a curve bends the far parts aside).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", tag = "kind")]
pub enum Straightness {
    /// Near and far vanishing points within the tolerance (angle between their rays, degrees).
    Straight {
        bend_deg: f64,
    },
    Curved {
        bend_deg: f64,
    },
    /// Too few near or far segments to tell.
    Unknown {
        reason: String,
    },
}

/// Settings of the per-frame road estimate.
#[derive(Clone, Copy, Debug)]
pub struct RoadFrameConfig {
    pub auto: AutoConfig,
    /// Straight when the near and far vanishing points' rays differ by at most this (degrees).
    pub straight_tol_deg: f64,
    /// The far part of the road is the top `far_fraction` of the rows between the vanishing
    /// point and the image bottom.
    pub far_fraction: f64,
    /// Segments whose lines cross the vanishing point's row further than this angle from it
    /// (degrees, seen from the camera) are not markings of this road.
    pub straight_window_deg: f64,
    /// Lane-like segments within this angle of the vanishing point count as lane markings.
    pub marking_max_deg: f64,
}

impl Default for RoadFrameConfig {
    fn default() -> Self {
        Self {
            auto: AutoConfig::default(),
            straight_tol_deg: 0.5,
            far_fraction: 0.2,
            straight_window_deg: 5.0,
            marking_max_deg: 2.0,
        }
    }
}

/// One frame's road estimate: the vanishing point of its lane-like lines and the camera's tilt
/// and pan that follow from it for a known focal length and roll.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RoadFrame {
    /// Undistorted pixels.
    pub road_vp: [f64; 2],
    /// Radians, for the roll given.
    pub tilt: f64,
    pub pan: f64,
    pub straightness: Straightness,
    /// The road point's inlier lines, and the near-vertical lines that agree on a vertical
    /// point (all candidates when they are parallel or too few to test).
    pub lines: LineSet,
    /// Every lane-like segment pointing at the vanishing point within `marking_max_deg`
    /// (short dashes too): the lane markings, for the lane width and spacing.
    pub marking_lines: Vec<Segment>,
}

/// The per-frame road vanishing point and pitch (tilt) without an IMU: lane-like segments
/// (undistorted pixels, e.g. from [`detect_segments`]) are sorted as in [`classify`], their
/// vanishing point found by RANSAC, and tilt and pan follow for the camera's focal length
/// (pixels), principal point and roll (radians). The lane pipeline can correct its pitch per
/// frame from `tilt`, trusting frames whose `straightness` is `Straight`.
pub fn road_frame(
    segs: &[Segment],
    image_size: [u32; 2],
    focal: f64,
    principal_point: (f64, f64),
    roll: f64,
    p: &RoadFrameConfig,
) -> Result<RoadFrame> {
    let lines = classify(segs, image_size, &p.auto);
    let est = Estimator::Ransac(p.auto.ransac);
    let rv = vp_calibration::vanishing_point(&lines.road, &est, "lane-like")?;
    let pose = vp_calibration::pose_from_road_vp((rv.u, rv.v), principal_point, focal, roll, 1.0)?;
    let straightness = straightness(
        &lines.road,
        (rv.u, rv.v),
        image_size[1],
        focal,
        principal_point,
        p,
    );
    let vertical = match vp_calibration::vanishing_point(&lines.vertical, &est, "near-vertical") {
        Ok(v) => v.inliers.iter().map(|&i| lines.vertical[i]).collect(),
        Err(crate::Error::Scene(SceneError::ParallelLines { .. }))
        | Err(crate::Error::Scene(SceneError::TooFewLines { .. })) => lines.vertical.clone(),
        Err(_) => Vec::new(),
    };
    let h = nalgebra::Vector3::new(rv.u, rv.v, 1.0);
    let max_angle = p.marking_max_deg.to_radians();
    let marking_lines = lines
        .road
        .iter()
        .filter(|s| super::vanishing::angle_to(s, &h) <= max_angle)
        .copied()
        .collect();
    Ok(RoadFrame {
        marking_lines,
        road_vp: [rv.u, rv.v],
        tilt: pose.tilt,
        pan: pose.pan,
        straightness,
        lines: LineSet {
            image_size,
            road: rv.inliers.iter().map(|&i| lines.road[i]).collect(),
            vertical,
        },
    })
}

/// [`road_frame`] on a gray frame, detecting the segments with the crate's detector (the lens
/// undistorts them; its focal length and principal point are the camera's).
pub fn road_frame_of_image(
    frame: &Gray8,
    lens: &crate::camera::Lens,
    roll: f64,
    p: &RoadFrameConfig,
) -> Result<RoadFrame> {
    let segs = detect_segments(frame, Some(lens))?;
    road_frame(
        &segs,
        [frame.width, frame.height],
        0.5 * (lens.fx() + lens.fy()),
        (lens.cx(), lens.cy()),
        roll,
        p,
    )
}

/// The part of a segment between rows `v0` and `v1` (None when under 12 px).
fn clip_rows(s: &Segment, v0: f64, v1: f64) -> Option<Segment> {
    let (mut a, mut b) = ((s[0], s[1]), (s[2], s[3]));
    if a.1 > b.1 {
        std::mem::swap(&mut a, &mut b);
    }
    if b.1 <= v0 || a.1 >= v1 || b.1 - a.1 < 1e-9 {
        return None;
    }
    let at = |v: f64| (a.0 + (b.0 - a.0) * (v - a.1) / (b.1 - a.1), v);
    let p = if a.1 < v0 { at(v0) } else { a };
    let q = if b.1 > v1 { at(v1) } else { b };
    ((q.0 - p.0).hypot(q.1 - p.1) >= 12.0).then_some([p.0, p.1, q.0, q.1])
}

fn straightness(
    road: &[Segment],
    vp: (f64, f64),
    image_height: u32,
    focal: f64,
    _pp: (f64, f64),
    p: &RoadFrameConfig,
) -> Straightness {
    // Each lane-like segment's line crosses the vanishing point's row at some column; on a
    // straight road every marking's pieces cross at the point itself, on a curve the far pieces
    // cross aside (towards the bend). Compare the far pieces' crossing with the near ones'.
    let bottom = image_height as f64;
    let split = vp.1 + p.far_fraction * (bottom - vp.1);
    let window = focal * p.straight_window_deg.to_radians().tan();
    let (mut far, mut near) = ((0.0, 0.0), (0.0, 0.0));
    let (mut n_far, mut n_near) = (0, 0);
    // A long segment spanning both parts counts in each with its piece there.
    let pieces = road.iter().flat_map(|s| {
        [clip_rows(s, vp.1, split), clip_rows(s, split, bottom)]
            .into_iter()
            .flatten()
    });
    for s in pieces {
        let (dx, dy) = (s[2] - s[0], s[3] - s[1]);
        if dy.abs() < 1e-9 {
            continue;
        }
        let (mx, my) = (0.5 * (s[0] + s[2]), 0.5 * (s[1] + s[3]));
        if my <= vp.1 {
            continue;
        }
        let crossing = mx + dx / dy * (vp.1 - my);
        let off = crossing - vp.0;
        if !off.is_finite() || off.abs() > window {
            continue;
        }
        // The crossing's error grows as the segment flattens and shortens.
        let len2 = dx * dx + dy * dy;
        let w = len2 * (dy * dy / len2);
        let acc = if my < split {
            n_far += 1;
            &mut far
        } else {
            n_near += 1;
            &mut near
        };
        acc.0 += w * off;
        acc.1 += w;
    }
    if n_far == 0 || n_near == 0 {
        return Straightness::Unknown {
            reason: format!(
                "{n_far} far and {n_near} near lane-like segments point near the vanishing point"
            ),
        };
    }
    let shift = far.0 / far.1 - near.0 / near.1;
    let bend_deg = (shift / focal).atan().abs().to_degrees();
    if bend_deg <= p.straight_tol_deg {
        Straightness::Straight { bend_deg }
    } else {
        Straightness::Curved { bend_deg }
    }
}

/// How to calibrate a drive in road-only mode.
#[derive(Clone, Copy, Debug)]
pub struct DriveSettings {
    /// Pixels (square pixels).
    pub focal: f64,
    /// Default: the image centre.
    pub principal_point: Option<(f64, f64)>,
    pub roll: RollChoice,
    /// A given camera height (metres), or None to measure it from `lane_width`.
    pub height: Option<f64>,
    /// Centre-to-centre distance of the ego lane's markings, metres.
    pub lane_width: f64,
    /// Use every `every`-th frame of the source ...
    pub every: usize,
    /// ... and at most this many of them.
    pub max_frames: Option<usize>,
    pub frame: RoadFrameConfig,
    /// Frames whose tilt or pan lies beyond this many robust deviations of the median (at
    /// least `outlier_floor_deg`) are dropped.
    pub outlier_k: f64,
    pub outlier_floor_deg: f64,
}

impl DriveSettings {
    pub fn new(focal: f64) -> Self {
        Self {
            focal,
            principal_point: None,
            roll: RollChoice::default(),
            height: None,
            lane_width: DEFAULT_LANE_WIDTH,
            every: 1,
            max_frames: None,
            frame: RoadFrameConfig::default(),
            outlier_k: 3.0,
            outlier_floor_deg: 0.05,
        }
    }
}

/// Default lane width (US interstate 12 ft = 3.66 m; European motorways 3.5 to 3.75 m).
pub const DEFAULT_LANE_WIDTH: f64 = 3.7;

/// A drive's road-only calibration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DriveCalibration {
    /// Tilt and pan from the mean of the frames' road vanishing points, the roll from the
    /// lines of every frame used, pooled.
    pub calibration: Calibration,
    pub provenance: Provenance,
    /// Per-frame mean and spread over the frames used (focal given: no spread; roll: the
    /// pooled value unless measured).
    pub per_frame: CalibrationStats,
    pub frames_read: usize,
    /// Names of the frames used.
    pub used: Vec<String>,
    /// Frames not used, with the reason (failed, curved, outlier).
    pub rejected: Vec<(String, String)>,
    pub height: Option<HeightEstimate>,
    pub road_lines: usize,
    pub vertical_lines: usize,
}

/// A frame's name and its segments (undistorted pixels) with its size, or why it has none.
pub type NamedSegments = (String, Result<(Vec<Segment>, [u32; 2])>);

/// Road-only calibration of a drive from each frame's segments (undistorted pixels, with the
/// frame's size), as [`calibrate_drive`] does for images.
pub fn calibrate_drive_segments(
    frames: impl Iterator<Item = NamedSegments>,
    s: &DriveSettings,
) -> Result<DriveCalibration> {
    if s.every == 0 {
        return Err(SceneError::param("every", "must be at least 1").into());
    }
    let roll0 = match s.roll {
        RollChoice::Given(r) => r,
        RollChoice::FromVerticals { assumed, .. } => assumed,
    };
    let mut size: Option<[u32; 2]> = None;
    let mut frames_read = 0;
    let mut rejected = Vec::new();
    let mut good: Vec<(String, RoadFrame)> = Vec::new();
    for (k, (name, item)) in frames.enumerate() {
        if !k.is_multiple_of(s.every) {
            continue;
        }
        if s.max_frames.is_some_and(|m| frames_read >= m) {
            break;
        }
        frames_read += 1;
        let (segs, sz) = match item {
            Ok(v) => v,
            Err(e) => {
                rejected.push((name, e.to_string()));
                continue;
            }
        };
        if *size.get_or_insert(sz) != sz {
            rejected.push((
                name,
                format!("size {}x{} differs from the first frame's", sz[0], sz[1]),
            ));
            continue;
        }
        let pp = s
            .principal_point
            .unwrap_or(((sz[0] as f64 - 1.0) / 2.0, (sz[1] as f64 - 1.0) / 2.0));
        match road_frame(&segs, sz, s.focal, pp, roll0, &s.frame) {
            Err(e) => rejected.push((name, e.to_string())),
            Ok(rf) => match &rf.straightness {
                Straightness::Straight { .. } => good.push((name, rf)),
                Straightness::Curved { bend_deg } => rejected.push((
                    name,
                    format!(
                        "lane markings bend by {bend_deg:.2} deg between near and far (a curve)"
                    ),
                )),
                Straightness::Unknown { reason } => rejected.push((
                    name,
                    format!("cannot tell whether the road is straight: {reason}"),
                )),
            },
        }
    }
    if frames_read == 0 {
        return Err(SceneError::NoFrames.into());
    }
    if good.is_empty() {
        let why = rejected
            .first()
            .map(|r| format!("{}: {}", r.0, r.1))
            .unwrap_or_default();
        return Err(SceneError::param(
            "frames",
            format!("none of {frames_read} frames shows a straight road with lane markings (first: {why})"),
        )
        .into());
    }
    // Robust outlier rejection on the per-frame angles.
    let tilts: Vec<f64> = good.iter().map(|g| g.1.tilt.to_degrees()).collect();
    let pans: Vec<f64> = good.iter().map(|g| g.1.pan.to_degrees()).collect();
    let kt = vp_calibration::robust_inliers(&tilts, s.outlier_k, s.outlier_floor_deg);
    let kp = vp_calibration::robust_inliers(&pans, s.outlier_k, s.outlier_floor_deg);
    let (med_t, med_p) = (
        vp_calibration::median(&tilts),
        vp_calibration::median(&pans),
    );
    let mut used = Vec::new();
    let mut sets = Vec::new();
    let mut marking_sets = Vec::new();
    let mut vps = Vec::new();
    for (i, (name, rf)) in good.into_iter().enumerate() {
        if kt[i] && kp[i] {
            used.push(name);
            vps.push(rf.road_vp);
            marking_sets.push(LineSet {
                image_size: rf.lines.image_size,
                road: rf.marking_lines,
                vertical: Vec::new(),
            });
            sets.push(rf.lines);
        } else {
            rejected.push((
                name,
                format!(
                    "outlier: tilt {:.3}, pan {:.3} deg against the medians {med_t:.3}, {med_p:.3}",
                    tilts[i], pans[i]
                ),
            ));
        }
    }
    let all_markings: Vec<Segment> = marking_sets
        .iter()
        .flat_map(|m| m.road.iter().copied())
        .collect();
    let (unit, roll) = vp_calibration::calibrate_road_only_with_markings(
        &sets,
        Some(&all_markings),
        s.principal_point,
        s.focal,
        s.roll,
        1.0,
        &Estimator::LengthWeighted,
    )?;
    let pp = (unit.principal_point[0], unit.principal_point[1]);
    // The pooled road direction is the mean of the frames' vanishing points: the lines of
    // frames with different headings in the lane meet elsewhere than any frame's point.
    let n = vps.len() as f64;
    let mean_vp = (
        vps.iter().map(|v| v[0]).sum::<f64>() / n,
        vps.iter().map(|v| v[1]).sum::<f64>() / n,
    );
    let pose = vp_calibration::pose_from_road_vp(mean_vp, pp, s.focal, roll.roll, 1.0)?;
    let unit = Calibration {
        pose,
        road_vp: [mean_vp.0, mean_vp.1],
        vertical_vp: vp_calibration::implied_vertical_vp(&pose, s.focal, pp),
        ..unit
    };
    // Per-frame angles for the spread, with the pooled roll.
    let mut cals = Vec::new();
    for ((set, marks), vp) in sets.iter().zip(&marking_sets).zip(&vps) {
        let mut roll_k = roll.roll;
        if roll.source == Source::Measured {
            if let Ok((c, _)) = vp_calibration::calibrate_road_only_with_markings(
                std::slice::from_ref(set),
                Some(&marks.road),
                s.principal_point,
                s.focal,
                s.roll,
                1.0,
                &Estimator::LengthWeighted,
            ) {
                roll_k = c.pose.roll;
            }
        }
        let pose = vp_calibration::pose_from_road_vp((vp[0], vp[1]), pp, s.focal, roll_k, 1.0)?;
        cals.push(Calibration { pose, ..unit });
    }
    let per_frame = vp_calibration::statistics(&cals)?;
    let estimate = match s.height {
        Some(_) => None,
        None => Some(vp_calibration::height_from_lane_width(
            &marking_sets,
            &unit,
            s.lane_width,
        )?),
    };
    let (height, height_source, height_note) =
        vp_calibration::resolve_height(&marking_sets, &unit, s.height, s.lane_width)?;
    let pose = Pose {
        height,
        ..unit.pose
    };
    pose.validate()?;
    let calibration = Calibration { pose, ..unit };
    Ok(DriveCalibration {
        calibration,
        provenance: Provenance {
            focal: Source::Given,
            focal_note: format!("given: {:.2} px", s.focal),
            roll: roll.source,
            roll_note: roll.note,
            height: height_source,
            height_note,
        },
        per_frame,
        frames_read,
        road_lines: sets.iter().map(|l| l.road.len()).sum(),
        vertical_lines: sets.iter().map(|l| l.vertical.len()).sum(),
        used,
        rejected,
        height: estimate,
    })
}

/// Road-only calibration of a drive: gray frames (e.g. from [`gray_frames`] over a
/// [`FrameSource`](crate::source::FrameSource) of videos, folders and images), segments
/// detected and undistorted with `lens`, per frame a road vanishing point; frames whose lane
/// markings are not straight and outliers are dropped, and the rest pooled.
pub fn calibrate_drive(
    frames: impl Iterator<Item = (String, Result<Gray8>)>,
    lens: Option<&crate::camera::Lens>,
    s: &DriveSettings,
) -> Result<DriveCalibration> {
    // Decode and detect only the frames `every` keeps.
    let every = s.every.max(1);
    let limit = s.max_frames.unwrap_or(usize::MAX);
    let segs = frames
        .enumerate()
        .filter(move |(k, _)| k.is_multiple_of(every))
        .take(limit)
        .map(|(_, (name, g))| {
            let item =
                g.and_then(|g| detect_segments(&g, lens).map(|segs| (segs, [g.width, g.height])));
            (name, item)
        });
    // `every` and `max_frames` are applied above.
    let inner = DriveSettings {
        every: 1,
        max_frames: None,
        ..*s
    };
    calibrate_drive_segments(segs, &inner)
}

/// The frames of a source as gray images, named as the source names them.
pub fn gray_frames(
    source: crate::source::FrameSource,
) -> impl Iterator<Item = (String, Result<Gray8>)> {
    source.map(|f| match f {
        Ok(f) => (f.name, Ok(crate::stages::gray::cpu::gray(&f.image))),
        Err(e) => (e.name, Err(e.error)),
    })
}

/// Settings of the crate's own segment detector for automatic mode.
#[derive(Clone, Copy, Debug)]
pub struct SegmentDetectConfig {
    pub blur_ksize: u32,
    pub canny: crate::stages::canny::CannyConfig,
    pub segments: crate::stages::segments::SegmentConfig,
    /// Refit each segment to the edge pixels within this distance of it (0: keep Hough's).
    pub refine_radius: f64,
    /// Hough breaks long edges into pieces; pieces whose endpoints lie within this distance
    /// (pixels) of each other's line and whose directions agree within `merge_angle_deg` are
    /// joined before the refit (one long fit pins a direction down far better than its pieces).
    pub merge_distance: f64,
    pub merge_angle_deg: f64,
    /// Largest gap (pixels, along the line) bridged when joining pieces.
    pub merge_gap: f64,
}

impl Default for SegmentDetectConfig {
    fn default() -> Self {
        let mut segments = crate::stages::segments::SegmentConfig::default();
        segments.hough.threshold = 25;
        segments.min_length = 25.0;
        segments.max_gap = 6.0;
        Self {
            blur_ksize: 5,
            canny: crate::stages::canny::CannyConfig {
                low: 40.0,
                high: 120.0,
                l2: false,
            },
            segments,
            refine_radius: 1.5,
            merge_distance: 1.5,
            merge_angle_deg: 1.0,
            merge_gap: 12.0,
        }
    }
}

/// The crate's segment detector: Gaussian blur, Canny, probabilistic Hough (OpenCV's
/// `HoughLinesP`), then each segment refitted by total least squares to the edge pixels along
/// it, since Hough's integer endpoints are too coarse for vanishing points. With a lens, the
/// edge pixels are undistorted before the fit (a straight edge is curved in a distorted image),
/// and the segments are returned in undistorted pixels.
pub fn detect_segments(frame: &Gray8, lens: Option<&crate::camera::Lens>) -> Result<Vec<Segment>> {
    detect_segments_with(frame, lens, &SegmentDetectConfig::default())
}

pub fn detect_segments_with(
    frame: &Gray8,
    lens: Option<&crate::camera::Lens>,
    p: &SegmentDetectConfig,
) -> Result<Vec<Segment>> {
    let blurred = crate::stages::blur::cpu::gaussian_blur(frame, p.blur_ksize, 0.0)?;
    let edges = crate::stages::canny::cpu::canny(&blurred, &p.canny)?;
    let raw: Vec<Segment> = crate::stages::segments::cpu::segments(&edges, &p.segments)?
        .iter()
        .map(|s| [s.x1 as f64, s.y1 as f64, s.x2 as f64, s.y2 as f64])
        .collect();
    let merged = merge_collinear(
        &raw,
        p.merge_distance,
        p.merge_angle_deg.to_radians(),
        p.merge_gap,
    );
    Ok(merged
        .iter()
        .map(|&seg| {
            let undist = |x: f64, y: f64| match lens {
                Some(l) => l.undistort_pixel(x, y),
                None => (x, y),
            };
            let refined = if p.refine_radius > 0.0 {
                refine_subpixel(&blurred, &seg, p.refine_radius, &undist)
                    .or_else(|| refine_segment(&edges, &seg, p.refine_radius, &undist))
            } else {
                None
            };
            refined.unwrap_or_else(|| {
                let (a, b) = undist(seg[0], seg[1]);
                let (c, d) = undist(seg[2], seg[3]);
                [a, b, c, d]
            })
        })
        .collect())
}

/// Joins collinear pieces: longest first, each later segment joins the first group whose line
/// passes within `max_dist` of both its endpoints at an angle below `max_angle` and which it
/// overlaps or continues (within `max_gap` along the line); a group spans
/// the extreme projections of its members on the longest member's line.
pub fn merge_collinear(
    segs: &[Segment],
    max_dist: f64,
    max_angle: f64,
    max_gap: f64,
) -> Vec<Segment> {
    let len = |s: &Segment| (s[2] - s[0]).hypot(s[3] - s[1]);
    let mut order: Vec<usize> = (0..segs.len()).filter(|&i| len(&segs[i]) > 1e-9).collect();
    order.sort_by(|&a, &b| len(&segs[b]).total_cmp(&len(&segs[a])));
    // Each group: base point, unit direction, and the span [t0, t1] along it.
    let mut groups: Vec<([f64; 2], [f64; 2], f64, f64)> = Vec::new();
    for i in order {
        let s = &segs[i];
        let l = len(s);
        let d = [(s[2] - s[0]) / l, (s[3] - s[1]) / l];
        let mut joined = false;
        for g in groups.iter_mut() {
            let (o, u, t0, t1) = *g;
            let cross = (u[0] * d[1] - u[1] * d[0]).abs();
            if cross > max_angle.sin() {
                continue;
            }
            let dist = |x: f64, y: f64| ((x - o[0]) * u[1] - (y - o[1]) * u[0]).abs();
            if dist(s[0], s[1]) > max_dist || dist(s[2], s[3]) > max_dist {
                continue;
            }
            let ta = (s[0] - o[0]) * u[0] + (s[1] - o[1]) * u[1];
            let tb = (s[2] - o[0]) * u[0] + (s[3] - o[1]) * u[1];
            // Only continuations: a collinear segment far along the line is another object.
            if ta.min(tb) > t1 + max_gap || ta.max(tb) < t0 - max_gap {
                continue;
            }
            *g = (o, u, t0.min(ta).min(tb), t1.max(ta).max(tb));
            joined = true;
            break;
        }
        if !joined {
            groups.push(([s[0], s[1]], d, 0.0, l));
        }
    }
    groups
        .iter()
        .map(|(o, u, t0, t1)| {
            [
                o[0] + t0 * u[0],
                o[1] + t0 * u[1],
                o[0] + t1 * u[0],
                o[1] + t1 * u[1],
            ]
        })
        .collect()
}

/// Bilinear sample with clamping at the borders.
fn bilinear(img: &Gray8, x: f64, y: f64) -> f64 {
    let (w, h) = (img.width as usize, img.height as usize);
    let x = x.clamp(0.0, (w - 1) as f64);
    let y = y.clamp(0.0, (h - 1) as f64);
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let p = |xx: usize, yy: usize| img.data[yy * w + xx] as f64;
    (p(x0, y0) * (1.0 - fx) + p(x1, y0) * fx) * (1.0 - fy)
        + (p(x0, y1) * (1.0 - fx) + p(x1, y1) * fx) * fy
}

/// Sub-pixel refit of a segment: every pixel along it, the intensity derivative across the
/// segment (on the blurred frame) is searched within `radius` for its extremum of the sign
/// that dominates the segment, located to a fraction of a pixel by a parabola; the points are
/// mapped by `map` (undistortion) and fitted by total least squares.
pub fn refine_subpixel(
    blurred: &Gray8,
    s: &Segment,
    radius: f64,
    map: &dyn Fn(f64, f64) -> (f64, f64),
) -> Option<Segment> {
    let (dx, dy) = (s[2] - s[0], s[3] - s[1]);
    let len = dx.hypot(dy);
    if len < 8.0 {
        return None;
    }
    let (tx, ty) = (dx / len, dy / len);
    let (nx, ny) = (-ty, tx);
    let deriv = |x: f64, y: f64| {
        bilinear(blurred, x + 0.5 * nx, y + 0.5 * ny)
            - bilinear(blurred, x - 0.5 * nx, y - 0.5 * ny)
    };
    let steps = (2.0 * radius + 1.0).ceil() as i64 * 2; // half-pixel steps over [-r-0.5, r+0.5]
    let off = |k: i64| -0.5 * steps as f64 / 2.0 + 0.5 * k as f64;
    // The sign of the edge: the strongest derivative at the middle of the segment.
    let (mx, my) = (0.5 * (s[0] + s[2]), 0.5 * (s[1] + s[3]));
    let mid = (0..=steps)
        .map(|k| deriv(mx + nx * off(k), my + ny * off(k)))
        .fold(0.0f64, |a, d| if d.abs() > a.abs() { d } else { a });
    if mid.abs() < 2.0 {
        return None;
    }
    let sign = mid.signum();
    let mut pts: Vec<(f64, f64)> = Vec::new();
    let n = len.floor() as i64;
    for k in 2..=(n - 2) {
        let (bx, by) = (s[0] + tx * k as f64, s[1] + ty * k as f64);
        let vals: Vec<f64> = (0..=steps)
            .map(|j| sign * deriv(bx + nx * off(j), by + ny * off(j)))
            .collect();
        let (jbest, &vbest) =
            vals.iter()
                .enumerate()
                .fold((0, &f64::MIN), |a, b| if b.1 > a.1 { b } else { a });
        if jbest == 0 || jbest == steps as usize || vbest < 0.5 * mid.abs() {
            continue;
        }
        let (a, b, c) = (vals[jbest - 1], vbest, vals[jbest + 1]);
        let denom = a - 2.0 * b + c;
        let frac = if denom < 0.0 {
            0.5 * (a - c) / denom
        } else {
            0.0
        };
        let o = off(jbest as i64) + 0.5 * frac.clamp(-1.0, 1.0);
        pts.push(map(bx + nx * o, by + ny * o));
    }
    if (pts.len() as f64) < 0.4 * len.max(10.0) {
        return None;
    }
    let np = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (cx, cy) = (sx / np, sy / np);
    let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
    for p in &pts {
        let (ex, ey) = (p.0 - cx, p.1 - cy);
        cxx += ex * ex;
        cxy += ex * ey;
        cyy += ey * ey;
    }
    let theta = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    let (ux, uy) = (theta.cos(), theta.sin());
    let proj = |(x, y): (f64, f64)| {
        let t = (x - cx) * ux + (y - cy) * uy;
        [cx + t * ux, cy + t * uy]
    };
    let a = proj(map(s[0], s[1]));
    let b = proj(map(s[2], s[3]));
    Some([a[0], a[1], b[0], b[1]])
}

/// Total least squares line through the edge pixels within `radius` of a segment, each pixel
/// mapped by `map` first (undistortion); the mapped endpoints are projected onto it. None when
/// too few pixels support it.
pub fn refine_segment(
    edges: &Gray8,
    s: &Segment,
    radius: f64,
    map: &dyn Fn(f64, f64) -> (f64, f64),
) -> Option<Segment> {
    let (dx, dy) = (s[2] - s[0], s[3] - s[1]);
    let len = dx.hypot(dy);
    if len < 2.0 {
        return None;
    }
    let (tx, ty) = (dx / len, dy / len);
    let (nx, ny) = (-ty, tx);
    let r = radius.ceil() as i64;
    let mut seen = std::collections::HashSet::new();
    let (mut sx, mut sy, mut sxx, mut sxy, mut syy, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for k in 0..=len.ceil() as i64 {
        let (bx, by) = (s[0] + tx * k as f64, s[1] + ty * k as f64);
        for o in -r..=r {
            let x = (bx + nx * o as f64).round() as i64;
            let y = (by + ny * o as f64).round() as i64;
            if x < 0 || y < 0 || x >= edges.width as i64 || y >= edges.height as i64 {
                continue;
            }
            let off = ((x as f64 - s[0]) * nx + (y as f64 - s[1]) * ny).abs();
            if off > radius || edges.get(x as u32, y as u32) == 0 || !seen.insert((x, y)) {
                continue;
            }
            let (xf, yf) = map(x as f64, y as f64);
            sx += xf;
            sy += yf;
            sxx += xf * xf;
            sxy += xf * yf;
            syy += yf * yf;
            n += 1.0;
        }
    }
    if n < 0.5 * len {
        return None;
    }
    let (mx, my) = (sx / n, sy / n);
    let (cxx, cxy, cyy) = (sxx / n - mx * mx, sxy / n - mx * my, syy / n - my * my);
    // Principal direction of the 2x2 covariance.
    let theta = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    let (ux, uy) = (theta.cos(), theta.sin());
    let proj = |x: f64, y: f64| {
        let t = (x - mx) * ux + (y - my) * uy;
        [mx + t * ux, my + t * uy]
    };
    let (x0, y0) = map(s[0], s[1]);
    let (x1, y1) = map(s[2], s[3]);
    let a = proj(x0, y0);
    let b = proj(x1, y1);
    Some([a[0], a[1], b[0], b[1]])
}

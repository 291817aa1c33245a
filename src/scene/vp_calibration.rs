//! Calibration from two vanishing points (Xu & Wang 2012): the road's (lane markings) and the
//! vertical one (poles, building and vehicle edges), the principal point and the camera height
//! give the focal length, roll, tilt and pan.
//!
//! With (a1, b1), (a2, b2) the two points relative to the principal point and square pixels,
//! the road and vertical directions are orthogonal: `a1 a2 + b1 b2 + f² = 0`. The road direction
//! in the camera is `r = normalize(a1, b1, f)` (the second column of R), up is
//! `n = ±normalize(a2, b2, f)` with the sign that points up in the image (the third column), and
//! the first column is `r × n`; the angles follow from R (see [`Pose::angles_from_rotation`]).

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use super::pose::{Pose, RoadCamera};
use super::vanishing::{self, RansacConfig, Segment, VanishingPoint};
use super::{finite, SceneError};
use crate::error::{Error, Result};

/// Hand-marked (or detected) lines of one frame: `lines.json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LineSet {
    pub image_size: [u32; 2],
    /// Segments along the road (lane markings, road edges), undistorted pixels.
    pub road: Vec<Segment>,
    /// Segments of vertical edges (poles, buildings, vehicles), undistorted pixels.
    pub vertical: Vec<Segment>,
}

/// The result of calibrating one frame (or a pooled sequence).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    pub focal: f64,
    pub principal_point: [f64; 2],
    pub pose: Pose,
    pub road_vp: [f64; 2],
    pub vertical_vp: [f64; 2],
}

impl Calibration {
    /// A placeholder (f = 1, level camera 1 m high), for checks that do not look at it.
    fn default_unit() -> Self {
        Calibration {
            focal: 1.0,
            principal_point: [0.0, 0.0],
            pose: Pose::from_degrees(0.0, 0.0, 0.0, 1.0),
            road_vp: [0.0, 0.0],
            vertical_vp: [0.0, 0.0],
        }
    }

    pub fn camera(&self) -> Result<RoadCamera> {
        let [cx, cy] = self.principal_point;
        RoadCamera::pinhole(self.focal, cx, cy, self.pose)
    }
}

/// Focal length, roll, tilt and pan from the two vanishing points. With `known_focal` (e.g. a
/// checkerboard calibration) only the vertical point's *direction* is used, which is far better
/// conditioned when the camera is nearly level (the vertical point is then very far away).
pub fn calibrate(
    road_vp: (f64, f64),
    vertical_vp: (f64, f64),
    principal_point: (f64, f64),
    height: f64,
    known_focal: Option<f64>,
) -> Result<Calibration> {
    for (n, v) in [
        ("road vanishing point", road_vp.0),
        ("road vanishing point", road_vp.1),
        ("vertical vanishing point", vertical_vp.0),
        ("vertical vanishing point", vertical_vp.1),
        ("principal point", principal_point.0),
        ("principal point", principal_point.1),
        ("height", height),
    ] {
        finite(n, v)?;
    }
    if height <= 0.0 {
        return Err(SceneError::param("height", format!("{height} m: must be positive")).into());
    }
    let (a1, b1) = (road_vp.0 - principal_point.0, road_vp.1 - principal_point.1);
    let (a2, b2) = (
        vertical_vp.0 - principal_point.0,
        vertical_vp.1 - principal_point.1,
    );
    let f = match known_focal {
        Some(f) => {
            if !(f.is_finite() && f > 0.0) {
                return Err(
                    SceneError::param("focal length", format!("{f}: must be positive")).into(),
                );
            }
            f
        }
        None => {
            let s = a1 * a2 + b1 * b2;
            if s >= 0.0 {
                return Err(SceneError::NoRealFocalLength { value: s }.into());
            }
            (-s).sqrt()
        }
    };
    let r = Vector3::new(a1, b1, f).normalize();
    let mut n = Vector3::new(a2, b2, f).normalize();
    if n.y > 0.0 {
        n = -n;
    }
    // Exactly orthogonal when f came from the constraint; with a known f, keep r (the road
    // point is the better measured one) and take n's component orthogonal to it.
    let n = (n - n.dot(&r) * r).normalize();
    if !n.iter().all(|v| v.is_finite()) {
        return Err(
            SceneError::param("vanishing points", "road and vertical points coincide").into(),
        );
    }
    let x = r.cross(&n);
    let mut rot = Matrix3::zeros();
    rot.set_column(0, &x);
    rot.set_column(1, &r);
    rot.set_column(2, &n);
    let pose = Pose::from_rotation(&rot, height)?;
    Ok(Calibration {
        focal: f,
        principal_point: [principal_point.0, principal_point.1],
        pose,
        road_vp: [road_vp.0, road_vp.1],
        vertical_vp: [vertical_vp.0, vertical_vp.1],
    })
}

/// How the vanishing points are estimated from the lines.
#[derive(Clone, Copy, Debug, Default)]
pub enum Estimator {
    /// Weighted least squares on every line (hand-marked lines).
    #[default]
    LeastSquares,
    /// RANSAC, then least squares on the inliers (detected lines).
    Ransac(RansacConfig),
    /// Weighted least squares on every line, each weighted by its length (detected segments
    /// fitted to all their edge pixels, e.g. RANSAC inliers pooled over frames).
    LengthWeighted,
}

pub fn vanishing_point(
    segs: &[Segment],
    est: &Estimator,
    kind: &'static str,
) -> Result<VanishingPoint> {
    super::vanishing::require_two_lines(segs.len(), kind)?;
    match est {
        Estimator::LeastSquares => vanishing::least_squares(segs, None, kind),
        Estimator::Ransac(p) => vanishing::ransac(segs, p, kind),
        Estimator::LengthWeighted => {
            let lengths: Vec<f64> = segs
                .iter()
                .map(|s| (s[2] - s[0]).hypot(s[3] - s[1]))
                .map(|l| if l.is_finite() { l } else { 0.0 })
                .collect();
            vanishing::least_squares(segs, Some(&lengths), kind)
        }
    }
}

/// Calibrates one frame's lines. The principal point defaults to the image centre
/// ((w - 1) / 2, (h - 1) / 2 with pixel centres at integers).
pub fn calibrate_lines(
    lines: &LineSet,
    principal_point: Option<(f64, f64)>,
    height: f64,
    known_focal: Option<f64>,
    est: &Estimator,
) -> Result<Calibration> {
    calibrate_pooled(
        std::slice::from_ref(lines),
        principal_point,
        height,
        known_focal,
        est,
    )
}

/// Calibrates a sequence from a fixed camera by pooling every frame's lines into one estimate
/// of each vanishing point (better than averaging per-frame results: the far vertical point of a
/// nearly level camera makes single-frame focal lengths heavy-tailed).
pub fn calibrate_pooled(
    frames: &[LineSet],
    principal_point: Option<(f64, f64)>,
    height: f64,
    known_focal: Option<f64>,
    est: &Estimator,
) -> Result<Calibration> {
    // The cheapest mistake to name first.
    if !(height.is_finite() && height > 0.0) {
        return Err(SceneError::param(
            "height",
            format!("{height} m: must be a positive distance"),
        )
        .into());
    }
    let (pp, road, vertical) = pooled_lines(frames, principal_point)?;
    let rv = vanishing_point(&road, est, "road")?;
    let vv = vertical_point(&vertical, est, "vertical", pp, known_focal)?;
    calibrate((rv.u, rv.v), vv, pp, height, known_focal)
}

/// The principal point, the road lines and the vertical lines of frames pooled.
type PooledLines = ((f64, f64), Vec<Segment>, Vec<Segment>);

/// The principal point (default: the image centre) and every frame's road and vertical lines
/// together; frames must share one image size.
fn pooled_lines(frames: &[LineSet], principal_point: Option<(f64, f64)>) -> Result<PooledLines> {
    let first = frames.first().ok_or(SceneError::NoFrames)?;
    let [w, h] = first.image_size;
    if frames.iter().any(|f| f.image_size != first.image_size) {
        return Err(
            SceneError::param("image_size", "frames of different sizes cannot be pooled").into(),
        );
    }
    let pp = match principal_point {
        Some(p) => p,
        None => {
            if w == 0 || h == 0 {
                return Err(
                    SceneError::param("image_size", "zero; give the principal point").into(),
                );
            }
            ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0)
        }
    };
    let road: Vec<Segment> = frames.iter().flat_map(|f| f.road.iter().copied()).collect();
    let vertical: Vec<Segment> = frames
        .iter()
        .flat_map(|f| f.vertical.iter().copied())
        .collect();
    Ok((pp, road, vertical))
}

// ---------------------------------------------------------------------------------------------
// Road-only calibration: the focal length known, the road's vanishing point gives tilt and pan

/// How a quantity of a calibration was obtained (written to the camera file).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// Estimated from the scene.
    Measured,
    /// Given by the user (a flag or a checkerboard calibration).
    Given,
    /// Neither: a default taken because the scene could not measure it.
    Assumed,
}

/// Which of focal length, roll and height were measured, given or assumed, with a sentence
/// each saying from what.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    pub focal: Source,
    pub focal_note: String,
    pub roll: Source,
    pub roll_note: String,
    pub height: Source,
    pub height_note: String,
}

/// Where road-only calibration takes the roll from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RollChoice {
    /// Given (radians), e.g. `--roll-deg 0` for a camera known to be level.
    Given(f64),
    /// From the vertical vanishing point when at least `min_vertical_lines` near-vertical lines
    /// agree on one, else from the spacing of three or more lane markings
    /// ([`roll_from_lane_spacing`]), else `assumed` (radians) and the note says so.
    FromVerticals {
        min_vertical_lines: usize,
        lane_spacing: LaneSpacing,
        assumed: f64,
    },
}

impl Default for RollChoice {
    fn default() -> Self {
        // Two or three vertical fragments gave a roll of 47 degrees on a highway frame: ask for
        // four that agree.
        RollChoice::FromVerticals {
            min_vertical_lines: 4,
            lane_spacing: LaneSpacing::BothNeighbours,
            assumed: 0.0,
        }
    }
}

/// The roll road-only calibration used, and where it came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RollEstimate {
    /// Radians.
    pub roll: f64,
    pub source: Source,
    pub note: String,
    /// Near-vertical lines behind a measured roll (0 otherwise).
    pub vertical_lines: usize,
}

/// The pose whose road direction points at `road_vp` (undistorted pixels) for a camera of
/// focal length `focal` (square pixels) and the given roll (radians): undoing the roll about the
/// optical axis leaves the direction `(-sin pan, -sin tilt cos pan, cos tilt cos pan)`.
pub fn pose_from_road_vp(
    road_vp: (f64, f64),
    principal_point: (f64, f64),
    focal: f64,
    roll: f64,
    height: f64,
) -> Result<Pose> {
    for (n, v) in [
        ("road vanishing point", road_vp.0),
        ("road vanishing point", road_vp.1),
        ("principal point", principal_point.0),
        ("principal point", principal_point.1),
        ("roll", roll),
    ] {
        finite(n, v)?;
    }
    if !(focal.is_finite() && focal > 0.0) {
        return Err(SceneError::param("focal length", format!("{focal}: must be positive")).into());
    }
    let r = Vector3::new(
        (road_vp.0 - principal_point.0) / focal,
        (road_vp.1 - principal_point.1) / focal,
        1.0,
    )
    .normalize();
    let (sr, cr) = roll.sin_cos();
    let d = Vector3::new(cr * r.x - sr * r.y, sr * r.x + cr * r.y, r.z);
    let pose = Pose {
        roll,
        tilt: (-d.y).atan2(d.z),
        pan: (-d.x).clamp(-1.0, 1.0).asin(),
        height,
    };
    pose.validate()?;
    Ok(pose)
}

/// The vertical vanishing point a pose implies (undistorted pixels; numerically far away, not
/// infinite, for a level camera).
pub fn implied_vertical_vp(pose: &Pose, focal: f64, principal_point: (f64, f64)) -> [f64; 2] {
    let up = pose.rotation() * Vector3::new(0.0, 0.0, 1.0);
    let z = if up.z.abs() < 1e-12 {
        1e-12f64.copysign(up.z)
    } else {
        up.z
    };
    [
        principal_point.0 + focal * up.x / z,
        principal_point.1 + focal * up.y / z,
    ]
}

/// The roll from near-vertical lines, when enough of them agree on a vanishing point.
fn roll_from_verticals(
    vertical: &[Segment],
    est: &Estimator,
    road_vp: (f64, f64),
    pp: (f64, f64),
    focal: f64,
    min_lines: usize,
) -> std::result::Result<(f64, usize), String> {
    let need = min_lines.max(2);
    if vertical.len() < need {
        return Err(format!(
            "{} near-vertical lines, {need} needed to measure it",
            vertical.len()
        ));
    }
    let used = match vanishing_point(vertical, est, "vertical") {
        Ok(v) => v.inliers.len(),
        // Parallel in the image: a level camera; the direction is enough with f known.
        Err(Error::Scene(SceneError::ParallelLines { .. })) => vertical.len(),
        Err(e) => {
            return Err(format!(
                "the near-vertical lines give no vanishing point ({e})"
            ))
        }
    };
    if used < need {
        return Err(format!(
            "only {used} of {} near-vertical lines agree, {need} needed",
            vertical.len()
        ));
    }
    let vv =
        vertical_point(vertical, est, "vertical", pp, Some(focal)).map_err(|e| e.to_string())?;
    let c = calibrate(road_vp, vv, pp, 1.0, Some(focal)).map_err(|e| e.to_string())?;
    Ok((c.pose.roll, used))
}

/// Largest roll the lane spacing is searched over (radians, 5 degrees).
const LANE_ROLL_RANGE: f64 = 0.087;

/// How much wider the left and the right neighbour lanes are than the ego lane (relative to
/// its width), when seen.
fn spacing_mismatch(road: &[Segment], cal: &Calibration) -> Option<(Option<f64>, Option<f64>)> {
    let m = road_markings(road, cal).ok()?;
    let (l, r) = ego_markings(&m)?;
    let ego = r.x_over_h - l.x_over_h;
    let longest = m.iter().map(|k| k.length_px).fold(0.0, f64::max);
    let strong = |k: &&MarkingLine| k.length_px >= 0.05 * longest;
    let right = m
        .iter()
        .filter(strong)
        .filter(|k| k.x_over_h > r.x_over_h + 0.5 * ego)
        .min_by(|a, b| a.x_over_h.total_cmp(&b.x_over_h))
        .map(|k| (k.x_over_h - r.x_over_h - ego) / ego);
    let left = m
        .iter()
        .filter(strong)
        .filter(|k| k.x_over_h < l.x_over_h - 0.5 * ego)
        .max_by(|a, b| a.x_over_h.total_cmp(&b.x_over_h))
        .map(|k| (l.x_over_h - k.x_over_h - ego) / ego);
    Some((left, right))
}

/// The root nearest zero of `g` within the search range: a coarse scan, then bisection.
fn root_near_zero(g: &dyn Fn(f64) -> Option<f64>) -> Option<f64> {
    let steps = 40;
    let mut prev: Option<(f64, f64)> = None;
    let mut bracket: Option<(f64, f64, f64)> = None;
    for k in 0..=steps {
        let x = -LANE_ROLL_RANGE + 2.0 * LANE_ROLL_RANGE * k as f64 / steps as f64;
        let Some(y) = g(x) else {
            prev = None;
            continue;
        };
        if let Some((x0, y0)) = prev {
            if y0 * y <= 0.0
                && bracket.is_none_or(|b| (0.5 * (x0 + x)).abs() < (0.5 * (b.0 + b.2)).abs())
            {
                bracket = Some((x0, y0, x));
            }
        }
        prev = Some((x, y));
    }
    let (mut a, mut ya, mut b) = bracket?;
    for _ in 0..40 {
        let c = 0.5 * (a + b);
        let yc = g(c)?;
        if ya * yc <= 0.0 {
            b = c;
        } else {
            a = c;
            ya = yc;
        }
    }
    Some(0.5 * (a + b))
}

/// When the lane spacing may give the roll.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LaneSpacing {
    Never,
    /// Only when lanes on both sides of the ego lane are seen and give the same roll (within
    /// 0.5 degrees), which checks that the lanes are equally wide.
    BothNeighbours,
    /// Also from one neighbour lane, trusting that it is as wide as the ego lane.
    OneNeighbour,
}

/// The roll from equally spaced lane markings (lanes of one width, the rule on multi-lane
/// roads): a roll moves the markings' lateral positions unequally (the far ones more), so the
/// roll that makes a neighbour lane as wide as the ego lane is the camera's. The relation is
/// steep: a neighbour 10 % wider than the ego lane shifts the roll by about 2.5 degrees for a
/// camera 1.3 m high, hence the check with both neighbours ([`LaneSpacing`]).
pub fn roll_from_lane_spacing(
    road: &[Segment],
    road_vp: (f64, f64),
    pp: (f64, f64),
    focal: f64,
    rule: LaneSpacing,
) -> std::result::Result<(f64, String), String> {
    if rule == LaneSpacing::Never {
        return Err("lane spacing not used".into());
    }
    let at = |roll: f64| -> Option<(Option<f64>, Option<f64>)> {
        let pose = pose_from_road_vp(road_vp, pp, focal, roll, 1.0).ok()?;
        let cal = Calibration {
            focal,
            principal_point: [pp.0, pp.1],
            pose,
            road_vp: [road_vp.0, road_vp.1],
            vertical_vp: [0.0, 0.0],
        };
        spacing_mismatch(road, &cal)
    };
    let (l0, r0) = at(0.0).ok_or("the two ego lane markings are not both seen")?;
    let mut rolls = Vec::new();
    for (side, m0, pick) in [("left", l0, 0usize), ("right", r0, 1usize)] {
        let Some(m0) = m0 else { continue };
        if m0.abs() > 0.3 {
            return Err(format!(
                "the {side} neighbour lane is {:+.0} % wider than the ego lane at zero roll: not lanes of one width",
                100.0 * m0
            ));
        }
        let g = |roll: f64| at(roll).and_then(|v| if pick == 0 { v.0 } else { v.1 });
        match root_near_zero(&g) {
            Some(r) => rolls.push((side, r)),
            None => {
                return Err(format!(
                    "the {side} neighbour lane's width fits no roll within 5 degrees"
                ))
            }
        }
    }
    match (rolls.as_slice(), rule) {
        ([], _) => Err("no neighbour lane's marking seen beside the ego lane".into()),
        ([(side, r)], LaneSpacing::OneNeighbour) => Ok((
            *r,
            format!("from the spacing of the ego lane and the {side} one (lanes of equal width assumed)"),
        )),
        ([(side, r)], _) => Err(format!(
            "only the {side} neighbour lane is seen (roll {:.2} deg if it is as wide as the ego lane: give --roll-from-lanes to trust it)",
            r.to_degrees()
        )),
        ([(_, a), (_, b), ..], _) => {
            if (a - b).abs() > 0.5f64.to_radians() {
                Err(format!(
                    "the left and right neighbour lanes give rolls of {:.2} and {:.2} deg: the lanes differ in width",
                    a.to_degrees(),
                    b.to_degrees()
                ))
            } else {
                Ok((
                    0.5 * (a + b),
                    format!(
                        "from the spacing of the ego lane and both neighbours ({:.2} and {:.2} deg)",
                        a.to_degrees(),
                        b.to_degrees()
                    ),
                ))
            }
        }
    }
}

/// Road-only calibration of one or more frames' lines with the focal length known: the pooled
/// road vanishing point gives tilt and pan, the roll is given, measured from the vertical lines
/// when enough agree, or assumed (see [`RollChoice`]).
pub fn calibrate_road_only(
    frames: &[LineSet],
    principal_point: Option<(f64, f64)>,
    focal: f64,
    roll: RollChoice,
    height: f64,
    est: &Estimator,
) -> Result<(Calibration, RollEstimate)> {
    calibrate_road_only_with_markings(frames, None, principal_point, focal, roll, height, est)
}

/// [`calibrate_road_only`], taking the roll from the spacing of `markings` (all lane-like
/// lines through the vanishing point, short dashes included) rather than the road lines.
pub fn calibrate_road_only_with_markings(
    frames: &[LineSet],
    markings: Option<&[Segment]>,
    principal_point: Option<(f64, f64)>,
    focal: f64,
    roll: RollChoice,
    height: f64,
    est: &Estimator,
) -> Result<(Calibration, RollEstimate)> {
    if !(height.is_finite() && height > 0.0) {
        return Err(SceneError::param(
            "height",
            format!("{height} m: must be a positive distance"),
        )
        .into());
    }
    if !(focal.is_finite() && focal > 0.0) {
        return Err(SceneError::param("focal length", format!("{focal}: must be positive")).into());
    }
    let (pp, road, vertical) = pooled_lines(frames, principal_point)?;
    let rv = vanishing_point(&road, est, "road")?;
    // A few short fragments (sign posts, tree trunks) meet anywhere: a measured roll needs, per
    // frame, near-vertical lines as long as half the image height in all.
    let image_h = frames[0].image_size[1] as f64;
    let vertical_per_frame = vertical
        .iter()
        .map(|s| (s[2] - s[0]).hypot(s[3] - s[1]))
        .filter(|l| l.is_finite())
        .sum::<f64>()
        / frames.len() as f64;
    let estimate = match roll {
        RollChoice::Given(r) => {
            finite("roll", r)?;
            RollEstimate {
                roll: r,
                source: Source::Given,
                note: format!("given: {:.3} deg", r.to_degrees()),
                vertical_lines: 0,
            }
        }
        RollChoice::FromVerticals {
            min_vertical_lines,
            lane_spacing,
            assumed,
        } => {
            finite("assumed roll", assumed)?;
            let measured = if vertical_per_frame < 0.5 * image_h {
                Err(format!(
                    "near-vertical lines of {vertical_per_frame:.0} px per frame, {:.0} needed to measure it",
                    0.5 * image_h
                ))
            } else {
                roll_from_verticals(&vertical, est, (rv.u, rv.v), pp, focal, min_vertical_lines)
            };
            match measured {
                Ok((r, n)) => RollEstimate {
                    roll: r,
                    source: Source::Measured,
                    note: format!("from the vertical vanishing point of {n} near-vertical lines"),
                    vertical_lines: n,
                },
                Err(why) => match roll_from_lane_spacing(
                    markings.unwrap_or(&road),
                    (rv.u, rv.v),
                    pp,
                    focal,
                    lane_spacing,
                ) {
                    Ok((r, note)) => RollEstimate {
                        roll: r,
                        source: Source::Measured,
                        note: format!("{note} ({why})"),
                        vertical_lines: 0,
                    },
                    Err(why2) => RollEstimate {
                        roll: assumed,
                        source: Source::Assumed,
                        note: format!(
                            "assumed {:.3} deg ({why}; {why2}); give --roll-deg to set it",
                            assumed.to_degrees()
                        ),
                        vertical_lines: 0,
                    },
                },
            }
        }
    };
    let pose = pose_from_road_vp((rv.u, rv.v), pp, focal, estimate.roll, height)?;
    Ok((
        Calibration {
            focal,
            principal_point: [pp.0, pp.1],
            pose,
            road_vp: [rv.u, rv.v],
            vertical_vp: implied_vertical_vp(&pose, focal, pp),
        },
        estimate,
    ))
}

/// The camera height: given, or measured from the lane width with the unit-height calibration
/// `cal`; returns the height, its source and a note.
pub fn resolve_height(
    frames: &[LineSet],
    cal: &Calibration,
    height: Option<f64>,
    lane_width: f64,
) -> Result<(f64, Source, String)> {
    match height {
        Some(h) => {
            if !(h.is_finite() && h > 0.0) {
                return Err(SceneError::param(
                    "height",
                    format!("{h} m: must be a positive distance"),
                )
                .into());
            }
            Ok((h, Source::Given, format!("given: {h} m")))
        }
        None => {
            let e = height_from_lane_width(frames, cal, lane_width)?;
            let spread = match e.spread {
                Some(sd) => format!("+/- {sd:.3} m over {} frames", e.frames_used),
                None => "1 frame".to_string(),
            };
            Ok((
                e.height,
                Source::Measured,
                format!(
                    "from a lane width of {lane_width} m (ego markings centre to centre), {spread}"
                ),
            ))
        }
    }
}

/// One hand-marked line set (`--lines`): road-only when the focal length is known (`focal`,
/// with a note saying where it came from), else both vanishing points; the height given or
/// measured from the lane width.
pub fn calibrate_line_set(
    lines: &LineSet,
    principal_point: Option<(f64, f64)>,
    focal: Option<(f64, String)>,
    roll: RollChoice,
    height: Option<f64>,
    lane_width: f64,
) -> Result<(Calibration, Provenance)> {
    // The cheapest mistake to name first.
    if let Some(h) = height {
        resolve_height(&[], &Calibration::default_unit(), Some(h), lane_width)?;
    }
    let frames = std::slice::from_ref(lines);
    let est = Estimator::LeastSquares;
    let (unit, focal_source, focal_note, roll_est) = match focal {
        Some((f, note)) => {
            let (c, r) = calibrate_road_only(frames, principal_point, f, roll, 1.0, &est)?;
            (c, Source::Given, note, r)
        }
        None => {
            let c = calibrate_lines(lines, principal_point, 1.0, None, &est)?;
            let n = lines.vertical.len();
            (
                c,
                Source::Measured,
                format!("from the road and vertical vanishing points ({n} vertical lines)"),
                RollEstimate {
                    roll: c.pose.roll,
                    source: Source::Measured,
                    note: format!("from the vertical vanishing point of {n} lines"),
                    vertical_lines: n,
                },
            )
        }
    };
    let (h, height_source, height_note) = resolve_height(frames, &unit, height, lane_width)?;
    let pose = Pose {
        height: h,
        ..unit.pose
    };
    pose.validate()?;
    Ok((
        Calibration { pose, ..unit },
        Provenance {
            focal: focal_source,
            focal_note,
            roll: roll_est.source,
            roll_note: roll_est.note,
            height: height_source,
            height_note,
        },
    ))
}

// ---------------------------------------------------------------------------------------------
// The road's lane markings, and the camera height from a known lane width

/// A lane marking among the road lines: the lines whose lateral positions on the road agree
/// (both edges of a painted line, the pieces of a dashed one).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarkingLine {
    /// Lateral position in camera heights (road X / h), the car's camera at 0.
    pub x_over_h: f64,
    /// Total image length of its lines, pixels.
    pub length_px: f64,
    pub lines: usize,
}

/// Lines whose lateral positions differ by less than this many camera heights are one marking
/// (a painted line's two edges are 0.1 to 0.2 m apart; lanes about 3 m).
const MARKING_GAP: f64 = 0.25;

/// Groups road lines by their lateral position on the road, using a calibrated camera's
/// rotation (its height is irrelevant: positions come in camera heights). Lines at or above the
/// horizon are skipped.
pub fn road_markings(road: &[Segment], cal: &Calibration) -> Result<Vec<MarkingLine>> {
    let unit = Pose {
        height: 1.0,
        ..cal.pose
    };
    let cam = RoadCamera::pinhole(
        cal.focal,
        cal.principal_point[0],
        cal.principal_point[1],
        unit,
    )?;
    let mut xs: Vec<(f64, f64)> = road
        .iter()
        .filter(|s| s.iter().all(|v| v.is_finite()))
        .filter_map(|s| {
            let len = (s[2] - s[0]).hypot(s[3] - s[1]);
            // The lower endpoint is the better conditioned one (nearer the car).
            let (u, v) = if s[3] > s[1] {
                (s[2], s[3])
            } else {
                (s[0], s[1])
            };
            let (um, vm) = (0.5 * (s[0] + s[2]), 0.5 * (s[1] + s[3]));
            let (u, v) = (0.5 * (u + um), 0.5 * (v + vm));
            cam.unproject_ideal(u, v).ok().map(|(x, _)| (x, len))
        })
        .collect();
    xs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<MarkingLine> = Vec::new();
    let mut last = f64::NEG_INFINITY;
    for (x, len) in xs {
        match out.last_mut() {
            Some(m) if x - last < MARKING_GAP => {
                m.x_over_h = (m.x_over_h * m.length_px + x * len) / (m.length_px + len);
                m.length_px += len;
                m.lines += 1;
            }
            _ => out.push(MarkingLine {
                x_over_h: x,
                length_px: len,
                lines: 1,
            }),
        }
        last = x;
    }
    Ok(out)
}

/// The ego lane's two markings: the nearest marking on each side of the camera that is not a
/// seam in the lane itself (|X| >= 0.3 camera heights) and carries at least 5 % of the
/// longest marking's length.
pub fn ego_markings(markings: &[MarkingLine]) -> Option<(MarkingLine, MarkingLine)> {
    let longest = markings.iter().map(|m| m.length_px).fold(0.0, f64::max);
    let strong = |m: &&MarkingLine| m.length_px >= 0.05 * longest;
    let left = markings
        .iter()
        .filter(strong)
        .filter(|m| m.x_over_h <= -0.3)
        .max_by(|a, b| a.x_over_h.total_cmp(&b.x_over_h))?;
    let right = markings
        .iter()
        .filter(strong)
        .filter(|m| m.x_over_h >= 0.3)
        .min_by(|a, b| a.x_over_h.total_cmp(&b.x_over_h))?;
    Some((*left, *right))
}

/// The camera height from a known lane width over frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HeightEstimate {
    /// Metres: the mean over the frames kept.
    pub height: f64,
    /// Standard deviation over the frames kept (None for a single frame).
    pub spread: Option<f64>,
    pub frames_used: usize,
    /// Frames that showed both ego markings.
    pub frames_with_lane: usize,
    pub lane_width: f64,
}

/// Which values lie within `k` robust standard deviations (1.4826 MAD, at least `floor`) of
/// the median.
pub fn robust_inliers(values: &[f64], k: f64, floor: f64) -> Vec<bool> {
    if values.is_empty() {
        return Vec::new();
    }
    let med = median(values);
    let dev: Vec<f64> = values.iter().map(|v| (v - med).abs()).collect();
    let sigma = (1.4826 * median(&dev)).max(floor);
    values
        .iter()
        .map(|v| (v - med).abs() <= k * sigma)
        .collect()
}

pub fn median(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The camera height from the ego lane's width: each frame's two ego markings (centre to
/// centre, see [`ego_markings`]) are `lane_width` metres apart, so `h = lane_width / (x_right
/// - x_left)` in camera heights; frames beyond 3 robust deviations (at least 1 %) are dropped.
pub fn height_from_lane_width(
    frames: &[LineSet],
    cal: &Calibration,
    lane_width: f64,
) -> Result<HeightEstimate> {
    if !(lane_width.is_finite() && lane_width > 0.0) {
        return Err(SceneError::param(
            "lane width",
            format!("{lane_width} m: must be a positive width"),
        )
        .into());
    }
    let mut hs = Vec::new();
    for f in frames {
        if let Some((l, r)) = ego_markings(&road_markings(&f.road, cal)?) {
            hs.push(lane_width / (r.x_over_h - l.x_over_h));
        }
    }
    if hs.is_empty() {
        return Err(SceneError::param(
            "lane width",
            format!(
                "no frame of {} shows both markings of the ego lane: give --height",
                frames.len()
            ),
        )
        .into());
    }
    let keep = robust_inliers(&hs, 3.0, 0.01 * median(&hs));
    let kept: Vec<f64> = hs
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(h, _)| *h)
        .collect();
    let ms = mean_std(&kept);
    Ok(HeightEstimate {
        height: ms.mean,
        spread: (kept.len() > 1).then_some(ms.std),
        frames_used: kept.len(),
        frames_with_lane: hs.len(),
        lane_width,
    })
}

// ---------------------------------------------------------------------------------------------
// Plausibility

/// Limits beyond which a calibration is refused unless forced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plausibility {
    pub max_roll_deg: f64,
    /// Horizontal field of view range, degrees.
    pub hfov_deg: [f64; 2],
    /// Largest angle between the road direction and the optical axis, degrees.
    pub max_road_off_axis_deg: f64,
    /// Largest per-frame standard deviation of roll, tilt or pan, degrees.
    pub max_spread_deg: f64,
}

impl Default for Plausibility {
    fn default() -> Self {
        Self {
            max_roll_deg: 10.0,
            hfov_deg: [10.0, 150.0],
            max_road_off_axis_deg: 30.0,
            max_spread_deg: 2.0,
        }
    }
}

/// The horizontal field of view (degrees) of a focal length for an image width.
pub fn hfov_deg(focal: f64, width: u32) -> f64 {
    2.0 * (0.5 * width as f64 / focal).atan().to_degrees()
}

/// The focal length (pixels) of a horizontal field of view for an image width.
pub fn focal_from_hfov(hfov_deg: f64, width: u32) -> Result<f64> {
    if !(hfov_deg.is_finite() && hfov_deg > 0.0 && hfov_deg < 180.0) {
        return Err(SceneError::param(
            "horizontal field of view",
            format!("{hfov_deg} deg: must lie strictly between 0 and 180"),
        )
        .into());
    }
    if width == 0 {
        return Err(SceneError::param("image width", "zero").into());
    }
    Ok(0.5 * width as f64 / (0.5 * hfov_deg.to_radians()).tan())
}

/// Refuses a calibration no road camera has, saying why and what to give instead: a roll
/// beyond the limit, a measured focal length outside the field-of-view range, a road direction
/// far off the optical axis, or frames that disagree (`per_frame`, from 3 frames on).
pub fn check_plausible(
    cal: &Calibration,
    image_width: u32,
    provenance: &Provenance,
    per_frame: Option<&CalibrationStats>,
    limits: &Plausibility,
) -> Result<()> {
    let refuse = |what: String, advice: &str| -> Result<()> {
        Err(SceneError::Implausible {
            what,
            advice: advice.to_string(),
        }
        .into())
    };
    // With the focal length measured, the vertical vanishing point sets both it and the roll,
    // so a given roll alone cannot stand in for the verticals: the focal length must be given.
    let focal_measured = provenance.focal == Source::Measured;
    const GIVE_FOCAL: &str = "give the focal length (--focal PX, --hfov-deg DEG or --intrinsics \
        camera.json): the road's vanishing point then gives tilt and pan, and a level camera \
        needs no vertical edges (--roll-deg 0)";
    let roll = cal.pose.roll.to_degrees();
    if roll.abs() > limits.max_roll_deg {
        return refuse(
            format!(
                "roll {roll:.2} deg ({}) is beyond {} deg",
                provenance.roll_note, limits.max_roll_deg
            ),
            if focal_measured {
                GIVE_FOCAL
            } else {
                "give --roll-deg 0 for a level camera, or more frames with real vertical edges"
            },
        );
    }
    let fov = hfov_deg(cal.focal, image_width);
    if provenance.focal == Source::Measured
        && !(limits.hfov_deg[0]..=limits.hfov_deg[1]).contains(&fov)
    {
        return refuse(
            format!(
                "focal length {:.1} px ({}) is a {fov:.1} deg field of view across {image_width} px, outside {}..{} deg",
                cal.focal, provenance.focal_note, limits.hfov_deg[0], limits.hfov_deg[1]
            ),
            "give the focal length: --intrinsics camera.json (a checkerboard), --focal PX or --hfov-deg DEG",
        );
    }
    let off_axis = cal.pose.tilt.cos() * cal.pose.pan.cos();
    let off_axis = off_axis.clamp(-1.0, 1.0).acos().to_degrees();
    if off_axis > limits.max_road_off_axis_deg {
        let [u, v] = cal.road_vp;
        return refuse(
            format!(
                "the road vanishing point ({u:.1}, {v:.1}) is {off_axis:.1} deg from the optical axis (more than {})",
                limits.max_road_off_axis_deg
            ),
            "check that the road lines are lane markings of a road-facing camera, or give the principal point",
        );
    }
    if let Some(s) = per_frame {
        if s.frames >= 3 {
            for (name, m, measured) in [
                ("roll", s.roll_deg, provenance.roll == Source::Measured),
                ("tilt", s.tilt_deg, true),
                ("pan", s.pan_deg, true),
            ] {
                if measured && m.std > limits.max_spread_deg {
                    return refuse(
                        format!(
                            "the {} frames disagree: {name} {:.2} +/- {:.2} deg per frame",
                            s.frames, m.mean, m.std
                        ),
                        if focal_measured {
                            GIVE_FOCAL
                        } else {
                            "use more or straighter frames, or give --roll-deg 0 when the roll is what scatters"
                        },
                    );
                }
            }
        }
    }
    Ok(())
}

/// The vertical vanishing point; with the focal length known, lines that are parallel in the
/// image (a level camera) are accepted too: only the direction is needed then, and the point is
/// placed at a numerically infinite distance along the lines' mean direction.
pub fn vertical_point(
    segs: &[Segment],
    est: &Estimator,
    kind: &'static str,
    principal_point: (f64, f64),
    known_focal: Option<f64>,
) -> Result<(f64, f64)> {
    match vanishing_point(segs, est, kind) {
        Ok(v) => Ok((v.u, v.v)),
        Err(Error::Scene(SceneError::ParallelLines { .. })) if known_focal.is_some() => {
            let (mut dx, mut dy) = (0.0, 0.0);
            for s in segs {
                // Every direction pointing up the image, weighted by its length.
                let (mut x, mut y) = (s[2] - s[0], s[3] - s[1]);
                if y > 0.0 {
                    (x, y) = (-x, -y);
                }
                dx += x;
                dy += y;
            }
            let n = dx.hypot(dy);
            if n.is_nan() || n <= 0.0 {
                return Err(SceneError::DegenerateLine { kind, index: 0 }.into());
            }
            Ok((
                principal_point.0 + 1e12 * dx / n,
                principal_point.1 + 1e12 * dy / n,
            ))
        }
        Err(e) => Err(e),
    }
}

/// Mean and standard deviation of a parameter over frames.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    pub mean: f64,
    pub std: f64,
}

/// Per-frame spread of a calibration (the paper's table 1): focal length in pixels and the
/// angles in degrees.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationStats {
    pub frames: usize,
    pub focal: MeanStd,
    pub roll_deg: MeanStd,
    pub tilt_deg: MeanStd,
    pub pan_deg: MeanStd,
}

pub fn mean_std(v: &[f64]) -> MeanStd {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    MeanStd {
        mean,
        std: var.sqrt(),
    }
}

pub fn statistics(cals: &[Calibration]) -> Result<CalibrationStats> {
    if cals.is_empty() {
        return Err(SceneError::NoFrames.into());
    }
    let pick = |g: &dyn Fn(&Calibration) -> f64| mean_std(&cals.iter().map(g).collect::<Vec<_>>());
    Ok(CalibrationStats {
        frames: cals.len(),
        focal: pick(&|c| c.focal),
        roll_deg: pick(&|c| c.pose.roll.to_degrees()),
        tilt_deg: pick(&|c| c.pose.tilt.to_degrees()),
        pan_deg: pick(&|c| c.pose.pan.to_degrees()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_vanishing_points_give_the_exact_camera() {
        for &(f, r, t, p) in &[(2244.18, -1.899, -0.672, 2.424), (700.0, 1.0, 8.0, -3.0)] {
            let pose = Pose::from_degrees(r, t, p, 1.28);
            let cam = RoadCamera::pinhole(f, 320.0, 240.0, pose).unwrap();
            let road = cam.project_ideal(Vector3::new(0.0, 1e12, 1.28)).unwrap();
            let up = cam.rotation * Vector3::new(0.0, 0.0, 1.0);
            let k = cam.k_matrix() * up;
            let vert = (k.x / k.z, k.y / k.z);
            let c = calibrate(road, vert, (320.0, 240.0), 1.28, None).unwrap();
            assert!((c.focal - f).abs() < 1e-6 * f, "{} vs {f}", c.focal);
            let [rr, tt, pp] = c.pose.degrees();
            assert!((rr - r).abs() < 1e-6 && (tt - t).abs() < 1e-6 && (pp - p).abs() < 1e-6);
        }
    }

    #[test]
    fn inconsistent_points_have_no_focal_length() {
        // Both points on the same side of the principal point: a1 a2 + b1 b2 > 0.
        let e = calibrate((330.0, 200.0), (340.0, -5000.0), (320.0, 240.0), 1.2, None).unwrap_err();
        assert!(
            e.to_string().contains("no real focal") || e.to_string().contains("real focal"),
            "{e}"
        );
    }
}

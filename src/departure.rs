//! Lane departure per frame: lane width, the car's offset from the lane centre, the distance
//! from each side of the car to each line, the time to line crossing, the road's curvature and
//! a departure warning with hysteresis and a minimum duration.
//!
//! Input per frame: the ego lane's left and right lines as metric fits `x = a·y² + b·y + c`
//! (x metres right of the car's centre line, y metres ahead of the camera; see
//! `docs/conventions.md`), each absent when the lane finder lost it. A line is the marking's
//! centre line (the fit of its paint). Everything is evaluated at `y = look_ahead_m` (0: where
//! the car is).
//!
//! Signs: `lateral_offset_m > 0` means the car is right of the lane centre; `left_m` and
//! `right_m` are negative when that side of the car is over the line; `curvature_per_m > 0`
//! means the lane bends to the right.
//!
//! # Warning
//! A side is *in departure* when its distance is at most `warn_distance_m` (or, with
//! `tlc_warn_s`, when the time to crossing that line is below it). A departure lasting
//! `confirm_s` fires the warning; it is released once the distance exceeds
//! `warn_distance_m + release_margin_m` (hysteresis) and the warning has been shown for at
//! least `min_warning_s`. A line missing from the input keeps a shown warning until its
//! minimum duration has passed.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Half the car's width, metres (as `measure --half-width`): a 1.8 m wide car.
pub const DEFAULT_HALF_WIDTH_M: f64 = 0.9;

/// Samples kept for the offset's rate, at most (the window in seconds bounds it first).
const MAX_RATE_SAMPLES: usize = 256;

/// Which side a warning is for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Warning {
    #[default]
    None,
    Left,
    Right,
}

/// Thresholds of the tracker (all documented in the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DepartureOptions {
    /// Half the car's width, metres.
    pub half_width_m: f64,
    /// Where along the lane the lines are evaluated, metres ahead of the camera.
    pub look_ahead_m: f64,
    /// A side closer to its line than this (metres; negative: already over it) is departing.
    pub warn_distance_m: f64,
    /// Hysteresis: a warning ends only when the distance exceeds `warn_distance_m` by this.
    pub release_margin_m: f64,
    /// A warning, once shown, lasts at least this long (seconds).
    pub min_warning_s: f64,
    /// A departure must last this long before the warning fires (seconds; 0: at once).
    pub confirm_s: f64,
    /// Also warn when the time to crossing a line is below this (seconds); `None`: distance only.
    pub tlc_warn_s: Option<f64>,
    /// The offset's rate is the least-squares slope over this window (seconds).
    pub rate_window_s: f64,
    /// With one line seen, the lane width of an earlier frame is used for this long (seconds).
    pub width_hold_s: f64,
    /// A lane straighter than this radius (metres) reports no radius.
    pub max_radius_m: f64,
}

impl Default for DepartureOptions {
    fn default() -> Self {
        Self {
            half_width_m: DEFAULT_HALF_WIDTH_M,
            look_ahead_m: 0.0,
            warn_distance_m: 0.0,
            release_margin_m: 0.03,
            min_warning_s: 0.3,
            confirm_s: 0.0,
            tlc_warn_s: None,
            rate_window_s: 0.4,
            width_hold_s: 2.0,
            max_radius_m: 100_000.0,
        }
    }
}

impl DepartureOptions {
    pub fn validate(&self) -> Result<()> {
        let nonneg = [
            ("half width", self.half_width_m),
            ("look-ahead", self.look_ahead_m),
            ("release margin", self.release_margin_m),
            ("minimum warning duration", self.min_warning_s),
            ("confirmation time", self.confirm_s),
            ("lane width hold time", self.width_hold_s),
        ];
        for (name, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::param(name, format!("{v}: must be finite and >= 0")));
            }
        }
        if !self.warn_distance_m.is_finite() {
            return Err(Error::param("warning distance", "must be finite"));
        }
        for (name, v) in [
            ("rate window", self.rate_window_s),
            ("maximum radius", self.max_radius_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::param(name, format!("{v}: must be positive")));
            }
        }
        if let Some(v) = self.tlc_warn_s {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::param(
                    "time-to-crossing threshold",
                    "must be positive",
                ));
            }
        }
        Ok(())
    }
}

/// One frame's lane departure measures; `None` where the lines seen do not give it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DepartureRecord {
    /// Frame time, seconds.
    pub t: f64,
    /// Right line minus left line at the look-ahead, metres.
    pub lane_width_m: Option<f64>,
    /// True when the width (and so the unseen line) comes from an earlier frame.
    pub lane_width_held: bool,
    /// Car centre right of the lane centre, metres.
    pub lateral_offset_m: Option<f64>,
    /// Car's left side to the left line, metres (negative: over it).
    pub left_m: Option<f64>,
    /// Car's right side to the right line, metres (negative: over it).
    pub right_m: Option<f64>,
    /// Smoothed rate of the offset, m/s (positive: drifting right).
    pub lateral_speed_mps: Option<f64>,
    /// Time until a side reaches the line it drifts towards, seconds (0 when over it; `None`
    /// when drifting away or the rate is unknown).
    pub time_to_crossing_s: Option<f64>,
    /// Signed curvature, 1/m (positive: bends right), the mean of the lines seen.
    pub curvature_per_m: Option<f64>,
    /// `1 / |curvature|`, metres; `None` when straighter than `max_radius_m` or unknown.
    pub curvature_radius_m: Option<f64>,
    pub warning: Warning,
}

/// One frame's input: the ego lane's lines as metric fits (or `None`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaneLines {
    pub left: Option<[f64; 3]>,
    pub right: Option<[f64; 3]>,
}

/// Position `x` and signed curvature of a fit at `y`.
pub fn evaluate_fit(fit: &[f64; 3], y: f64) -> (f64, f64) {
    let [a, b, c] = *fit;
    let x = a * y * y + b * y + c;
    let slope = 2.0 * a * y + b;
    (x, 2.0 * a / (1.0 + slope * slope).powf(1.5))
}

/// The per-frame tracker (frames in time order).
#[derive(Debug)]
pub struct DepartureTracker {
    options: DepartureOptions,
    history: VecDeque<(f64, f64)>,
    last_t: Option<f64>,
    width: Option<(f64, f64)>,
    warning: Warning,
    warning_since: f64,
    candidate: Option<(Warning, f64)>,
}

impl DepartureTracker {
    pub fn new(options: DepartureOptions) -> Result<Self> {
        options.validate()?;
        Ok(Self {
            options,
            history: VecDeque::new(),
            last_t: None,
            width: None,
            warning: Warning::None,
            warning_since: 0.0,
            candidate: None,
        })
    }

    pub fn options(&self) -> &DepartureOptions {
        &self.options
    }

    /// Measures one frame at time `t` (seconds). A time not after the previous frame's resets
    /// the offset's rate history (and the warning's timers restart from it).
    pub fn update(&mut self, t: f64, lines: LaneLines) -> Result<DepartureRecord> {
        if !t.is_finite() {
            return Err(Error::param("frame time", format!("{t} is not finite")));
        }
        for fit in [lines.left, lines.right].into_iter().flatten() {
            if fit.iter().any(|v| !v.is_finite()) {
                return Err(Error::param("lane fit", "coefficients must be finite"));
            }
        }
        if self.last_t.is_some_and(|p| t <= p) {
            self.history.clear();
            self.candidate = None;
            self.warning_since = self.warning_since.min(t);
        }
        self.last_t = Some(t);
        let o = self.options;
        let y = o.look_ahead_m;
        let left = lines.left.map(|f| evaluate_fit(&f, y));
        let right = lines.right.map(|f| evaluate_fit(&f, y));
        // Lane width: measured with both lines, else held from a recent frame.
        let held_width = self
            .width
            .filter(|(since, _)| t - since <= o.width_hold_s)
            .map(|(_, w)| w);
        let (xl, xr, width, width_held) = match (left, right) {
            (Some((l, _)), Some((r, _))) => {
                self.width = Some((t, r - l));
                (Some(l), Some(r), Some(r - l), false)
            }
            (Some((l, _)), None) => match held_width {
                Some(w) => (Some(l), Some(l + w), Some(w), true),
                None => (Some(l), None, None, false),
            },
            (None, Some((r, _))) => match held_width {
                Some(w) => (Some(r - w), Some(r), Some(w), true),
                None => (None, Some(r), None, false),
            },
            (None, None) => (None, None, None, false),
        };
        let hw = o.half_width_m;
        let left_m = xl.map(|l| -hw - l);
        let right_m = xr.map(|r| r - hw);
        let offset = match (xl, xr) {
            (Some(l), Some(r)) => Some(-0.5 * (l + r)),
            _ => None,
        };
        let speed = match offset {
            Some(off) => {
                self.history.push_back((t, off));
                while self.history.len() > MAX_RATE_SAMPLES
                    || self
                        .history
                        .front()
                        .is_some_and(|(t0, _)| t - t0 > o.rate_window_s + 1e-9)
                {
                    self.history.pop_front();
                }
                slope(&self.history)
            }
            None => {
                self.history.clear();
                None
            }
        };
        let tlc_left = match (left_m, speed) {
            (Some(d), _) if d <= 0.0 => Some(0.0),
            (Some(d), Some(v)) if v < 0.0 => Some(d / -v),
            _ => None,
        };
        let tlc_right = match (right_m, speed) {
            (Some(d), _) if d <= 0.0 => Some(0.0),
            (Some(d), Some(v)) if v > 0.0 => Some(d / v),
            _ => None,
        };
        let tlc = match (tlc_left, tlc_right) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        let curvatures: Vec<f64> = [left, right].iter().flatten().map(|p| p.1).collect();
        let curvature = (!curvatures.is_empty())
            .then(|| curvatures.iter().sum::<f64>() / curvatures.len() as f64);
        let radius = curvature
            .filter(|k| k.abs() * o.max_radius_m > 1.0)
            .map(|k| 1.0 / k.abs());
        let warning = self.update_warning(t, left_m, right_m, tlc_left, tlc_right);
        Ok(DepartureRecord {
            t,
            lane_width_m: width,
            lane_width_held: width_held,
            lateral_offset_m: offset,
            left_m,
            right_m,
            lateral_speed_mps: speed,
            time_to_crossing_s: tlc,
            curvature_per_m: curvature,
            curvature_radius_m: radius,
            warning,
        })
    }

    fn update_warning(
        &mut self,
        t: f64,
        left_m: Option<f64>,
        right_m: Option<f64>,
        tlc_left: Option<f64>,
        tlc_right: Option<f64>,
    ) -> Warning {
        let o = self.options;
        let departing = |d: Option<f64>, tlc: Option<f64>| {
            d.is_some_and(|d| d <= o.warn_distance_m)
                || matches!((tlc, o.tlc_warn_s), (Some(a), Some(b)) if a < b)
        };
        let l = departing(left_m, tlc_left);
        let r = departing(right_m, tlc_right);
        let condition = match (l, r) {
            (true, true) => {
                if left_m.unwrap_or(f64::INFINITY) <= right_m.unwrap_or(f64::INFINITY) {
                    Warning::Left
                } else {
                    Warning::Right
                }
            }
            (true, false) => Warning::Left,
            (false, true) => Warning::Right,
            (false, false) => Warning::None,
        };
        // Fire (or switch sides) once a departure has lasted `confirm_s`.
        if condition != Warning::None && condition != self.warning {
            let since = match self.candidate {
                Some((side, since)) if side == condition => since,
                _ => t,
            };
            self.candidate = Some((condition, since));
            if t - since >= o.confirm_s - 1e-9 {
                self.warning = condition;
                self.warning_since = t;
                self.candidate = None;
            }
            return self.warning;
        }
        if condition == Warning::None {
            self.candidate = None;
        }
        // Release with hysteresis once shown long enough.
        if self.warning != Warning::None && t - self.warning_since >= o.min_warning_s - 1e-9 {
            let d = match self.warning {
                Warning::Left => left_m,
                _ => right_m,
            };
            let clear = d.is_none_or(|d| d > o.warn_distance_m + o.release_margin_m);
            if clear && condition == Warning::None {
                self.warning = Warning::None;
            }
        }
        self.warning
    }
}

/// Least-squares slope of (t, x) pairs; `None` with fewer than two distinct times.
fn slope(points: &VecDeque<(f64, f64)>) -> Option<f64> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let (mt, mx) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (t, x)| (a + t / n, b + x / n));
    let (mut stt, mut stx) = (0.0, 0.0);
    for (t, x) in points {
        stt += (t - mt) * (t - mt);
        stx += (t - mt) * (x - mx);
    }
    (stt > 1e-12).then(|| stx / stt)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(offset: f64) -> LaneLines {
        LaneLines {
            left: Some([0.0, 0.0, -1.8 - offset]),
            right: Some([0.0, 0.0, 1.8 - offset]),
        }
    }

    #[test]
    fn offsets_distances_and_rate() {
        let mut tr = DepartureTracker::new(DepartureOptions::default()).unwrap();
        let mut rec = None;
        for k in 0..10 {
            let t = k as f64 * 0.04;
            rec = Some(tr.update(t, lines(0.5 * t)).unwrap());
        }
        let rec = rec.unwrap();
        let off = 0.5 * 0.36;
        assert!((rec.lateral_offset_m.unwrap() - off).abs() < 1e-12);
        assert!((rec.left_m.unwrap() - (1.8 + off - 0.9)).abs() < 1e-12);
        assert!((rec.right_m.unwrap() - (1.8 - off - 0.9)).abs() < 1e-12);
        assert!((rec.lateral_speed_mps.unwrap() - 0.5).abs() < 1e-9);
        let tlc = rec.time_to_crossing_s.unwrap();
        assert!((tlc - (0.9 - off) / 0.5).abs() < 1e-9, "{tlc}");
        assert_eq!(rec.curvature_radius_m, None);
    }

    #[test]
    fn warning_fires_holds_and_releases_with_hysteresis() {
        let o = DepartureOptions {
            min_warning_s: 0.2,
            release_margin_m: 0.05,
            ..Default::default()
        };
        let mut tr = DepartureTracker::new(o).unwrap();
        // Right side reaches the line at offset 0.9.
        let offsets = [0.8, 0.89, 0.91, 0.95, 0.89, 0.87, 0.87, 0.87, 0.84, 0.8];
        let got: Vec<Warning> = offsets
            .iter()
            .enumerate()
            .map(|(k, &d)| tr.update(k as f64 * 0.1, lines(d)).unwrap().warning)
            .collect();
        use Warning::{None as N, Right as R};
        // Fires at 0.91; at 0.89 and 0.87 it is within the 5 cm margin; released at 0.84.
        assert_eq!(got, vec![N, N, R, R, R, R, R, R, N, N]);
    }

    #[test]
    fn one_line_uses_the_held_width() {
        let mut tr = DepartureTracker::new(DepartureOptions::default()).unwrap();
        tr.update(0.0, lines(0.2)).unwrap();
        let rec = tr
            .update(
                0.04,
                LaneLines {
                    left: Some([0.0, 0.0, -2.0]),
                    right: None,
                },
            )
            .unwrap();
        assert!(rec.lane_width_held);
        assert!((rec.lateral_offset_m.unwrap() - 0.2).abs() < 1e-12);
        assert!((rec.right_m.unwrap() - 0.7).abs() < 1e-12);
    }
}

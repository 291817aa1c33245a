//! Lane finding in the bird's-eye view: the two ego-lane lines of each frame from the compacted
//! feature pixels of the `lane_features` stage (packed `x | y << 16`, as `edge_list` lists them).
//!
//! Per frame ([`LaneFinder::process`]):
//! 1. **Bases.** A column histogram of the features in the lower part of the view, smoothed; the
//!    left and right bases are local peaks on either side of the car's column, each within the
//!    widest plausible lane of it, chosen as the strongest *pair* whose spacing is a plausible
//!    lane width (so the ego lane's own lines win over a stronger road edge or a neighbour's line).
//! 2. **Sliding windows** (count, margin and minimum points from [`LaneFinderConfig`]) from each
//!    base upwards, recentred on the mean of the points they hold (keeping the last shift through
//!    empty windows, so a dashed line on a curve is followed).
//! 3. **Fit** `x = a·y² + b·y + c` per line by least squares in bird's-eye pixels, then two
//!    passes dropping outliers (beyond three robust deviations, from the median residual);
//!    linear when the points span too few rows for a curvature; the line is **missing** (`None`)
//!    when it has too few points or spans too few rows. With both lines found, they are refitted
//!    **together with one shared curvature** `a` (each keeps its own `b` and `c`): a solid line's
//!    many points carry the curvature that a dashed line's few dashes cannot. The same fit in
//!    road metres (`x` right of the car's centre line, `y` ahead, as in `scene` and
//!    docs/conventions.md) follows exactly from the [`BevGeometry`].
//! 4. On the next frame, a **search around the predicted fit** (a band of the window margin).
//!    **Sanity checks**: lane width at the car, parallelism (spread of the width over the view),
//!    curvature agreement. When the search around the previous fit fails one (or loses a line),
//!    the frame is searched afresh with windows. Fits found around a previous fit that passed are
//!    **smoothed** by an alpha-beta tracker per coefficient (gain `1 - smoothing`, see
//!    [`LaneFinderConfig::smoothing`]), which follows a steady drift or a curve coming in
//!    without the lag of an exponential average. Fits that fail a check are still reported,
//!    with the failed checks named and half the confidence, and the next frame starts from
//!    windows.
//! 5. **Confidence** per line: the share of its windows holding enough points times
//!    `1 / (1 + (rms / (margin / 4))²)` with `rms` the fit's residual in pixels.
//!
//! At most [`MAX_FEATURE_POINTS`] points a frame (64 KiB read back): a frame with more is not
//! fitted (both lines missing, [`LaneFrame::overflow`] set, the tracker reset), because any
//! subset the GPU could return would depend on its append order and break determinism.

mod finder;
mod fit;
pub mod overlay;

pub use finder::LaneFinder;
pub use fit::{eval, fit_to_metres};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// How far around a vehicle's box (source pixels) feature points count as hidden by it.
pub const OCCLUSION_MARGIN_PX: f64 = 5.0;

/// Drops the feature points (packed `x | y << 16`) that the camera sees on or right beside a
/// vehicle's box (`[x, y, w, h]` in recorded pixels, grown by `margin_px`): paint partly
/// hidden by a vehicle leaves a narrowed stripe whose centre is not the line's, which would
/// bend the fit where the vehicle ends it. `bev_to_source` maps bird's-eye pixels to
/// undistorted source pixels; `lens` distorts them as recorded (`None`: no distortion).
pub fn drop_occluded(
    points: &mut Vec<u32>,
    boxes: &[[f64; 4]],
    bev_to_source: &[[f64; 3]; 3],
    lens: Option<&crate::camera::Lens>,
    margin_px: f64,
) {
    if boxes.is_empty() {
        return;
    }
    points.retain(|&p| {
        let (x, y) = crate::stages::edge_list::unpack(p);
        let Some([u, v]) = crate::calib::homography::apply(bev_to_source, [x as f64, y as f64])
        else {
            return true;
        };
        let (u, v) = lens.map_or((u, v), |l| l.distort_pixel(u, v));
        !boxes.iter().any(|b| {
            u >= b[0] - margin_px
                && u <= b[0] + b[2] + margin_px
                && v >= b[1] - margin_px
                && v <= b[1] + b[3] + margin_px
        })
    });
}

/// Most feature points one frame may hand the lane finder (4 bytes each: 64 KiB).
pub const MAX_FEATURE_POINTS: usize = 16384;

/// Radii above this are reported as this (a straight road).
pub const MAX_RADIUS_M: f64 = 100_000.0;

/// How bird's-eye pixels map to the road. Pixel centres sit at integer coordinates; column `i`
/// is `(i - car_column) · metres_per_px_x` metres right of the car's centre line and row `j` is
/// `(car_row - j) · metres_per_px_y` metres ahead of the car (rows grow towards the car).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BevGeometry {
    pub width: u32,
    pub height: u32,
    pub metres_per_px_x: f64,
    pub metres_per_px_y: f64,
    /// The column of the car's centre line (fractional allowed).
    pub car_column: f64,
    /// The row of the car (its reference point, e.g. the front bumper); `height - 0.5` when
    /// the view's bottom edge is taken as the car, larger when the view starts ahead of it.
    pub car_row: f64,
}

impl BevGeometry {
    pub fn new(
        width: u32,
        height: u32,
        metres_per_px_x: f64,
        metres_per_px_y: f64,
        car_column: f64,
        car_row: f64,
    ) -> Result<Self> {
        crate::frame::check_size(width, height)?;
        for (name, v) in [
            ("bev metres_per_px_x", metres_per_px_x),
            ("bev metres_per_px_y", metres_per_px_y),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::param(name, format!("{v} (must be finite and > 0)")));
            }
        }
        for (name, v) in [("bev car_column", car_column), ("bev car_row", car_row)] {
            if !v.is_finite() {
                return Err(Error::param(name, format!("{v} (must be finite)")));
            }
        }
        Ok(Self {
            width,
            height,
            metres_per_px_x,
            metres_per_px_y,
            car_column,
            car_row,
        })
    }

    /// The geometry of `RoadCamera::birds_eye_homography(rect, width, height)`: pixel (i, j)
    /// covers X = x0 + (i + 0.5)(x1 - x0)/W, Y = y1 - (j + 0.5)(y1 - y0)/H.
    pub fn from_road_rect(
        rect: &crate::scene::pose::RoadRect,
        width: u32,
        height: u32,
    ) -> Result<Self> {
        rect.validate()?;
        let sx = (rect.x1 - rect.x0) / width as f64;
        let sy = (rect.y1 - rect.y0) / height as f64;
        Self::new(
            width,
            height,
            sx,
            sy,
            -rect.x0 / sx - 0.5,
            rect.y1 / sy - 0.5,
        )
    }

    /// Metres right of the car's centre line of a (fractional) column.
    pub fn x_m(&self, column: f64) -> f64 {
        (column - self.car_column) * self.metres_per_px_x
    }

    /// Metres ahead of the car of a (fractional) row.
    pub fn y_m(&self, row: f64) -> f64 {
        (self.car_row - row) * self.metres_per_px_y
    }

    pub fn column(&self, x_m: f64) -> f64 {
        self.car_column + x_m / self.metres_per_px_x
    }

    pub fn row(&self, y_m: f64) -> f64 {
        self.car_row - y_m / self.metres_per_px_y
    }
}

/// Parameters of the lane finder. Build with [`LaneFinderConfig::default`] and adjust, then
/// [`LaneFinderConfig::check`] (the finder checks it when built).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LaneFinderConfig {
    /// Sliding windows per line, bottom to top of the view.
    pub windows: u32,
    /// Half-width of a window, and of the band searched around a previous fit (metres).
    pub margin_m: f64,
    /// A window recentres only on at least this many points.
    pub min_window_points: u32,
    /// A line needs at least this many points, ...
    pub min_line_points: u32,
    /// ... spanning at least this share of the view's rows (else it is missing) ...
    pub min_span: f64,
    /// ... and this share for a quadratic fit (a linear one below), ...
    pub quadratic_span: f64,
    /// ... which must lower the rms residual by this much (pixels) over the linear fit.
    pub quadratic_gain_px: f64,
    /// The histogram counts the lowest share of rows.
    pub histogram_share: f64,
    /// Width of the histogram's box smoothing (metres).
    pub histogram_smoothing_m: f64,
    /// Plausible lane widths (metres) ...
    pub lane_width_min_m: f64,
    pub lane_width_max_m: f64,
    /// ... and the most likely one (base pairs spaced so are preferred).
    pub lane_width_nominal_m: f64,
    /// Largest spread of the lane width over the view (metres) for the lines to be parallel.
    pub parallel_tolerance_m: f64,
    /// Largest difference of the two lines' curvatures at the car (1/m).
    pub curvature_tolerance_per_m: f64,
    /// Temporal smoothing, 0 (none) to below 1: the alpha-beta tracker's position gain is
    /// `1 - smoothing` and its rate gain the critically damped `α²/(2 - α)`.
    pub smoothing: f64,
    /// Frames with more feature points are not fitted.
    pub max_points: usize,
}

impl Default for LaneFinderConfig {
    fn default() -> Self {
        Self {
            windows: 9,
            margin_m: 0.5,
            min_window_points: 8,
            min_line_points: 30,
            min_span: 0.15,
            quadratic_span: 0.45,
            quadratic_gain_px: 0.5,
            histogram_share: 0.5,
            histogram_smoothing_m: 0.3,
            lane_width_min_m: 2.5,
            lane_width_max_m: 4.8,
            lane_width_nominal_m: 3.6,
            parallel_tolerance_m: 0.7,
            curvature_tolerance_per_m: 0.004,
            smoothing: 0.4,
            max_points: MAX_FEATURE_POINTS,
        }
    }
}

impl LaneFinderConfig {
    pub fn check(&self) -> Result<()> {
        let positive = |name: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::param(name, format!("{v} (must be finite and > 0)")))
            }
        };
        let share = |name: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 && v <= 1.0 {
                Ok(())
            } else {
                Err(Error::param(name, format!("{v} (must be in (0, 1])")))
            }
        };
        if self.windows == 0 || self.windows > 64 {
            return Err(Error::param(
                "lane windows",
                format!("{} (must be 1..=64)", self.windows),
            ));
        }
        positive("lane margin_m", self.margin_m)?;
        if !(self.quadratic_gain_px.is_finite() && self.quadratic_gain_px >= 0.0) {
            return Err(Error::param(
                "lane quadratic_gain_px",
                format!("{} (must be finite and >= 0)", self.quadratic_gain_px),
            ));
        }
        positive("lane histogram_smoothing_m", self.histogram_smoothing_m)?;
        positive("lane parallel_tolerance_m", self.parallel_tolerance_m)?;
        positive(
            "lane curvature_tolerance_per_m",
            self.curvature_tolerance_per_m,
        )?;
        positive("lane lane_width_min_m", self.lane_width_min_m)?;
        share("lane min_span", self.min_span)?;
        share("lane quadratic_span", self.quadratic_span)?;
        share("lane histogram_share", self.histogram_share)?;
        if !(self.lane_width_max_m.is_finite() && self.lane_width_max_m > self.lane_width_min_m) {
            return Err(Error::param(
                "lane lane_width_max_m",
                format!(
                    "{} (must be finite and above lane_width_min_m {})",
                    self.lane_width_max_m, self.lane_width_min_m
                ),
            ));
        }
        if !(self.lane_width_nominal_m > self.lane_width_min_m
            && self.lane_width_nominal_m < self.lane_width_max_m)
        {
            return Err(Error::param(
                "lane lane_width_nominal_m",
                format!(
                    "{} (must lie strictly between lane_width_min_m and lane_width_max_m)",
                    self.lane_width_nominal_m
                ),
            ));
        }
        if !(self.smoothing.is_finite() && (0.0..1.0).contains(&self.smoothing)) {
            return Err(Error::param(
                "lane smoothing",
                format!("{} (must be in [0, 1))", self.smoothing),
            ));
        }
        if self.min_line_points < 3 {
            return Err(Error::param(
                "lane min_line_points",
                format!("{} (a fit needs at least 3)", self.min_line_points),
            ));
        }
        if self.max_points == 0 || self.max_points > MAX_FEATURE_POINTS {
            return Err(Error::param(
                "lane max_points",
                format!("{} (must be 1..={MAX_FEATURE_POINTS})", self.max_points),
            ));
        }
        Ok(())
    }
}

/// A search window (half-open pixel rectangle) and the feature points it held.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SearchWindow {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
    pub points: u32,
}

/// One lane line of a frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LaneLine {
    /// `[a, b, c]` of `x = a·y² + b·y + c`, bird's-eye pixels (x column, y row).
    pub fit_px: [f64; 3],
    /// `[a, b, c]` of `x = a·y² + b·y + c` in road metres (x right of the car's centre line,
    /// y ahead of the car).
    pub fit_m: [f64; 3],
    /// Feature points the fit used.
    pub points: usize,
    /// 0..=1, see the module docs.
    pub confidence: f64,
    /// The windows searched (along the previous fit when the search was around it).
    pub windows: Vec<SearchWindow>,
}

impl LaneLine {
    /// Column of the line at a (fractional) row.
    pub fn x_px(&self, row: f64) -> f64 {
        eval(&self.fit_px, row)
    }

    /// Metres right of the car's centre line at `y_m` metres ahead.
    pub fn x_m(&self, y_m: f64) -> f64 {
        eval(&self.fit_m, y_m)
    }

    /// Signed curvature at `y_m` ahead (1/m, positive when the line bends to the right).
    pub fn curvature_per_m(&self, y_m: f64) -> f64 {
        let [a, b, _] = self.fit_m;
        let slope = 2.0 * a * y_m + b;
        2.0 * a / (1.0 + slope * slope).powf(1.5)
    }
}

/// How a frame's lines were searched.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SearchMode {
    /// Histogram bases and sliding windows.
    Windows,
    /// A band around the previous frame's fits.
    AroundPrevious,
}

/// A sanity check on the pair of lines.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SanityCheck {
    /// Lane width at the car outside the plausible range.
    LaneWidth,
    /// The width varies over the view by more than the tolerance.
    Parallel,
    /// The lines' curvatures disagree.
    Curvature,
    /// A line found on the previous frame is missing (only for the search around it).
    LostLine,
}

/// The sanity checks a frame failed.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Sanity {
    /// Checks the reported lines fail (empty when they pass or a line is missing).
    pub failed: Vec<SanityCheck>,
    /// Checks the search around the previous fit failed, which made this frame search afresh
    /// with windows (empty when there was no such search or it passed).
    pub around_previous_failed: Vec<SanityCheck>,
}

impl Sanity {
    /// No check failed on this frame, in either search.
    pub fn clean(&self) -> bool {
        self.failed.is_empty() && self.around_previous_failed.is_empty()
    }
}

/// The lanes of one frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LaneFrame {
    pub left: Option<LaneLine>,
    pub right: Option<LaneLine>,
    /// Distance between the lines at the car (metres), with both lines.
    pub lane_width_m: Option<f64>,
    /// Radius of curvature at the car (metres, at most [`MAX_RADIUS_M`]): of the mean of both
    /// fits, or of the one line found.
    pub curvature_radius_m: Option<f64>,
    pub search: SearchMode,
    pub sanity: Sanity,
    /// The number of feature points when it exceeded the cap (the frame was not fitted).
    pub overflow: Option<usize>,
}

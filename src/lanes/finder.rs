//! The lane finder: bases, sliding windows, search around the previous fit, sanity checks and
//! smoothing (see the module docs of `lanes`).

use super::fit::{fit_to_metres, least_squares, rms, shared_curvature};
use super::{
    BevGeometry, LaneFinderConfig, LaneFrame, LaneLine, Sanity, SanityCheck, SearchMode,
    SearchWindow, MAX_RADIUS_M,
};
use crate::error::{Error, Result};
use crate::stages::edge_list::unpack;

/// Feature points bucketed by row, sorted by column within a row: the order the points came in
/// (the GPU appends in any order) cannot change a result.
struct Rows {
    start: Vec<usize>,
    xs: Vec<u32>,
}

impl Rows {
    fn new(points: &[u32], g: &BevGeometry) -> Result<Self> {
        let h = g.height as usize;
        let mut start = vec![0usize; h + 1];
        for &p in points {
            let (x, y) = unpack(p);
            if x >= g.width || y >= g.height {
                return Err(Error::param(
                    "lane feature points",
                    format!(
                        "point ({x}, {y}) lies outside the {}x{} bird's-eye view",
                        g.width, g.height
                    ),
                ));
            }
            start[y as usize + 1] += 1;
        }
        for y in 0..h {
            start[y + 1] += start[y];
        }
        let mut fill = start.clone();
        let mut xs = vec![0u32; points.len()];
        for &p in points {
            let (x, y) = unpack(p);
            xs[fill[y as usize]] = x;
            fill[y as usize] += 1;
        }
        for y in 0..h {
            xs[start[y]..start[y + 1]].sort_unstable();
        }
        Ok(Self { start, xs })
    }

    /// Columns of row `y` in `[x0, x1)`.
    fn span(&self, y: u32, x0: u32, x1: u32) -> &[u32] {
        let row = &self.xs[self.start[y as usize]..self.start[y as usize + 1]];
        let a = row.partition_point(|&x| x < x0);
        let b = row.partition_point(|&x| x < x1);
        &row[a..b.max(a)]
    }
}

/// The points and windows one line's search collected.
struct Candidate {
    points: Vec<(f64, f64)>,
    windows: Vec<SearchWindow>,
}

/// Outlier passes after a fit.
const TRIM_PASSES: usize = 2;

/// A line fitted on its own, with every point its search collected (for the shared fit).
struct Fitted {
    line: LaneLine,
    points: Vec<(f64, f64)>,
}

/// The tracked pair of fits: an alpha-beta tracker per coefficient, so that the smoothing
/// follows a line that moves at a steady rate (a drift, a curve coming in) without lagging.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Track {
    fits: [[f64; 3]; 2],
    /// Change of each coefficient per frame (zero on a fresh search).
    rates: [[f64; 3]; 2],
}

impl Track {
    fn new(fits: [[f64; 3]; 2]) -> Self {
        Self {
            fits,
            rates: [[0.0; 3]; 2],
        }
    }

    /// Where the fits are expected on the next frame.
    fn predicted(&self) -> [[f64; 3]; 2] {
        let mut p = self.fits;
        for (fit, rate) in p.iter_mut().zip(&self.rates) {
            for (c, r) in fit.iter_mut().zip(rate) {
                *c += r;
            }
        }
        p
    }
}

/// Finds the ego lane's lines frame after frame (it keeps the previous fits).
#[derive(Clone, Debug)]
pub struct LaneFinder {
    config: LaneFinderConfig,
    geometry: BevGeometry,
    margin_px: f64,
    previous: Option<Track>,
}

impl LaneFinder {
    pub fn new(config: LaneFinderConfig, geometry: BevGeometry) -> Result<Self> {
        config.check()?;
        let geometry = BevGeometry::new(
            geometry.width,
            geometry.height,
            geometry.metres_per_px_x,
            geometry.metres_per_px_y,
            geometry.car_column,
            geometry.car_row,
        )?;
        Ok(Self {
            margin_px: config.margin_m / geometry.metres_per_px_x,
            config,
            geometry,
            previous: None,
        })
    }

    pub fn geometry(&self) -> &BevGeometry {
        &self.geometry
    }

    pub fn config(&self) -> &LaneFinderConfig {
        &self.config
    }

    /// Forgets the previous fits (a cut in the video, a new drive): the next frame searches
    /// with windows.
    pub fn reset(&mut self) {
        self.previous = None;
    }

    /// The lanes of one frame from its feature points (packed `x | y << 16`, any order). An
    /// error when a point lies outside the view; more than `max_points` points give an
    /// [`LaneFrame::overflow`] frame.
    pub fn process(&mut self, points: &[u32]) -> Result<LaneFrame> {
        if points.len() > self.config.max_points {
            return Ok(self.overflowed(points.len()));
        }
        let rows = Rows::new(points, &self.geometry)?;
        let mut sanity = Sanity::default();
        if let Some(track) = self.previous {
            let [prev_l, prev_r] = track.predicted();
            let (left, right) = self.pair(
                self.finish(self.around(&rows, &prev_l)),
                self.finish(self.around(&rows, &prev_r)),
            );
            let failed = match (&left, &right) {
                (Some(l), Some(r)) => self.checks(l, r),
                _ => vec![SanityCheck::LostLine],
            };
            if let (true, Some(mut l), Some(mut r)) = (failed.is_empty(), left, right) {
                self.previous = Some(self.smooth(&mut l, &mut r, &track));
                return Ok(self.frame(Some(l), Some(r), SearchMode::AroundPrevious, sanity));
            }
            sanity.around_previous_failed = failed;
        }
        let (base_l, base_r) = self.bases(&rows);
        let (mut left, mut right) = self.pair(
            base_l.and_then(|b| self.finish(self.slide(&rows, b))),
            base_r.and_then(|b| self.finish(self.slide(&rows, b))),
        );
        self.previous = None;
        if let (Some(l), Some(r)) = (&mut left, &mut right) {
            sanity.failed = self.checks(l, r);
            if sanity.failed.is_empty() {
                self.previous = Some(Track::new([l.fit_px, r.fit_px]));
            } else {
                l.confidence *= 0.5;
                r.confidence *= 0.5;
            }
        }
        Ok(self.frame(left, right, SearchMode::Windows, sanity))
    }

    /// The frame for a list that exceeded the cap (e.g. when the GPU path read only the count):
    /// nothing fitted, the tracker reset.
    pub fn overflowed(&mut self, count: usize) -> LaneFrame {
        self.previous = None;
        LaneFrame {
            left: None,
            right: None,
            lane_width_m: None,
            curvature_radius_m: None,
            search: SearchMode::Windows,
            sanity: Sanity::default(),
            overflow: Some(count),
        }
    }

    fn frame(
        &self,
        left: Option<LaneLine>,
        right: Option<LaneLine>,
        search: SearchMode,
        sanity: Sanity,
    ) -> LaneFrame {
        let lane_width_m = match (&left, &right) {
            (Some(l), Some(r)) => Some(r.x_m(0.0) - l.x_m(0.0)),
            _ => None,
        };
        let bend = match (&left, &right) {
            (Some(l), Some(r)) => Some([
                (l.fit_m[0] + r.fit_m[0]) / 2.0,
                (l.fit_m[1] + r.fit_m[1]) / 2.0,
            ]),
            (Some(l), None) | (None, Some(l)) => Some([l.fit_m[0], l.fit_m[1]]),
            (None, None) => None,
        };
        let curvature_radius_m = bend.map(|[a, b]| {
            let k = (2.0 * a).abs() / (1.0 + b * b).powf(1.5);
            if k * MAX_RADIUS_M <= 1.0 {
                MAX_RADIUS_M
            } else {
                1.0 / k
            }
        });
        LaneFrame {
            left,
            right,
            lane_width_m,
            curvature_radius_m,
            search,
            sanity,
            overflow: None,
        }
    }

    /// Smooths both fits with the alpha-beta tracker (gain `1 - smoothing` on the position,
    /// the critically damped rate gain with it) and returns the updated track.
    fn smooth(&self, left: &mut LaneLine, right: &mut LaneLine, track: &Track) -> Track {
        let alpha = 1.0 - self.config.smoothing;
        let beta = alpha * alpha / (2.0 - alpha);
        let predicted = track.predicted();
        let mut rates = track.rates;
        let mut fits = predicted;
        for (k, line) in [left, right].into_iter().enumerate() {
            for i in 0..3 {
                let residual = line.fit_px[i] - predicted[k][i];
                line.fit_px[i] = predicted[k][i] + alpha * residual;
                rates[k][i] += beta * residual;
            }
            line.fit_m = fit_to_metres(&line.fit_px, &self.geometry);
            fits[k] = line.fit_px;
        }
        Track { fits, rates }
    }

    /// The failed checks of a pair of lines.
    fn checks(&self, l: &LaneLine, r: &LaneLine) -> Vec<SanityCheck> {
        let c = &self.config;
        let g = &self.geometry;
        let mut failed = Vec::new();
        let width = r.x_m(0.0) - l.x_m(0.0);
        if !(c.lane_width_min_m..=c.lane_width_max_m).contains(&width) {
            failed.push(SanityCheck::LaneWidth);
        }
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for j in 0..=10 {
            let row = j as f64 * (g.height as f64 - 1.0) / 10.0;
            let w = (r.x_px(row) - l.x_px(row)) * g.metres_per_px_x;
            lo = lo.min(w);
            hi = hi.max(w);
        }
        // Written so that a NaN (a degenerate fit) fails the checks.
        let parallel = hi - lo <= c.parallel_tolerance_m;
        if !parallel {
            failed.push(SanityCheck::Parallel);
        }
        let y_mid = g.y_m(g.height as f64 / 2.0);
        let dk = (l.curvature_per_m(y_mid) - r.curvature_per_m(y_mid)).abs();
        let agree = dk <= c.curvature_tolerance_per_m;
        if !agree {
            failed.push(SanityCheck::Curvature);
        }
        failed
    }

    /// The left and right bases: the strongest pair of histogram peaks, one on each side of
    /// the car's column and within the widest lane of it, spaced a plausible lane width;
    /// without such a pair, the strongest single peak on its side.
    fn bases(&self, rows: &Rows) -> (Option<f64>, Option<f64>) {
        let g = &self.geometry;
        let c = &self.config;
        let w = g.width as usize;
        let y0 = ((g.height as f64) * (1.0 - c.histogram_share)).floor() as u32;
        let mut hist = vec![0u32; w];
        for y in y0..g.height {
            for &x in rows.span(y, 0, g.width) {
                hist[x as usize] += 1;
            }
        }
        let radius = ((c.histogram_smoothing_m / g.metres_per_px_x) / 2.0)
            .round()
            .max(1.0) as usize;
        let mut prefix = vec![0u32; w + 1];
        for x in 0..w {
            prefix[x + 1] = prefix[x] + hist[x];
        }
        let smooth: Vec<u32> = (0..w)
            .map(|x| prefix[(x + radius + 1).min(w)] - prefix[x.saturating_sub(radius)])
            .collect();
        // Peaks: the first column of each local maximum (plateaus once), placed at the
        // centroid of the raw counts under the smoothing box.
        let mut peaks = Vec::new();
        for x in 0..w {
            let v = smooth[x];
            let rises = x == 0 || v > smooth[x - 1];
            let holds = x + 1 == w || v >= smooth[x + 1];
            if rises && holds && v >= c.min_window_points {
                let (a, b) = (x.saturating_sub(radius), (x + radius + 1).min(w));
                let mass: f64 = (a..b).map(|i| hist[i] as f64).sum();
                let moment: f64 = (a..b).map(|i| hist[i] as f64 * i as f64).sum();
                peaks.push((moment / mass.max(1.0), v));
            }
        }
        let reach = c.lane_width_max_m / g.metres_per_px_x;
        let left: Vec<_> = peaks
            .iter()
            .filter(|p| p.0 < g.car_column && p.0 >= g.car_column - reach)
            .collect();
        let right: Vec<_> = peaks
            .iter()
            .filter(|p| p.0 >= g.car_column && p.0 <= g.car_column + reach)
            .collect();
        // Pair score: the peaks' sum, weighted from 1 at the nominal width down to 1/2 at the
        // plausible limits, so that of two plausible pairs with equally strong lines (the ego
        // lane's right line and a road edge beyond it) the lane-like spacing wins.
        let mut best: Option<(f64, f64, f64)> = None;
        for l in &left {
            for r in &right {
                let width = (r.0 - l.0) * g.metres_per_px_x;
                if !(c.lane_width_min_m..=c.lane_width_max_m).contains(&width) {
                    continue;
                }
                let limit = if width < c.lane_width_nominal_m {
                    c.lane_width_min_m
                } else {
                    c.lane_width_max_m
                };
                let off = ((width - c.lane_width_nominal_m) / (limit - c.lane_width_nominal_m))
                    .abs()
                    .min(1.0);
                let score = (l.1 + r.1) as f64 * (1.0 - 0.5 * off);
                if best.is_none_or(|b| score > b.2) {
                    best = Some((l.0, r.0, score));
                }
            }
        }
        if let Some((l, r, _)) = best {
            return (Some(l), Some(r));
        }
        let strongest = left.iter().chain(&right).max_by_key(|p| p.1);
        match strongest {
            Some(p) if p.0 < g.car_column => (Some(p.0), None),
            Some(p) => (None, Some(p.0)),
            None => (None, None),
        }
    }

    fn window_rows(&self, k: u32) -> (u32, u32) {
        let h = self.geometry.height as f64;
        let n = self.config.windows as f64;
        let y1 = (h - (k as f64 * h / n).round()) as u32;
        let y0 = (h - ((k + 1) as f64 * h / n).round()) as u32;
        (y0, y1)
    }

    fn columns(&self, centre: f64) -> (u32, u32) {
        let w = self.geometry.width as f64;
        let x0 = (centre - self.margin_px).ceil().clamp(0.0, w);
        let x1 = ((centre + self.margin_px).floor() + 1.0).clamp(0.0, w);
        (x0 as u32, (x1 as u32).max(x0 as u32))
    }

    /// Sliding windows from a base upwards.
    fn slide(&self, rows: &Rows, base: f64) -> Candidate {
        let mut centre = base;
        let mut shift = 0.0;
        let mut points = Vec::new();
        let mut windows = Vec::with_capacity(self.config.windows as usize);
        for k in 0..self.config.windows {
            let (y0, y1) = self.window_rows(k);
            let (x0, x1) = self.columns(centre);
            let first = points.len();
            for y in y0..y1 {
                points.extend(rows.span(y, x0, x1).iter().map(|&x| (x as f64, y as f64)));
            }
            let held = points.len() - first;
            windows.push(SearchWindow {
                x0,
                y0,
                x1,
                y1,
                points: held as u32,
            });
            if held as u32 >= self.config.min_window_points {
                let mean = points[first..].iter().map(|p| p.0).sum::<f64>() / held as f64;
                shift = mean - centre;
                centre = mean;
            } else {
                centre += shift;
            }
        }
        Candidate { points, windows }
    }

    /// The band of the margin around a previous fit, reported as windows along it.
    fn around(&self, rows: &Rows, fit: &[f64; 3]) -> Candidate {
        let mut points = Vec::new();
        let mut windows = Vec::with_capacity(self.config.windows as usize);
        for k in 0..self.config.windows {
            let (y0, y1) = self.window_rows(k);
            let first = points.len();
            for y in y0..y1 {
                let (x0, x1) = self.columns(super::eval(fit, y as f64));
                points.extend(rows.span(y, x0, x1).iter().map(|&x| (x as f64, y as f64)));
            }
            let (x0, x1) = self.columns(super::eval(fit, (y0 + y1) as f64 / 2.0));
            windows.push(SearchWindow {
                x0,
                y0,
                x1,
                y1,
                points: (points.len() - first) as u32,
            });
        }
        Candidate { points, windows }
    }

    /// The fitted line of a search, or `None` when its points are too few or span too few rows.
    fn finish(&self, candidate: Candidate) -> Option<Fitted> {
        let c = &self.config;
        let h = self.geometry.height as f64;
        let points = candidate.points;
        if points.len() < c.min_line_points as usize {
            return None;
        }
        let span = span(&points) / h;
        if span < c.min_span {
            return None;
        }
        // A curvature only where the rows allow one and it earns its keep: on a dashed line a
        // few dashes' noise bends a quadratic, which then strays where there is no paint.
        let linear = least_squares(&points, false, h)?;
        let mut quadratic = false;
        let mut fit = linear;
        if span >= c.quadratic_span {
            if let Some(q) = least_squares(&points, true, h) {
                if rms(&points, &linear) - rms(&points, &q) > c.quadratic_gain_px {
                    quadratic = true;
                    fit = q;
                }
            }
        }
        // Two passes without the outliers, each refitted.
        let mut used = points.clone();
        for _ in 0..TRIM_PASSES {
            let kept = inliers(&points, &fit);
            if kept.len() < c.min_line_points as usize {
                break;
            }
            if let Some(refit) = least_squares(&kept, quadratic, h) {
                fit = refit;
                used = kept;
            }
        }
        Some(Fitted {
            line: self.line(fit, &used, candidate.windows),
            points,
        })
    }

    /// The line of a fit, its points and its windows (see the module docs for the confidence).
    fn line(&self, fit: [f64; 3], used: &[(f64, f64)], windows: Vec<SearchWindow>) -> LaneLine {
        let c = &self.config;
        let covered = windows
            .iter()
            .filter(|w| w.points >= c.min_window_points)
            .count() as f64;
        let coverage = covered / windows.len().max(1) as f64;
        let spread = rms(used, &fit) / (self.margin_px / 4.0);
        LaneLine {
            fit_px: fit,
            fit_m: fit_to_metres(&fit, &self.geometry),
            points: used.len(),
            confidence: coverage / (1.0 + spread * spread),
            windows,
        }
    }

    /// Both lines refitted with one shared curvature when both were found and either spans
    /// the rows a curvature needs (then the solid line's many points carry the curvature of a
    /// dashed one, whose few dashes alone bend a fit either way); a line found alone, or a
    /// pair too short for a curvature, keeps its own fit.
    fn pair(
        &self,
        left: Option<Fitted>,
        right: Option<Fitted>,
    ) -> (Option<LaneLine>, Option<LaneLine>) {
        let (l, r) = match (left, right) {
            (Some(l), Some(r)) => (l, r),
            (l, r) => return (l.map(|f| f.line), r.map(|f| f.line)),
        };
        let c = &self.config;
        let rows = span(&l.points).max(span(&r.points)) / self.geometry.height as f64;
        let shared = (rows >= c.quadratic_span)
            .then(|| self.shared(&l.points, &r.points))
            .flatten();
        let Some([fl, fr]) = shared else {
            return (Some(l.line), Some(r.line));
        };
        // Passes without the outliers of either line, the shape refitted after each.
        let keep = |fitted: &Fitted, fit: &[f64; 3], used: &Vec<(f64, f64)>| {
            let kept = inliers(&fitted.points, fit);
            if kept.len() >= c.min_line_points as usize {
                kept
            } else {
                used.clone()
            }
        };
        let (mut fl, mut fr) = (fl, fr);
        let (mut ul, mut ur) = (l.points.clone(), r.points.clone());
        for _ in 0..TRIM_PASSES {
            let (kl, kr) = (keep(&l, &fl, &ul), keep(&r, &fr, &ur));
            let Some([a, b]) = self.shared(&kl, &kr) else {
                break;
            };
            (fl, fr, ul, ur) = (a, b, kl, kr);
        }
        (
            Some(self.line(fl, &ul, l.line.windows)),
            Some(self.line(fr, &ur, r.line.windows)),
        )
    }

    fn shared(&self, left: &[(f64, f64)], right: &[(f64, f64)]) -> Option<[[f64; 3]; 2]> {
        shared_curvature(left, right, self.geometry.height as f64)
    }
}

/// Rows spanned by the points (pixels).
fn span(points: &[(f64, f64)]) -> f64 {
    let (lo, hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.1), hi.max(p.1))
        });
    hi - lo + 1.0
}

/// The points within 3 robust standard deviations (1.4826 times the median absolute residual,
/// at least a third of a pixel: thinned features sit on whole pixels) of a fit. The median is
/// not pulled by the outliers themselves, as the rms is: paint partly hidden by a vehicle, a
/// stripe's end, another marking crossing the band.
fn inliers(points: &[(f64, f64)], fit: &[f64; 3]) -> Vec<(f64, f64)> {
    if points.is_empty() {
        return Vec::new();
    }
    let mut residuals: Vec<f64> = points
        .iter()
        .map(|&(x, y)| (x - super::eval(fit, y)).abs())
        .collect();
    let mid = residuals.len() / 2;
    let (_, median, _) = residuals.select_nth_unstable_by(mid, f64::total_cmp);
    let limit = 3.0 * (1.4826 * *median).max(1.0 / 3.0);
    points
        .iter()
        .copied()
        .filter(|&(x, y)| (x - super::eval(fit, y)).abs() <= limit)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stages::edge_list::pack;

    fn geometry() -> BevGeometry {
        BevGeometry::new(1280, 720, 3.7 / 640.0, 30.0 / 720.0, 640.0, 719.5).unwrap()
    }

    /// One point a row along `x(y)`, every `every` rows (a dashed line when `dash` is set).
    fn line(x: impl Fn(f64) -> f64, dash: bool) -> Vec<u32> {
        (0..720u32)
            .filter(|y| !dash || (y / 60) % 3 == 0)
            .map(|y| pack(x(y as f64).round() as u32, y))
            .collect()
    }

    fn scene() -> Vec<u32> {
        let bend = |y: f64| 1e-4 * (y - 719.5).powi(2);
        let mut pts = line(|y| 320.0 + bend(y), true);
        pts.extend(line(|y| 960.0 + bend(y), false));
        // A solid road edge beyond the right line, as strong as it and stronger than the
        // dashed left line, 4.8 m from that one (still a plausible lane width).
        pts.extend(line(|y| 1150.0 + bend(y), false));
        pts
    }

    #[test]
    fn finds_the_ego_lines_not_the_strongest_edge() {
        let mut finder = LaneFinder::new(LaneFinderConfig::default(), geometry()).unwrap();
        let frame = finder.process(&scene()).unwrap();
        let (l, r) = (frame.left.unwrap(), frame.right.unwrap());
        assert!((l.x_px(719.5) - 320.0).abs() < 1.0, "{:?}", l.fit_px);
        assert!((r.x_px(719.5) - 960.0).abs() < 1.0, "{:?}", r.fit_px);
        assert!((l.fit_px[0] - 1e-4).abs() < 1e-5 && (r.fit_px[0] - 1e-4).abs() < 1e-5);
        assert!((frame.lane_width_m.unwrap() - 3.7).abs() < 0.01);
        // x = a (y - r)^2 in pixels: in metres A = sx a / sy^2 and the radius is 1 / 2A.
        let radius = (30.0f64 / 720.0).powi(2) / (2.0 * 3.7 / 640.0 * 1e-4);
        let got = frame.curvature_radius_m.unwrap();
        assert!((got - radius).abs() < 0.05 * radius, "{got} vs {radius}");
        assert_eq!(frame.search, SearchMode::Windows);
        assert!(frame.sanity.clean());
        assert!(r.confidence > l.confidence && l.confidence > 0.2);
        assert!(l.x_m(0.0) < 0.0 && r.x_m(0.0) > 0.0);
    }

    #[test]
    fn tracks_around_the_previous_fit_and_any_order_gives_the_same_frame() {
        let mut finder = LaneFinder::new(LaneFinderConfig::default(), geometry()).unwrap();
        let pts = scene();
        finder.process(&pts).unwrap();
        let second = finder.process(&pts).unwrap();
        assert_eq!(second.search, SearchMode::AroundPrevious);
        assert!((second.lane_width_m.unwrap() - 3.7).abs() < 0.01);
        let mut reversed = pts.clone();
        reversed.reverse();
        let mut a = LaneFinder::new(LaneFinderConfig::default(), geometry()).unwrap();
        let mut b = a.clone();
        assert_eq!(a.process(&pts).unwrap(), b.process(&reversed).unwrap());
    }

    #[test]
    fn a_missing_line_is_none_and_a_failed_check_searches_afresh() {
        let mut finder = LaneFinder::new(LaneFinderConfig::default(), geometry()).unwrap();
        finder.process(&scene()).unwrap();
        let only_left = line(|_| 320.0, false);
        let frame = finder.process(&only_left).unwrap();
        assert!(frame.left.is_some() && frame.right.is_none());
        assert_eq!(frame.search, SearchMode::Windows);
        assert_eq!(
            frame.sanity.around_previous_failed,
            vec![SanityCheck::LostLine]
        );
        assert!(frame.lane_width_m.is_none());
        // Two lines 1.5 m apart: no plausible pair of bases, so only one line is reported.
        let mut narrow = line(|_| 500.0, false);
        narrow.extend(line(|_| 760.0, false));
        let frame = finder.process(&narrow).unwrap();
        assert!(frame.left.is_some() != frame.right.is_some(), "{frame:?}");
        assert!(frame.lane_width_m.is_none());
        assert!(finder.process(&[]).unwrap().left.is_none());
    }

    #[test]
    fn overflow_and_bad_points() {
        let g = geometry();
        let mut finder = LaneFinder::new(LaneFinderConfig::default(), g).unwrap();
        let many: Vec<u32> = (0..16385u32).map(|i| pack(i % 1280, i / 1280)).collect();
        let frame = finder.process(&many).unwrap();
        assert_eq!(frame.overflow, Some(16385));
        assert!(frame.left.is_none() && frame.right.is_none());
        assert!(finder.process(&[pack(1280, 3)]).is_err());
        assert!(finder.process(&[pack(3, 720)]).is_err());
        let bad = LaneFinderConfig {
            lane_width_max_m: 2.0,
            ..LaneFinderConfig::default()
        };
        assert!(LaneFinder::new(bad, g).is_err());
        assert!(BevGeometry::new(10, 10, 0.0, 1.0, 5.0, 10.0).is_err());
    }
}

//! TuSimple-style accuracy of the two ego lanes on the TuSimple samples (frames paired with their
//! instance masks by index), through the CPU twins: warp -> lane_features -> edge_list ->
//! LaneFinder, the fits projected back to the image with the inverse homography.
//!
//! Camera assumed (no calibration ships with the samples; all six frames come from one car and
//! one camera): no lens distortion, and a bird's-eye homography from a road trapezoid read off
//! the frames by eye: the ego lane's dashes meet at the vanishing point (665, 233); the
//! trapezoid follows them from image row 300 to row 710 (x = 665 - 1.15 (y - 233) on the left,
//! 665 + 1.08 (y - 233) on the right) and maps to the rectangle x 200..600, y 0..720 of an
//! 800x720 view. Lateral scale: a 3.7 m lane over those 400 pixels; ahead: 25 m over the 720
//! rows (assumed: the far row is about 7 times as far as the near one); the camera on the car's
//! centre line (image column 640).
//!
//! Metric (TuSimple's lane.py): on every truth row (rows 160, 170, ..., 710 that hold the lane
//! in the truth mask; truth x = the mean column of the lane's pixels on the row), a predicted
//! point is right when within `20 / cos(theta)` px of the truth, theta the truth lane's angle
//! from the image vertical (lane.py's `get_angle`: a line x(y) through its points); accuracy =
//! right points / truth points, rows where the prediction does not reach counted as wrong. Above
//! the view's far edge (image row 300; the truth goes on up to the horizon) the projected fit is
//! continued along its image tangent. The strict variant (20 px whatever the angle) is printed
//! too. A predicted lane under 85 % against its truth lane is a false positive; a truth ego lane
//! without such a prediction a false negative.
mod common;

use birdseye::calib::homography::{apply, four_point};
use birdseye::frame::{Gray8, Rgba8};
use birdseye::lanes::{overlay, BevGeometry, LaneFinder, LaneFinderConfig, LaneLine};
use birdseye::stages::lane_features::{self, LaneFeatureConfig};
use birdseye::stages::warp::{self, invert_homography, Border, WarpConfig};
use birdseye::stages::{edge_list, gray};

const VP: [f64; 2] = [665.0, 233.0];
const TOP: f64 = 300.0;
const BOTTOM: f64 = 710.0;

fn trapezoid() -> [[f64; 2]; 4] {
    let left = |y: f64| VP[0] - 1.15 * (y - VP[1]);
    let right = |y: f64| VP[0] + 1.08 * (y - VP[1]);
    [
        [left(TOP), TOP],
        [right(TOP), TOP],
        [right(BOTTOM), BOTTOM],
        [left(BOTTOM), BOTTOM],
    ]
}

/// Truth lanes of an instance mask: per grey level, the mean column on each sampled row.
fn truth_lanes(mask: &Gray8) -> Vec<Vec<(u32, f64)>> {
    let mut levels: Vec<u8> = mask.data.iter().copied().filter(|&v| v != 0).collect();
    levels.sort_unstable();
    levels.dedup();
    levels
        .iter()
        .map(|&level| {
            (160..=710)
                .step_by(10)
                .filter_map(|y| {
                    let xs: Vec<u32> = (0..mask.width)
                        .filter(|&x| mask.get(x, y) == level)
                        .collect();
                    (!xs.is_empty()).then(|| {
                        (
                            y,
                            xs.iter().map(|&x| x as f64).sum::<f64>() / xs.len() as f64,
                        )
                    })
                })
                .collect::<Vec<_>>()
        })
        .filter(|lane| lane.len() >= 5)
        .collect()
}

/// TuSimple's tolerance for a truth lane: 20 px over the cosine of its angle from vertical.
fn tolerance(lane: &[(u32, f64)]) -> f64 {
    let n = lane.len() as f64;
    let (my, mx) = lane
        .iter()
        .fold((0.0, 0.0), |(a, b), &(y, x)| (a + y as f64 / n, b + x / n));
    let (mut syy, mut sxy) = (0.0, 0.0);
    for &(y, x) in lane {
        syy += (y as f64 - my).powi(2);
        sxy += (y as f64 - my) * (x - mx);
    }
    let k = if syy > 0.0 { sxy / syy } else { 0.0 };
    20.0 / k.atan().cos()
}

/// A truth lane's column at the bottom row, by a line through its lowest points.
fn bottom_x(lane: &[(u32, f64)]) -> f64 {
    let low: Vec<_> = lane.iter().rev().take(8).collect();
    let (a, b) = (low[low.len() - 1], low[0]);
    if a.0 == b.0 {
        return b.1;
    }
    b.1 + (b.1 - a.1) / (b.0 as f64 - a.0 as f64) * (BOTTOM - b.0 as f64)
}

/// The predicted column on image row `y`: on the projected fit where it reaches; above its far
/// end (rows nearer the horizon than the view reaches, where TuSimple's truth goes on), the
/// image-space tangent of its last 40 rows continued. `None` below its near end.
fn predicted_x(curve: &[[f64; 2]], y: f64) -> Option<f64> {
    let inside = curve.windows(2).find_map(|w| {
        let ([u0, v0], [u1, v1]) = (w[0], w[1]);
        ((v0 - y) * (v1 - y) <= 0.0 && v0 != v1).then(|| u0 + (u1 - u0) * (y - v0) / (v1 - v0))
    });
    if inside.is_some() {
        return inside;
    }
    let top = curve.iter().min_by(|a, b| a[1].total_cmp(&b[1]))?;
    if y > top[1] {
        return None;
    }
    let below = curve
        .iter()
        .filter(|p| p[1] >= top[1] + 40.0)
        .min_by(|a, b| a[1].total_cmp(&b[1]))?;
    let slope = (below[0] - top[0]) / (below[1] - top[1]);
    Some(top[0] + slope * (y - top[1]))
}

#[test]
fn ego_lanes_reach_tusimple_accuracy() {
    let h = four_point(
        &trapezoid(),
        &[[200.0, 0.0], [600.0, 0.0], [600.0, 720.0], [200.0, 720.0]],
    )
    .unwrap();
    let back = invert_homography(&h, "bev").unwrap();
    let car = apply(&h, [640.0, BOTTOM]).unwrap();
    let geometry = BevGeometry::new(800, 720, 3.7 / 400.0, 25.0 / 720.0, car[0], car[1]).unwrap();
    let features = LaneFeatureConfig::for_stripe_width(20).unwrap();
    let dir = common::data_dir().join("tusimple_samples/training_data_example");
    let out_dir = std::env::temp_dir().join("birdseye_lanes_tusimple");
    std::fs::create_dir_all(&out_dir).unwrap();
    let (mut right_points, mut truth_points, mut false_pos, mut false_neg) = (0, 0, 0, 0);
    let mut strict_points = 0;
    for index in 0..6 {
        let name = format!("{index:04}.png");
        let img = Rgba8::load(&dir.join("image").join(&name)).unwrap();
        let mask = Gray8::load(&dir.join("gt_instance_image").join(&name)).unwrap();
        let spec = WarpConfig {
            homography: h,
            out_width: 800,
            out_height: 720,
            border: Border::Constant([0, 0, 0, 255]),
            lens: None,
        };
        let bev = warp::cpu::warp_rgba(&img, &spec).unwrap();
        let feature_mask = lane_features::cpu::lane_features(&bev, &features).unwrap();
        let points = edge_list::cpu::edge_points(&feature_mask, None).unwrap();
        let mut finder = LaneFinder::new(LaneFinderConfig::default(), geometry).unwrap();
        let frame = finder.process(&points).unwrap();

        let mut bev_overlay = Rgba8::from_gray(&gray::cpu::gray(&bev));
        overlay::draw_bev(&mut bev_overlay, &frame, &points);
        bev_overlay
            .save_rgb(&out_dir.join(format!("{index:04}_bev.png")))
            .unwrap();
        let mut front = img.clone();
        overlay::draw_on_source(&mut front, &frame, &back, 720);

        // The ego truth lanes: the nearest on either side of the car's column at the bottom.
        let lanes = truth_lanes(&mask);
        let ego_left = lanes
            .iter()
            .filter(|l| bottom_x(l) < 640.0)
            .max_by(|a, b| bottom_x(a).total_cmp(&bottom_x(b)));
        let ego_right = lanes
            .iter()
            .filter(|l| bottom_x(l) >= 640.0)
            .min_by(|a, b| bottom_x(a).total_cmp(&bottom_x(b)));
        let mut report = Vec::new();
        for (side, truth, line) in [
            ("left", ego_left, &frame.left),
            ("right", ego_right, &frame.right),
        ] {
            let Some(truth) = truth else {
                if line.is_some() {
                    false_pos += 1;
                }
                continue;
            };
            truth_points += truth.len();
            // The fit over the view's rows, projected back to the image.
            let curve = line
                .as_ref()
                .map(|l: &LaneLine| overlay::line_in_source(l, &back, (0.0, 720.0)))
                .unwrap_or_default();
            let tol = tolerance(truth);
            let within = |t: f64| {
                truth
                    .iter()
                    .filter(|&&(y, x)| {
                        predicted_x(&curve, y as f64).is_some_and(|p| (p - x).abs() < t)
                    })
                    .count()
            };
            let right = within(tol);
            strict_points += within(20.0);
            for &(y, x) in truth {
                if let Some(p) = predicted_x(&curve, y as f64) {
                    let c = if (p - x).abs() < tol {
                        [0, 255, 0]
                    } else {
                        [255, 0, 0]
                    };
                    for d in -3i64..=3 {
                        let (u, v) = (p.round() as i64 + d, y as i64);
                        if (0..1280).contains(&u) {
                            let i = 4 * (v as usize * 1280 + u as usize);
                            front.data[i..i + 3].copy_from_slice(&c);
                        }
                    }
                }
            }
            if std::env::var_os("LANES_DEBUG").is_some() {
                let errs: Vec<String> = truth
                    .iter()
                    .map(|&(y, x)| {
                        format!(
                            "{y}:{:.0}",
                            predicted_x(&curve, y as f64).map_or(f64::NAN, |p| p - x)
                        )
                    })
                    .collect();
                eprintln!("{name} {side}: {}", errs.join(" "));
            }
            right_points += right;
            let accuracy = right as f64 / truth.len() as f64;
            if line.is_none() || accuracy < 0.85 {
                false_neg += 1;
            }
            if line.is_some() && accuracy < 0.85 {
                false_pos += 1;
            }
            report.push(format!(
                "{side} {right}/{} ({:.0} %, tolerance {tol:.0} px)",
                truth.len(),
                accuracy * 100.0
            ));
        }
        front
            .save_rgb(&out_dir.join(format!("{index:04}_lane.png")))
            .unwrap();
        eprintln!(
            "{name}: {} features, {}; width {:?} m; {:?}",
            points.len(),
            report.join(", "),
            frame.lane_width_m,
            frame.sanity.failed
        );
    }
    let accuracy = right_points as f64 / truth_points as f64;
    eprintln!(
        "TuSimple accuracy of the ego lanes: {right_points}/{truth_points} = {:.1} % (strict 20 px: {strict_points}/{truth_points} = {:.1} %), false positives {false_pos}, false negatives {false_neg} (of 12 lanes); overlays in {}",
        accuracy * 100.0,
        strict_points as f64 / truth_points as f64 * 100.0,
        out_dir.display()
    );
    assert!(accuracy >= 0.90, "accuracy {:.1} %", accuracy * 100.0);
    // The bound holds for the flat 20 px tolerance too, not only TuSimple's angled one.
    let strict = strict_points as f64 / truth_points as f64;
    assert!(
        strict >= 0.90,
        "strict 20 px accuracy {:.1} %",
        strict * 100.0
    );
}

//! The lane finder on a real dash-cam video, solidWhiteRight.mp4 (960x540, 221 frames, decoded by
//! `FrameSource`), through the CPU twins: warp -> lane_features -> edge_list -> LaneFinder, one
//! finder over the whole drive (search around the previous fit, smoothing, sanity checks).
//!
//! No calibration exists for this camera. The homography comes from four road points picked on
//! frame 0 by eye: the ego lane's left dashes and right solid line meet at about (486, 299);
//! along them, (430, 340) and (551, 340) far, (855, 530) and (170, 530) near. They map to the
//! rectangle x 200..400, y 0..720 of a 600x720 view. Assumed scales: a US lane (12 ft, 3.7 m)
//! over the 200 pixels; ahead, the dashes' 40 ft (12.2 m) period, measured at about 320 rows
//! in the view (dash starts and ends on frames 0 and 120; 290 to 355), gives 0.038 m a row. The
//! camera on the car's centre line (image column 480).
mod common;

use birdseye::calib::homography::{apply, four_point};
use birdseye::frame::Rgba8;
use birdseye::lanes::{overlay, BevGeometry, LaneFinder, LaneFinderConfig};
use birdseye::source::FrameSource;
use birdseye::stages::lane_features::{self, LaneFeatureConfig};
use birdseye::stages::warp::{self, invert_homography, Border, WarpConfig};
use birdseye::stages::{edge_list, gray};

#[test]
fn both_lines_on_nearly_every_frame_without_unexplained_jumps() {
    let h = four_point(
        &[
            [430.0, 340.0],
            [551.0, 340.0],
            [855.0, 530.0],
            [170.0, 530.0],
        ],
        &[[200.0, 0.0], [400.0, 0.0], [400.0, 720.0], [200.0, 720.0]],
    )
    .unwrap();
    let back = invert_homography(&h, "bev").unwrap();
    let car = apply(&h, [480.0, 530.0]).unwrap();
    let geometry = BevGeometry::new(600, 720, 3.7 / 200.0, 12.2 / 320.0, car[0], car[1]).unwrap();
    let features = LaneFeatureConfig::for_stripe_width(12).unwrap();
    let mut finder = LaneFinder::new(LaneFinderConfig::default(), geometry).unwrap();
    let out_dir = std::env::temp_dir().join("birdseye_lanes_video");
    std::fs::create_dir_all(&out_dir).unwrap();
    let path = common::data_dir().join("udacity_lane_lines_p1/solidWhiteRight.mp4");
    let source = FrameSource::open(&[path]).unwrap();
    let spec = WarpConfig {
        homography: h,
        out_width: 600,
        out_height: 720,
        border: Border::Constant([0, 0, 0, 255]),
        lens: None,
    };
    let (mut frames, mut both, mut flagged, mut windows) = (0, 0, 0, 0);
    let mut jumps = Vec::new();
    let mut unexplained = Vec::new();
    let mut previous: Option<[f64; 2]> = None;
    for item in source {
        let frame_in = item.unwrap_or_else(|f| panic!("frame {}: {}", f.index, f.error));
        let bev = warp::cpu::warp_rgba(&frame_in.image, &spec).unwrap();
        let mask = lane_features::cpu::lane_features(&bev, &features).unwrap();
        let points = edge_list::cpu::edge_points(&mask, None).unwrap();
        let lanes = finder.process(&points).unwrap();
        frames += 1;
        if !lanes.sanity.clean() {
            flagged += 1;
        }
        if lanes.search == birdseye::lanes::SearchMode::Windows {
            windows += 1;
        }
        let bases = match (&lanes.left, &lanes.right) {
            (Some(l), Some(r)) => {
                both += 1;
                Some([l.x_m(0.0), r.x_m(0.0)])
            }
            _ => None,
        };
        if let (Some(now), Some(before)) = (bases, previous) {
            let jump = (now[0] - before[0]).abs().max((now[1] - before[1]).abs());
            jumps.push(jump);
            if jump > 0.3 && lanes.sanity.clean() {
                unexplained.push((frame_in.index, jump));
            }
        }
        previous = bases;
        if frame_in.index % 40 == 0 || bases.is_none() {
            let mut bev_overlay = Rgba8::from_gray(&gray::cpu::gray(&bev));
            overlay::draw_bev(&mut bev_overlay, &lanes, &points);
            bev_overlay
                .save_rgb(&out_dir.join(format!("{:03}_bev.png", frame_in.index)))
                .unwrap();
            let mut front = frame_in.image.clone();
            overlay::draw_on_source(&mut front, &lanes, &back, 720);
            front
                .save_rgb(&out_dir.join(format!("{:03}_lane.png", frame_in.index)))
                .unwrap();
        }
    }
    jumps.sort_by(f64::total_cmp);
    let share = both as f64 / frames as f64;
    eprintln!(
        "{frames} frames: both lines on {both} ({:.1} %), {flagged} with a failed sanity check, {windows} window searches; base jumps median {:.3} m, max {:.3} m; unexplained jumps > 0.3 m: {unexplained:?}; overlays in {}",
        share * 100.0,
        jumps.get(jumps.len() / 2).copied().unwrap_or(0.0),
        jumps.last().copied().unwrap_or(0.0),
        out_dir.display()
    );
    assert_eq!(frames, 221);
    assert!(
        share >= 0.95,
        "both lines on only {:.1} % of frames",
        share * 100.0
    );
    assert!(
        unexplained.is_empty(),
        "jumps without a failed check: {unexplained:?}"
    );
}

//! The lane finder on the 8 Udacity test images (checkerboard calibration, the classic
//! bird's-eye homography), through the CPU twins: warp (undistortion fused) -> lane_features ->
//! edge_list -> LaneFinder.
//!
//! Assumed: the classic trapezoid src 585,455 705,455 1130,720 190,720 -> dst 320,0 960,0
//! 960,720 320,720 into a 1280x720 view; the lane (US, 12 ft) is 3.7 m over the 640 pixels
//! between the dst sides, and the view reaches 30 m ahead over its 720 rows; the camera sits
//! on the car's centre line (the car's column is where image column 640 of the bottom row
//! lands) and the bottom edge of the view is taken as the car.
mod common;

use birdseye::calib::homography::apply;
use birdseye::camera::{Distortion, Lens};
use birdseye::frame::Rgba8;
use birdseye::lanes::{overlay, BevGeometry, LaneFinder, LaneFinderConfig};
use birdseye::stages::lane_features::{self, LaneFeatureConfig};
use birdseye::stages::warp::{self, invert_homography, Border, WarpConfig};
use birdseye::stages::{edge_list, gray};

const IMAGES: [&str; 8] = [
    "straight_lines1.jpg",
    "straight_lines2.jpg",
    "test1.jpg",
    "test2.jpg",
    "test3.jpg",
    "test4.jpg",
    "test5.jpg",
    "test6.jpg",
];

fn lens() -> Lens {
    #[derive(serde::Deserialize)]
    struct Calibration {
        camera_matrix: [[f64; 3]; 3],
        dist_coeffs_k1k2p1p2k3: Vec<f64>,
    }
    let cal: Calibration =
        birdseye::json::read_json(&common::opencv_ref("udacity_calibration.json")).unwrap();
    Lens::new(
        cal.camera_matrix,
        Distortion::from_slice(&cal.dist_coeffs_k1k2p1p2k3).unwrap(),
    )
    .unwrap()
}

fn geometry(h: &[[f64; 3]; 3]) -> BevGeometry {
    let car = apply(h, [640.0, 719.5]).unwrap();
    BevGeometry::new(1280, 720, 3.7 / 640.0, 30.0 / 720.0, car[0], 719.5).unwrap()
}

#[test]
fn both_ego_lines_on_all_eight_test_images_with_a_plausible_width() {
    let lens = lens();
    let h = common::udacity_bev_homography();
    let geometry = geometry(&h);
    let features = LaneFeatureConfig::default();
    let out_dir = std::env::temp_dir().join("birdseye_lanes_udacity");
    std::fs::create_dir_all(&out_dir).unwrap();
    let mut widths = Vec::new();
    for name in IMAGES {
        let raw = Rgba8::load(
            &common::data_dir()
                .join("udacity_advanced_lane_lines/test_images")
                .join(name),
        )
        .unwrap();
        let spec = WarpConfig {
            homography: h,
            out_width: 1280,
            out_height: 720,
            border: Border::Constant([0, 0, 0, 255]),
            lens: Some(lens),
        };
        let bev = warp::cpu::warp_rgba(&raw, &spec).unwrap();
        let mask = lane_features::cpu::lane_features(&bev, &features).unwrap();
        let points = edge_list::cpu::edge_points(&mask, None).unwrap();
        // A fresh finder per image: these are unrelated frames (windows search).
        let mut finder = LaneFinder::new(LaneFinderConfig::default(), geometry).unwrap();
        let frame = finder.process(&points).unwrap();

        // Overlays, once: the bird's-eye view (gray under the features, windows and fits) and
        // the undistorted frame with the lane drawn back.
        let mut bev_overlay = Rgba8::from_gray(&gray::cpu::gray(&bev));
        overlay::draw_bev(&mut bev_overlay, &frame, &points);
        let stem = name.trim_end_matches(".jpg");
        bev_overlay
            .save_rgb(&out_dir.join(format!("{stem}_bev.png")))
            .unwrap();
        let undistort = WarpConfig {
            homography: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            ..spec.clone()
        };
        let mut front = warp::cpu::warp_rgba(&raw, &undistort).unwrap();
        overlay::draw_on_source(
            &mut front,
            &frame,
            &invert_homography(&h, "bev").unwrap(),
            720,
        );
        front
            .save_rgb(&out_dir.join(format!("{stem}_lane.png")))
            .unwrap();

        let line = |l: &Option<birdseye::lanes::LaneLine>| {
            l.as_ref().map(|l| {
                format!(
                    "x0 {:+.2} m, {} pts, conf {:.2}",
                    l.x_m(0.0),
                    l.points,
                    l.confidence
                )
            })
        };
        eprintln!(
            "{name}: {} features; left {:?}; right {:?}; width {:?} m; radius {:?} m; {:?}",
            points.len(),
            line(&frame.left),
            line(&frame.right),
            frame.lane_width_m,
            frame.curvature_radius_m.map(|r| r.round()),
            frame.sanity.failed
        );
        assert!(
            frame.left.is_some() && frame.right.is_some(),
            "{name}: both ego lines must be found"
        );
        let width = frame.lane_width_m.unwrap();
        assert!(
            (width - 3.7).abs() <= 0.37,
            "{name}: lane width {width:.2} m, not 3.7 m within 10%"
        );
        // The ego lane's lines: the left one left of the car, the right one right of it.
        assert!(frame.left.as_ref().unwrap().x_m(0.0) < 0.0);
        assert!(frame.right.as_ref().unwrap().x_m(0.0) > 0.0);
        widths.push(width);
    }
    eprintln!("overlays in {}", out_dir.display());
    eprintln!("lane widths: {widths:.2?}");
}

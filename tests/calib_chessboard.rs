//! Chessboard detection and calibration on the Udacity camera_cal photos against OpenCV.

mod calib_ref;
mod common;

use std::sync::OnceLock;

use birdseye::calib::chessboard::{find_chessboard, ChessboardConfig, Rejection};
use birdseye::calib::dataset::{calibrate_detections, detect_images, ImageDetection};
use birdseye::calib::intrinsics::{calibrate_camera, Options, View};
use birdseye::calib::Pattern;
use birdseye::Gray8;

fn pattern() -> Pattern {
    Pattern::new(9, 6).unwrap()
}

fn reference() -> &'static calib_ref::RefCalibration {
    static R: OnceLock<calib_ref::RefCalibration> = OnceLock::new();
    R.get_or_init(calib_ref::udacity)
}

fn detections() -> &'static Vec<ImageDetection> {
    static D: OnceLock<Vec<ImageDetection>> = OnceLock::new();
    D.get_or_init(|| {
        let paths: Vec<_> = reference().images.iter().map(|i| i.path.clone()).collect();
        detect_images(
            &paths,
            pattern(),
            &ChessboardConfig::default(),
            true,
            &|| {},
        )
        .unwrap()
    })
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

#[test]
fn uses_exactly_the_images_opencv_uses() {
    for (d, r) in detections().iter().zip(&reference().images) {
        assert_eq!(
            d.corners.is_ok(),
            r.found,
            "{}: {:?}",
            r.name,
            d.corners.as_ref().err()
        );
        if let Err(reason) = &d.corners {
            assert!(reason.contains("not visible"), "{}: {reason}", r.name);
        }
    }
}

#[test]
fn corners_match_opencv_order_and_subpixel_positions() {
    let mut all = Vec::new();
    for (d, r) in detections().iter().zip(&reference().images) {
        let Ok(c) = &d.corners else { continue };
        assert_eq!(c.len(), 54);
        // Same order: the first, last and row-end corners coincide.
        for k in [0, 8, 45, 53] {
            if r.name == "calibration15.jpg" && k == 45 {
                continue; // OpenCV's corner 45 there is off the X-junction (see below)
            }
            assert!(dist(c[k], r.subpix[k]) < 1.0, "{} corner {k}", r.name);
        }
        all.extend(c.iter().zip(&r.subpix).map(|(a, b)| dist(*a, *b)));
    }
    let mean = all.iter().sum::<f64>() / all.len() as f64;
    let mut sorted = all.clone();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let median = sorted[sorted.len() / 2];
    eprintln!(
        "mean {mean:.4} px, median {median:.4} px, max {:.3} px over {} corners",
        sorted[sorted.len() - 1],
        all.len()
    );
    assert_eq!(all.len(), 17 * 54);
    assert!(mean <= 0.1, "mean distance to OpenCV's corners {mean}");
    assert!(
        median <= 0.01,
        "median distance to OpenCV's corners {median}"
    );
    // Only one corner differs by more than 0.05 px: calibration15.jpg's corner 45, where
    // OpenCV's raw corner is an integer position that cornerSubPix left unchanged.
    assert_eq!(all.iter().filter(|&&d| d > 0.05).count(), 1);
}

/// OpenCV's own corners for the 17 views, optionally with calibration15's corner 45 replaced
/// by ours.
fn opencv_views(fix_corner_45: bool) -> Vec<View> {
    let obj = pattern().object_points(1.0);
    reference()
        .images
        .iter()
        .zip(detections())
        .filter(|(r, _)| r.found)
        .map(|(r, d)| {
            let mut image = r.subpix.clone();
            if fix_corner_45 && r.name == "calibration15.jpg" {
                image[45] = d.corners.as_ref().unwrap()[45];
            }
            View {
                object: obj.clone(),
                image,
            }
        })
        .collect()
}

#[test]
fn opencv_corner_45_of_calibration15_is_the_outlier() {
    // With OpenCV's corners, calibration15 has the worst view RMS (2.44 px); with that one
    // corner moved to ours, the view fits like the others (< 1.1 px).
    let before = calibrate_camera(&opencv_views(false), [1280, 720], &Options::default()).unwrap();
    let after = calibrate_camera(&opencv_views(true), [1280, 720], &Options::default()).unwrap();
    eprintln!(
        "calibration15 view rms {} -> {}",
        before.per_view_rms[11], after.per_view_rms[11]
    );
    assert!(before.per_view_rms[11] > 2.4);
    assert!(after.per_view_rms[11] < 1.1);
    assert!(after.rms < 0.86);
}

#[test]
fn calibration_matches_opencv() {
    let r = reference();
    let set = calibrate_detections(detections(), pattern(), 1.0, &Options::default()).unwrap();
    let c = &set.calibration;
    let k = c.lens.k;
    eprintln!(
        "K {k:?}\ndist {:?}\nrms {} per view {:?}",
        c.lens.dist, c.rms, c.per_view_rms
    );
    assert_eq!(set.used.len(), 17);
    assert_eq!(c.image_size, [1280, 720]);
    assert_eq!(
        set.size_adjusted.len(),
        2,
        "calibration7 and 15 are 1281x721"
    );
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    assert!(rel(k[0][0], r.k[0][0]) < 0.005, "fx {}", k[0][0]);
    assert!(rel(k[1][1], r.k[1][1]) < 0.005, "fy {}", k[1][1]);
    assert!((k[1][2] - r.k[1][2]).abs() < 3.0, "cy {}", k[1][2]);
    assert!(
        (c.lens.dist.k1 - r.dist[0]).abs() < 0.01,
        "k1 {}",
        c.lens.dist.k1
    );
    // k2 within one of OpenCV's standard deviations of it (k2 and k3 trade off).
    assert!(
        (c.lens.dist.k2 - r.dist[1]).abs() < r.std_dev[5],
        "k2 {}",
        c.lens.dist.k2
    );
    assert!(c.rms <= r.rms + 0.05, "rms {}", c.rms);
    // cx moves 5.4 px from OpenCV's because of OpenCV's one bad corner (test above): OpenCV's
    // corners with that corner corrected give our cx within 3 px (and our LM reproduces
    // OpenCV to 1e-5 on identical corners, calib_intrinsics.rs).
    let fixed = calibrate_camera(&opencv_views(true), [1280, 720], &Options::default()).unwrap();
    eprintln!("OpenCV corners, corner 45 fixed: K {:?}", fixed.lens.k);
    assert!(
        (k[0][2] - fixed.lens.k[0][2]).abs() < 3.0,
        "cx {} vs {}",
        k[0][2],
        fixed.lens.k[0][2]
    );
    assert!((k[0][2] - r.k[0][2]).abs() < 6.0, "cx {}", k[0][2]);
    for (name, r, c) in [("fx", 0, 0), ("fy", 1, 1), ("cy", 1, 2)] {
        let (a, b) = (k[r][c], fixed.lens.k[r][c]);
        assert!((a - b).abs() < 1.0, "{name}: {a} vs {b}");
    }
}

#[test]
fn a_board_cut_off_is_rejected_with_the_reason() {
    let r = reference();
    let img = Gray8::load(&r.images[3].path).unwrap(); // calibration4.jpg
    match find_chessboard(&img, pattern(), &ChessboardConfig::default()) {
        Err(Rejection::CutOff { .. }) | Err(Rejection::Partial { .. }) => {}
        other => panic!("calibration4 must be rejected as cut off, got {other:?}"),
    }
    // Cropping a good view so its last rows leave the image also rejects it.
    let full = Gray8::load(&r.images[1].path).unwrap(); // calibration2.jpg
    let h = 500;
    let cropped = Gray8::from_vec(
        full.width,
        h,
        full.data[..(full.width * h) as usize].to_vec(),
    )
    .unwrap();
    let e = find_chessboard(&cropped, pattern(), &ChessboardConfig::default()).unwrap_err();
    assert!(e.to_string().contains("not visible"), "{e}");
}

#[test]
fn no_board_is_rejected() {
    let blank = Gray8::from_vec(640, 480, vec![128; 640 * 480]).unwrap();
    assert_eq!(
        find_chessboard(&blank, pattern(), &ChessboardConfig::default()),
        Err(Rejection::NoBoard)
    );
    let road =
        common::data_dir().join("udacity_advanced_lane_lines/test_images/straight_lines1.jpg");
    let img = Gray8::load(&road).unwrap();
    assert!(find_chessboard(&img, pattern(), &ChessboardConfig::default()).is_err());
}

#[test]
fn a_wrong_pattern_size_is_never_returned() {
    let r = reference();
    let img = Gray8::load(&r.images[1].path).unwrap();
    for (c, rows) in [(8, 6), (9, 5), (7, 5), (10, 6)] {
        let p = Pattern::new(c, rows).unwrap();
        assert!(
            find_chessboard(&img, p, &ChessboardConfig::default()).is_err(),
            "{c}x{rows}"
        );
    }
    // The transposed pattern finds the same board.
    let t = find_chessboard(
        &img,
        Pattern::new(6, 9).unwrap(),
        &ChessboardConfig::default(),
    )
    .unwrap();
    assert_eq!(t.len(), 54);
}

/// Rendered boards with known corners: order follows the board through rotations, and small
/// squares keep subpixel accuracy (the refinement window shrinks with the squares).
#[test]
fn rendered_boards_rotated_and_small() {
    use birdseye::calib::model::{project, rodrigues, Intrinsics, Pose};
    use birdseye::camera::{Distortion, Lens};
    use nalgebra::Vector3;
    let lens = Lens::new(
        [[700.0, 0.0, 320.0], [0.0, 700.0, 240.0], [0.0, 0.0, 1.0]],
        Distortion {
            k1: -0.2,
            k2: 0.05,
            ..Default::default()
        },
    )
    .unwrap();
    let sq = 0.03;
    let obj = pattern().object_points(sq);
    // (tilt, distance, allowed mean error): 13 px squares at 1.6 m.
    let cases = [
        ([0.2, 0.1, 0.0], 0.55, 0.3),
        ([0.2, 0.1, 0.0], 1.6, 0.35),
        ([0.0, 0.0, 0.785], 0.8, 0.3),
        ([0.0, 0.0, 1.57], 0.8, 0.3),
        ([0.0, 0.0, std::f64::consts::PI - 0.0016], 0.8, 0.3),
        ([0.9, 0.0, 0.0], 0.7, 0.3),
        // 8 px squares: found with the small ring.
        ([0.1, 0.1, 0.0], 2.5, 0.5),
    ];
    for (rv, z, tol) in cases {
        let r = rodrigues(&rv);
        let t = Vector3::new(0.0, 0.0, z) - r * Vector3::new(4.0 * sq, 2.5 * sq, 0.0);
        let pose = Pose {
            rvec: rv,
            t: [t.x, t.y, t.z],
        };
        let img = calib_ref::synth::render_board(&lens, &pose, pattern(), sq, [640, 480], 5);
        let truth: Vec<[f64; 2]> = obj
            .iter()
            .map(|x| project(&Intrinsics::from_lens(&lens), &pose, x).unwrap())
            .collect();
        let c = find_chessboard(&img, pattern(), &ChessboardConfig::default())
            .unwrap_or_else(|e| panic!("{rv:?} at {z} m: {e}"));
        let mean = c.iter().zip(&truth).map(|(a, b)| dist(*a, *b)).sum::<f64>() / 54.0;
        eprintln!("{rv:?} at {z} m: mean error {mean:.3} px");
        assert!(mean < tol, "{rv:?} at {z} m: mean error {mean} px");
    }
}

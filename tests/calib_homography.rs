//! Homographies against OpenCV's findHomography on calibration2.jpg, from two photos of one
//! board, and on degenerate input.
#![allow(clippy::needless_range_loop)]

mod calib_ref;
mod common;

use birdseye::calib::chessboard::{find_chessboard, ChessboardConfig};
use birdseye::calib::homography::{apply, find_homography, four_point, Mat3};
use birdseye::calib::stereo::RectifyWarp;
use birdseye::calib::{CalibError, Pattern};
use birdseye::camera::{Distortion, Lens};
use birdseye::Gray8;
use serde_json::Value;

fn reference() -> Value {
    let path = common::opencv_ref("homography_chessboard.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn mat(v: &Value) -> Mat3 {
    let mut h = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            h[r][c] = v[r][c].as_f64().unwrap();
        }
    }
    h
}

fn points(v: &Value) -> Vec<[f64; 2]> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        .collect()
}

fn grid() -> Vec<[f64; 2]> {
    let mut g = Vec::new();
    for j in 0..6 {
        for i in 0..9 {
            g.push([100.0 + 100.0 * i as f64, 100.0 + 100.0 * j as f64]);
        }
    }
    g
}

/// Largest distance between two mappings over the board's inner corners' area (destination
/// 100..900 x 100..600, sampled every 10 px through the inverse of `b`).
fn max_gap_over_board(a: &Mat3, b: &Mat3) -> f64 {
    max_gap(a, b, [100.0, 900.0], [100.0, 600.0])
}

/// The same over the whole board with its outer squares (destination 0..1000 x 0..700).
fn max_gap_with_outer_squares(a: &Mat3, b: &Mat3) -> f64 {
    max_gap(a, b, [0.0, 1000.0], [0.0, 700.0])
}

fn max_gap(a: &Mat3, b: &Mat3, xr: [f64; 2], yr: [f64; 2]) -> f64 {
    let binv = nalgebra::Matrix3::from_fn(|r, c| b[r][c])
        .try_inverse()
        .unwrap();
    let binv = birdseye::calib::homography::from_matrix(&binv);
    let mut worst = 0.0f64;
    let (nx, ny) = (
        ((xr[1] - xr[0]) / 10.0) as usize,
        ((yr[1] - yr[0]) / 10.0) as usize,
    );
    for y in 0..=ny {
        for x in 0..=nx {
            let d = [xr[0] + x as f64 * 10.0, yr[0] + y as f64 * 10.0];
            let s = apply(&binv, d).unwrap();
            let p = apply(a, s).unwrap();
            worst = worst.max((p[0] - d[0]).hypot(p[1] - d[1]));
        }
    }
    worst
}

fn udacity_lens() -> Lens {
    let r = calib_ref::udacity();
    Lens::new(r.k, Distortion::from_slice(&r.dist).unwrap()).unwrap()
}

#[test]
fn opencv_points_give_opencv_homography() {
    let r = reference();
    let u = &r["images"][0]["undistorted_corners"];
    let src = points(&u["src_points"]);
    let cv_ransac = mat(&u["findHomography_RANSAC"]["H"]);
    let cv_ls = mat(&u["findHomography_method0_least_squares"]["H"]);
    let fit = find_homography(&src, &grid(), Some(3.0)).unwrap();
    let gap = max_gap_over_board(&fit.h, &cv_ransac);
    let gap_outer = max_gap_with_outer_squares(&fit.h, &cv_ransac);
    let ls = find_homography(&src, &grid(), None).unwrap();
    let gap_ls = max_gap_with_outer_squares(&ls.h, &cv_ls);
    eprintln!(
        "RANSAC: {} inliers (OpenCV 51), {gap:.3} px from OpenCV over the inner corners, {gap_outer:.3} px with the outer squares; least squares {gap_ls:.4} px",
        fit.n_inliers
    );
    assert!(gap < 1.0, "RANSAC mapping {gap} px from OpenCV's");
    assert!(
        gap_outer < 1.5,
        "RANSAC mapping {gap_outer} px from OpenCV's"
    );
    assert!(
        gap_ls < 0.05,
        "least-squares mapping {gap_ls} px from OpenCV's"
    );
    assert!(fit.n_inliers >= 48);
}

#[test]
fn our_corners_undistorted_give_opencv_homography() {
    let r = reference();
    let cv = mat(&r["images"][0]["undistorted_corners"]["findHomography_RANSAC"]["H"]);
    let lens = udacity_lens();
    let img = Gray8::load(
        &common::data_dir().join("udacity_advanced_lane_lines/camera_cal/calibration2.jpg"),
    )
    .unwrap();
    let corners = find_chessboard(
        &img,
        Pattern::new(9, 6).unwrap(),
        &ChessboardConfig::default(),
    )
    .unwrap();
    let src: Vec<[f64; 2]> = corners
        .iter()
        .map(|p| {
            let (u, v) = lens.undistort_pixel(p[0], p[1]);
            [u, v]
        })
        .collect();
    let fit = find_homography(&src, &grid(), Some(3.0)).unwrap();
    let gap = max_gap_over_board(&fit.h, &cv);
    eprintln!("our corners: {gap:.3} px from OpenCV over the board");
    assert!(gap < 1.0, "{gap}");
}

#[test]
fn from_two_photos_of_one_board() {
    // Perspective view: calibration2.jpg undistorted; top-down view: OpenCV's warp of it.
    let r = reference();
    let cv = mat(&r["images"][0]["undistorted_corners"]["findHomography_RANSAC"]["H"]);
    let lens = udacity_lens();
    let photo = Gray8::load(
        &common::data_dir().join("udacity_advanced_lane_lines/camera_cal/calibration2.jpg"),
    )
    .unwrap();
    let undistorted = RectifyWarp::undistort(&lens, &lens.k, [1280, 720])
        .unwrap()
        .remap_gray(&photo)
        .unwrap();
    let top = Gray8::load(&common::opencv_ref(
        "calibration2_homography_warp_1000x700.png",
    ))
    .unwrap();
    let pattern = Pattern::new(9, 6).unwrap();
    let fit = birdseye::calib::chessboard::homography_between(
        &undistorted,
        &top,
        pattern,
        Some(3.0),
        // The undistorted photo's outer squares leave the image: only the corners matter here.
        &ChessboardConfig {
            outer_square_fraction: 0.0,
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let gap = max_gap_over_board(&fit.h, &cv);
    eprintln!(
        "two photos: {gap:.3} px from OpenCV over the board, rms {:.3}",
        fit.rms
    );
    assert!(gap < 1.5, "{gap}");
}

#[test]
fn ransac_rejects_outliers() {
    let h = [[1.1, 0.05, 20.0], [-0.03, 0.95, 10.0], [1e-4, -2e-4, 1.0]];
    let mut src = Vec::new();
    let mut dst = Vec::new();
    for k in 0..60 {
        let p = [(k % 10) as f64 * 50.0 + 7.0, (k / 10) as f64 * 40.0 + 3.0];
        let mut q = apply(&h, p).unwrap();
        if k % 6 == 0 {
            q[0] += 40.0 + k as f64;
            q[1] -= 25.0;
        }
        src.push(p);
        dst.push(q);
    }
    let fit = find_homography(&src, &dst, Some(2.0)).unwrap();
    assert_eq!(fit.n_inliers, 50);
    for (k, &inl) in fit.inliers.iter().enumerate() {
        assert_eq!(inl, k % 6 != 0, "point {k}");
    }
    for r in 0..3 {
        for c in 0..3 {
            assert!((fit.h[r][c] - h[r][c]).abs() < 1e-6 * (1.0 + h[r][c].abs()));
        }
    }
    // Without RANSAC the outliers pull the fit away.
    let ls = find_homography(&src, &dst, None).unwrap();
    assert!(ls.rms > 5.0);
}

#[test]
fn four_point_matches_find_homography_on_four_pairs() {
    let src = [[10.0, 10.0], [300.0, 20.0], [320.0, 240.0], [5.0, 200.0]];
    let dst = [[0.0, 0.0], [400.0, 0.0], [400.0, 300.0], [0.0, 300.0]];
    let exact = four_point(&src, &dst).unwrap();
    let fit = find_homography(&src, &dst, Some(1.0)).unwrap();
    for r in 0..3 {
        for c in 0..3 {
            assert!((exact[r][c] - fit.h[r][c]).abs() < 1e-8 * (1.0 + exact[r][c].abs()));
        }
    }
}

#[test]
fn degenerate_point_sets_are_clear_errors() {
    let line = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0], [4.0, 4.0]];
    let any = [
        [0.0, 0.0],
        [10.0, 0.0],
        [10.0, 10.0],
        [0.0, 10.0],
        [5.0, 3.0],
    ];
    let e = find_homography(&line, &any, Some(3.0)).unwrap_err();
    assert!(
        matches!(e, CalibError::Degenerate(_)) && e.to_string().contains("collinear"),
        "{e}"
    );
    let dup = [
        [0.0, 0.0],
        [0.0, 0.0],
        [10.0, 10.0],
        [10.0, 10.0],
        [0.0, 0.0],
    ];
    let e = find_homography(&dup, &any, None).unwrap_err();
    assert!(e.to_string().contains("distinct"), "{e}");
    let e = find_homography(&any[..3], &any[..3], None).unwrap_err();
    assert!(e.to_string().contains("4"), "{e}");
    let e = find_homography(&any, &any[..4], None).unwrap_err();
    assert!(e.to_string().contains("destination"), "{e}");
    let mut nan = any;
    nan[2][1] = f64::NAN;
    assert!(find_homography(&nan, &any, None).is_err());
    let three_on_a_line = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 5.0]];
    let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let e = four_point(&three_on_a_line, &sq).unwrap_err();
    assert!(e.to_string().contains("collinear"), "{e}");
    let e = four_point(&sq, &[[0.0, 0.0], [0.0, 0.0], [1.0, 1.0], [0.0, 1.0]]).unwrap_err();
    assert!(e.to_string().contains("destination"), "{e}");
    assert!(find_homography(&any, &any, Some(-1.0)).is_err());
}

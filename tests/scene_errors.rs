//! Bad input gives a typed error naming the problem, never a panic.

mod scene_common;

use birdseye::scene::measure;
use birdseye::scene::vanishing::{self, RansacConfig};
use birdseye::scene::vp_calibration::{calibrate, calibrate_lines, Estimator, LineSet};
use birdseye::scene::{Pose, RoadCamera, SceneError};
use birdseye::Error;
use scene_common::*;

fn lines() -> LineSet {
    truth(&wide_camera(), 1280, 720).line_set()
}

fn scene_err(e: Error) -> SceneError {
    match e {
        Error::Scene(s) => s,
        other => panic!("expected a scene error, got {other}"),
    }
}

#[test]
fn fewer_than_two_lines_of_a_kind() {
    let mut l = lines();
    l.vertical.truncate(1);
    let e =
        scene_err(calibrate_lines(&l, None, HEIGHT, None, &Estimator::LeastSquares).unwrap_err());
    assert!(
        matches!(
            e,
            SceneError::TooFewLines {
                kind: "vertical",
                needed: 2,
                got: 1
            }
        ),
        "{e}"
    );
    let mut l = lines();
    l.road.clear();
    let e = scene_err(
        calibrate_lines(
            &l,
            None,
            HEIGHT,
            None,
            &Estimator::Ransac(RansacConfig::default()),
        )
        .unwrap_err(),
    );
    assert!(
        matches!(
            e,
            SceneError::TooFewLines {
                kind: "road",
                got: 0,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("at least 2 road lines"));
}

#[test]
fn parallel_lines() {
    let mut l = lines();
    l.vertical = vec![
        [100.0, 0.0, 100.0, 300.0],
        [400.0, 50.0, 400.0, 200.0],
        [700.0, 10.0, 700.0, 500.0],
    ];
    let e =
        scene_err(calibrate_lines(&l, None, HEIGHT, None, &Estimator::LeastSquares).unwrap_err());
    assert!(
        matches!(e, SceneError::ParallelLines { kind: "vertical" }),
        "{e}"
    );
    let e = scene_err(
        vanishing::intersect(&[0.0, 0.0, 5.0, 5.0], &[0.0, 10.0, 5.0, 15.0], "road").unwrap_err(),
    );
    assert!(matches!(e, SceneError::ParallelLines { .. }), "{e}");
}

#[test]
fn degenerate_and_nan_lines() {
    let mut l = lines();
    l.road[2] = [10.0, 10.0, 10.0, 10.0];
    let e =
        scene_err(calibrate_lines(&l, None, HEIGHT, None, &Estimator::LeastSquares).unwrap_err());
    assert!(
        matches!(
            e,
            SceneError::DegenerateLine {
                kind: "road",
                index: 2
            }
        ),
        "{e}"
    );
    let mut l = lines();
    l.vertical[0][3] = f64::NAN;
    let e =
        scene_err(calibrate_lines(&l, None, HEIGHT, None, &Estimator::LeastSquares).unwrap_err());
    assert!(
        matches!(
            e,
            SceneError::DegenerateLine {
                kind: "vertical",
                index: 0
            }
        ),
        "{e}"
    );
}

#[test]
fn inconsistent_vanishing_points() {
    // The "vertical" lines meet above the image on the same side as the road point.
    let mut l = lines();
    l.vertical = vec![[500.0, 300.0, 520.0, 100.0], [800.0, 300.0, 760.0, 100.0]];
    let e = scene_err(
        calibrate_lines(
            &l,
            Some((639.5, 359.5)),
            HEIGHT,
            None,
            &Estimator::LeastSquares,
        )
        .unwrap_err(),
    );
    assert!(
        matches!(e, SceneError::NoRealFocalLength { value } if value > 0.0),
        "{e}"
    );
}

#[test]
fn nan_or_zero_height_and_nan_points() {
    let l = lines();
    for h in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = calibrate_lines(&l, None, h, None, &Estimator::LeastSquares).unwrap_err();
        assert!(e.to_string().contains("height"), "{h}: {e}");
    }
    assert!(
        RoadCamera::pinhole(1000.0, 640.0, 360.0, Pose::from_degrees(0.0, 5.0, 0.0, 0.0)).is_err()
    );
    assert!(RoadCamera::pinhole(
        1000.0,
        640.0,
        360.0,
        Pose::from_degrees(f64::NAN, 5.0, 0.0, 1.2)
    )
    .is_err());
    let e = calibrate((f64::NAN, 1.0), (0.0, 5000.0), (0.0, 0.0), 1.2, None).unwrap_err();
    assert!(e.to_string().contains("road vanishing point"), "{e}");
    let cam = wide_camera();
    let e = cam.unproject(f64::NAN, 500.0).unwrap_err();
    assert!(e.to_string().contains("pixel u"), "{e}");
    let e =
        measure::lane_departure(&cam, (600.0, 600.0), (620.0, 500.0), f64::NAN, 0.0).unwrap_err();
    assert!(e.to_string().contains("half width"), "{e}");
    let e = measure::vehicle_distance(&cam, [600.0, 400.0, f64::NAN, 40.0], 1.0).unwrap_err();
    assert!(e.to_string().contains("vehicle box"), "{e}");
    let e = measure::vehicle_distance(&cam, [600.0, 400.0, 0.0, 40.0], 1.0).unwrap_err();
    assert!(e.to_string().contains("width and height"), "{e}");
}

#[test]
fn points_at_or_above_the_horizon() {
    let cam = wide_camera();
    let t = truth(&cam, 1280, 720);
    let hv = t.road_vanishing_point;
    for (u, v) in [(hv[0], hv[1]), (hv[0], hv[1] - 50.0), (640.0, 0.0)] {
        let e = scene_err(cam.unproject_ideal(u, v).unwrap_err());
        assert!(matches!(e, SceneError::AboveHorizon { .. }), "{e}");
    }
    let e = scene_err(
        measure::lane_departure(&cam, (600.0, 700.0), (640.0, 50.0), 0.9, 0.0).unwrap_err(),
    );
    assert!(matches!(e, SceneError::AboveHorizon { .. }), "{e}");
    let e = scene_err(measure::vehicle_distance(&cam, [600.0, 20.0, 80.0, 60.0], 1.5).unwrap_err());
    assert!(matches!(e, SceneError::AboveHorizon { .. }), "{e}");
    assert!(e.to_string().contains("horizon"));
}

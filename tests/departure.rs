//! The departure tracker on known lanes: curvature of a curved lane, time to line crossing of
//! a constant drift, warnings on either side with confirmation, minimum duration and
//! hysteresis, lost lines; and the vehicles file's errors and warnings.

use std::path::Path;

use birdseye::departure::{DepartureOptions, DepartureTracker, LaneLines, Warning};
use birdseye::vehicles::{self, VehicleBoxes};

/// A lane `width` wide centred `offset` left of the car, bending with curvature `kappa`.
fn lane(offset: f64, kappa: f64, width: f64) -> LaneLines {
    LaneLines {
        left: Some([0.5 * kappa, 0.0, -0.5 * width - offset]),
        right: Some([0.5 * kappa, 0.0, 0.5 * width - offset]),
    }
}

#[test]
fn curvature_radius_at_the_car_and_ahead() {
    let mut tr = DepartureTracker::new(DepartureOptions::default()).unwrap();
    let rec = tr.update(0.0, lane(0.0, -1.0 / 450.0, 3.7)).unwrap();
    assert!((rec.curvature_radius_m.unwrap() - 450.0).abs() < 1e-6);
    assert!(rec.curvature_per_m.unwrap() < 0.0, "bends left");
    // 20 m ahead the parabola's radius grows by (1 + (2 a y)²)^1.5.
    let mut ahead = DepartureTracker::new(DepartureOptions {
        look_ahead_m: 20.0,
        ..Default::default()
    })
    .unwrap();
    let rec = ahead.update(0.0, lane(0.0, 1.0 / 450.0, 3.7)).unwrap();
    let slope: f64 = 20.0 / 450.0;
    let want = 450.0 * (1.0 + slope * slope).powf(1.5);
    assert!((rec.curvature_radius_m.unwrap() - want).abs() < 1e-6);
    let straight = tr.update(0.04, lane(0.0, 0.0, 3.7)).unwrap();
    assert_eq!(straight.curvature_radius_m, None);
}

#[test]
fn time_to_crossing_of_a_steady_drift_to_the_left() {
    let mut tr = DepartureTracker::new(DepartureOptions::default()).unwrap();
    let speed = -0.3;
    let mut last = None;
    for k in 0..20 {
        let t = k as f64 / 25.0;
        last = Some(tr.update(t, lane(0.1 + speed * t, 0.0, 3.6)).unwrap());
    }
    let rec = last.unwrap();
    let offset = 0.1 + speed * 19.0 / 25.0;
    let left = 1.8 + offset - 0.9;
    assert!((rec.lateral_speed_mps.unwrap() - speed).abs() < 1e-9);
    assert!((rec.time_to_crossing_s.unwrap() - left / 0.3).abs() < 1e-6);
    assert_eq!(rec.warning, Warning::None);
}

fn warnings(options: DepartureOptions, offsets: &[f64], dt: f64) -> Vec<Warning> {
    let mut tr = DepartureTracker::new(options).unwrap();
    offsets
        .iter()
        .enumerate()
        .map(|(k, &d)| tr.update(k as f64 * dt, lane(d, 0.0, 3.6)).unwrap().warning)
        .collect()
}

#[test]
fn warnings_confirm_hold_and_release() {
    use Warning::{Left as L, None as N};
    // Left side over its line when the offset is below -0.9.
    let wobble = [-0.8, -0.95, -0.85, -0.8, -0.8, -0.8, -0.8, -0.8];
    // Shown at once, held for the minimum 0.3 s although the car is back after one frame.
    let got = warnings(DepartureOptions::default(), &wobble, 0.1);
    assert_eq!(got, vec![N, L, L, L, N, N, N, N]);
    // With a 0.15 s confirmation the one-frame touch never fires...
    let confirm = DepartureOptions {
        confirm_s: 0.15,
        ..Default::default()
    };
    assert!(warnings(confirm, &wobble, 0.1).iter().all(|w| *w == N));
    // ...but a lasting one does, once it has lasted 0.15 s (at the frame 0.2 s after it began).
    let lasting = [
        -0.8, -0.95, -0.96, -0.97, -0.97, -0.8, -0.8, -0.8, -0.8, -0.8,
    ];
    assert_eq!(
        warnings(confirm, &lasting, 0.1),
        vec![N, N, N, L, L, L, N, N, N, N]
    );
    // An early warning from the time to crossing (0.5 m/s towards the line, 0.95 s threshold).
    let tlc = DepartureOptions {
        tlc_warn_s: Some(0.95),
        ..Default::default()
    };
    let drift: Vec<f64> = (0..10).map(|k| -0.5 * k as f64 * 0.1).collect();
    let got = warnings(tlc, &drift, 0.1);
    // Offset -0.4 at k = 8 leaves 0.5 m (1 s), at k = 9 0.45 m (0.9 s).
    assert_eq!(got.iter().position(|w| *w == L), Some(9), "{got:?}");
}

#[test]
fn lost_lines_and_bad_input() {
    let mut tr = DepartureTracker::new(DepartureOptions::default()).unwrap();
    let none = tr
        .update(
            0.0,
            LaneLines {
                left: None,
                right: None,
            },
        )
        .unwrap();
    assert_eq!(none.lateral_offset_m, None);
    assert_eq!(none.warning, Warning::None);
    let only_right = tr
        .update(
            0.04,
            LaneLines {
                left: None,
                right: Some([0.0, 0.0, 1.0]),
            },
        )
        .unwrap();
    assert_eq!(only_right.lane_width_m, None);
    assert!((only_right.right_m.unwrap() - 0.1).abs() < 1e-12);
    assert!(tr
        .update(
            f64::NAN,
            LaneLines {
                left: None,
                right: None
            }
        )
        .is_err());
    let bad = LaneLines {
        left: Some([0.0, f64::INFINITY, 0.0]),
        right: None,
    };
    assert!(tr.update(1.0, bad).is_err());
    let e = DepartureTracker::new(DepartureOptions {
        half_width_m: -1.0,
        ..Default::default()
    })
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("half width"), "{e}");
}

#[test]
fn vehicles_file_errors_and_warnings() {
    let dir = std::env::temp_dir().join(format!("birdseye-departure-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("boxes.jsonl");
    std::fs::write(
        &path,
        "{\"frame\": 0, \"boxes\": [[600, 400, 80, 60], [1250, 400, 80, 60]]}\n{\"frame\": 1, \"boxes\": [[1, 2]]}\n",
    )
    .unwrap();
    let e = VehicleBoxes::load(&path).unwrap_err().to_string();
    assert!(e.contains("boxes.jsonl, line 2"), "{e}");
    std::fs::write(
        &path,
        "{\"frame\": 0, \"boxes\": [[600, 400, 80, 60], [1250, 400, 80, 60], [600, 100, 80, 60]]}\n{\"frame\": 9, \"boxes\": []}\n",
    )
    .unwrap();
    let boxes = VehicleBoxes::load(&path).unwrap();
    let e = boxes.check_frames(5).unwrap_err().to_string();
    assert!(
        e.contains("frame 9 does not exist") && e.contains("boxes.jsonl"),
        "{e}"
    );
    let cam = birdseye::scene::drive::Drive::dash_camera(&Default::default()).unwrap();
    let recs = vehicles::measure(&cam, boxes.boxes(0), (1280, 720), 1.5);
    assert!(recs[0].distance_m.unwrap() > 4.0 && recs[0].warning.is_none());
    assert!(recs[1].distance_m.is_none());
    assert!(recs[1].warning.as_ref().unwrap().contains("not inside"));
    // A box whose bottom is above the horizon has no road point.
    assert!(recs[2].distance_m.is_none() && recs[2].warning.is_some());
    assert!(VehicleBoxes::load(Path::new("/nonexistent.jsonl")).is_err());
    std::fs::remove_dir_all(&dir).ok();
}

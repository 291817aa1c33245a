//! Road-only calibration (issue 12): the focal length known, the lane markings' vanishing
//! point gives tilt and pan, the roll comes from the scene or is assumed (and says so), the
//! height from a known lane width; pooled over a drive with curved frames and outliers dropped;
//! implausible cameras refused with their reasons.

mod common;
mod scene_common;

use std::path::{Path, PathBuf};
use std::process::Command;

use birdseye::camera::{CameraFile, Distortion, Lens};
use birdseye::scene::auto::{self, DriveSettings};
use birdseye::scene::synth::{self, Scene};
use birdseye::scene::vanishing::Segment;
use birdseye::scene::vp_calibration::{
    self, Calibration, CalibrationStats, LaneSpacing, LineSet, MeanStd, Plausibility, Provenance,
    RollChoice, Source,
};
use birdseye::scene::{Pose, RoadCamera, SceneError};
use birdseye::source::FrameSource;
use birdseye::Error;
use scene_common::*;

/// OpenCV's checkerboard calibration of the Udacity camera.
fn udacity_lens() -> Lens {
    let cal: serde_json::Value =
        birdseye::json::read_json(&common::opencv_ref("udacity_calibration.json")).unwrap();
    let k: [[f64; 3]; 3] = serde_json::from_value(cal["camera_matrix"].clone()).unwrap();
    let d: Vec<f64> = serde_json::from_value(cal["dist_coeffs_k1k2p1p2k3"].clone()).unwrap();
    Lens::new(k, Distortion::from_slice(&d).unwrap()).unwrap()
}

fn test_images() -> PathBuf {
    common::data_dir().join("udacity_advanced_lane_lines/test_images")
}

/// The lane lines' vanishing point measured independently of the crate (OpenCV undistortion,
/// the yellow / white marking pixels of the two ego lines fitted row by row, see the note):
/// straight_lines1 (639.7, 420.9), straight_lines2 (638.6, 417.7), which with the
/// checkerboard's K give tilt -1.578 / -1.416 and pan 1.565 / 1.619 degrees. (The issue's
/// -1.36 / 1.15 came from a vanishing point near (648, 416); the marked lines do not meet there.)
const UDACITY_TILT: f64 = -1.50;
const UDACITY_PAN: f64 = 1.59;

fn udacity_settings(lens: &Lens) -> DriveSettings {
    let mut s = DriveSettings::new(0.5 * (lens.fx() + lens.fy()));
    s.principal_point = Some((lens.cx(), lens.cy()));
    s
}

#[test]
fn udacity_straight_lines_road_only() {
    let lens = udacity_lens();
    let s = udacity_settings(&lens);
    for names in [
        vec!["straight_lines1.jpg"],
        vec!["straight_lines2.jpg"],
        vec!["straight_lines1.jpg", "straight_lines2.jpg"],
    ] {
        let paths: Vec<PathBuf> = names.iter().map(|n| test_images().join(n)).collect();
        let frames = auto::gray_frames(FrameSource::open(&paths).unwrap());
        let d = auto::calibrate_drive(frames, Some(&lens), &s).unwrap();
        let [r, t, p] = d.calibration.pose.degrees();
        eprintln!(
            "{names:?}: roll {r:.3} ({:?}: {}), tilt {t:.3}, pan {p:.3}, height {:.3} m ({}); vp {:?}; rejected {:?}",
            d.provenance.roll, d.provenance.roll_note, d.calibration.pose.height, d.provenance.height_note, d.calibration.road_vp, d.rejected
        );
        assert_eq!(d.used.len(), names.len(), "{:?}", d.rejected);
        assert!(r.abs() < 0.5, "roll {r}");
        assert!((t - UDACITY_TILT).abs() < 0.3, "tilt {t}");
        assert!((p - UDACITY_PAN).abs() < 0.3, "pan {p}");
        let h = d.calibration.pose.height;
        assert!((1.1..1.6).contains(&h), "height {h}");
        assert_eq!(d.provenance.focal, Source::Given);
        assert_eq!(d.provenance.height, Source::Measured);
        vp_calibration::check_plausible(
            &d.calibration,
            1280,
            &d.provenance,
            Some(&d.per_frame),
            &Plausibility::default(),
        )
        .unwrap();
    }
}

/// All eight test images: the curved ones (test1..6 bend, or show too little) are dropped by
/// the straightness filter; the result is that of the straight ones.
#[test]
fn udacity_all_test_images_keep_the_straight_ones() {
    let lens = udacity_lens();
    let s = udacity_settings(&lens);
    let frames = auto::gray_frames(FrameSource::open(&[test_images()]).unwrap());
    let d = auto::calibrate_drive(frames, Some(&lens), &s).unwrap();
    let [r, t, p] = d.calibration.pose.degrees();
    eprintln!(
        "all 8: used {:?}; rejected {:?}; roll {r:.3}, tilt {t:.3}, pan {p:.3}, height {:.3}",
        d.used, d.rejected, d.calibration.pose.height
    );
    assert_eq!(d.frames_read, 8);
    for n in ["straight_lines1.jpg", "straight_lines2.jpg"] {
        assert!(d.used.iter().any(|u| u.ends_with(n)), "{n} not used");
    }
    assert!(r.abs() < 0.5, "roll {r}");
    assert!((t - UDACITY_TILT).abs() < 0.3, "tilt {t}");
    assert!((p - UDACITY_PAN).abs() < 0.3, "pan {p}");
    assert!((1.1..1.6).contains(&d.calibration.pose.height));
}

/// A synthetic drive with the poles removed: `frames` noisy copies of the marking edges.
fn pole_free_frames(cam: &RoadCamera, w: u32, h: u32, frames: usize, seed: u64) -> Vec<LineSet> {
    let t = synth::truth(cam, &Scene::highway().without_poles(), w, h).unwrap();
    assert!(t.poles.is_empty());
    noisy_frames(&t, 0.5, frames, seed)
}

fn as_segments(sets: &[LineSet]) -> Vec<auto::NamedSegments> {
    sets.iter()
        .enumerate()
        .map(|(k, l)| {
            let segs: Vec<Segment> = l.road.iter().chain(&l.vertical).copied().collect();
            (format!("frame {k}"), Ok((segs, l.image_size)))
        })
        .collect()
}

/// Scene::highway()'s ego lane: markings at X = -1.8 and 1.8 m, centre to centre.
const SYNTH_LANE: f64 = 3.6;

#[test]
fn synthetic_pole_free_drives_with_known_focal() {
    for (name, cam, w, h) in [
        ("wide", wide_camera(), 1280, 720),
        ("paper", paper_camera(), 640, 480),
    ] {
        let sets = pole_free_frames(&cam, w, h, 20, 21);
        let mut s = DriveSettings::new(cam.lens.fx());
        s.principal_point = Some((cam.lens.cx(), cam.lens.cy()));
        s.lane_width = SYNTH_LANE;
        // Scene::highway() has the ego lane and the one to its right, equally wide.
        s.roll = RollChoice::FromVerticals {
            min_vertical_lines: 4,
            lane_spacing: LaneSpacing::OneNeighbour,
            assumed: 0.0,
        };
        let d = auto::calibrate_drive_segments(as_segments(&sets).into_iter(), &s).unwrap();
        let e = angle_errors(&d.calibration.pose, &cam.pose);
        let he = d.calibration.pose.height / HEIGHT - 1.0;
        eprintln!(
            "{name} pole-free, 20 frames at 0.5 px: angle errors {e:?} deg (roll {:?}: {}), height {:+.3} %, per frame {:?}",
            d.provenance.roll,
            d.provenance.roll_note,
            100.0 * he,
            d.per_frame
        );
        assert_eq!(d.used.len(), 20, "{:?}", d.rejected);
        assert_ne!(
            d.provenance.roll,
            Source::Assumed,
            "{}",
            d.provenance.roll_note
        );
        for a in e {
            assert!(a.abs() < 0.05, "{name}: angle error {a}");
        }
        assert!(he.abs() < 0.02, "{name}: height error {:.2} %", 100.0 * he);
    }
}

/// With poles, the roll comes from them (as before) and the angles are as good.
#[test]
fn synthetic_drive_with_poles_measures_the_roll_from_them() {
    let cam = wide_camera();
    let t = truth(&cam, 1280, 720);
    let sets = noisy_frames(&t, 0.5, 20, 4);
    let mut s = DriveSettings::new(650.0);
    s.principal_point = Some((639.5, 359.5));
    s.height = Some(HEIGHT);
    let d = auto::calibrate_drive_segments(as_segments(&sets).into_iter(), &s).unwrap();
    assert_eq!(d.provenance.roll, Source::Measured);
    assert!(
        d.provenance.roll_note.contains("vertical"),
        "{}",
        d.provenance.roll_note
    );
    assert_eq!(d.provenance.height, Source::Given);
    for a in angle_errors(&d.calibration.pose, &cam.pose) {
        assert!(a.abs() < 0.05, "{a}");
    }
}

/// A curved road is not used, and an outlier frame is dropped.
#[test]
fn curved_frames_and_outliers_are_dropped() {
    let cam = wide_camera();
    let mut curved = Scene::highway().without_poles();
    curved.curvature = 1.0 / 300.0;
    let tc = synth::truth(&cam, &curved, 1280, 720).unwrap();
    // The curved marking edges as chains of short chords, as a detector sees them.
    let mut curve_segs: Vec<Segment> = Vec::new();
    for m in &tc.markings {
        for e in &m.edges {
            for p in e.image_points.windows(2) {
                curve_segs.push([p[0][0], p[0][1], p[1][0], p[1][1]]);
            }
        }
    }
    let mut frames = as_segments(&pole_free_frames(&cam, 1280, 720, 10, 8));
    frames.push(("curve".into(), Ok((curve_segs, [1280, 720]))));
    // An outlier: the same lines shifted 40 px up (a pitch jolt of 3.5 degrees).
    let mut jolt = pole_free_frames(&cam, 1280, 720, 1, 99).remove(0);
    for s in jolt.road.iter_mut() {
        s[1] -= 40.0;
        s[3] -= 40.0;
    }
    frames.extend(
        as_segments(&[jolt])
            .into_iter()
            .map(|(_, v)| ("jolt".to_string(), v)),
    );
    let mut s = DriveSettings::new(650.0);
    s.principal_point = Some((639.5, 359.5));
    s.height = Some(HEIGHT);
    s.roll = RollChoice::Given(1.2f64.to_radians());
    let d = auto::calibrate_drive_segments(frames.into_iter(), &s).unwrap();
    eprintln!("rejected: {:?}", d.rejected);
    assert_eq!(d.frames_read, 12);
    assert_eq!(d.used.len(), 10);
    let why = |n: &str| d.rejected.iter().find(|r| r.0 == n).map(|r| r.1.clone());
    assert!(why("curve").is_some_and(|w| w.contains("bend") || w.contains("straight")));
    assert!(why("jolt").is_some_and(|w| w.contains("outlier")));
    for a in angle_errors(&d.calibration.pose, &cam.pose) {
        assert!(a.abs() < 0.05, "{a}");
    }
    // `every` and `max_frames` pick frames 0, 3, 6.
    let mut s2 = s;
    s2.every = 3;
    s2.max_frames = Some(3);
    let frames = as_segments(&pole_free_frames(&cam, 1280, 720, 10, 8));
    let d = auto::calibrate_drive_segments(frames.into_iter(), &s2).unwrap();
    assert_eq!(d.used, vec!["frame 0", "frame 3", "frame 6"]);
}

#[test]
fn pose_from_the_road_vanishing_point_is_exact() {
    for (r, t, p) in [
        (0.0, -1.36, 1.15),
        (1.2, 6.0, -1.5),
        (-1.899, -0.672, 2.424),
    ] {
        let pose = Pose::from_degrees(r, t, p, 1.3);
        let cam = RoadCamera::pinhole(1156.0, 671.3, 389.2, pose).unwrap();
        let vp = cam
            .project_ideal(nalgebra::Vector3::new(0.0, 1e12, 1.3))
            .unwrap();
        let est =
            vp_calibration::pose_from_road_vp(vp, (671.3, 389.2), 1156.0, r.to_radians(), 1.3)
                .unwrap();
        for e in angle_errors(&est, &pose) {
            assert!(e.abs() < 1e-6, "{e}");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Refusals

fn calib(focal: f64, roll: f64, tilt: f64, pan: f64) -> Calibration {
    let pose = Pose::from_degrees(roll, tilt, pan, 1.3);
    Calibration {
        focal,
        principal_point: [639.5, 359.5],
        pose,
        road_vp: [639.5, 300.0],
        vertical_vp: vp_calibration::implied_vertical_vp(&pose, focal, (639.5, 359.5)),
    }
}

fn prov(focal: Source, roll: Source) -> Provenance {
    Provenance {
        focal,
        focal_note: "test".into(),
        roll,
        roll_note: "from the vertical vanishing point of 2 lines".into(),
        height: Source::Given,
        height_note: "given".into(),
    }
}

fn refusal(r: birdseye::Result<()>) -> String {
    match r {
        Err(Error::Scene(SceneError::Implausible { what, advice })) => format!("{what}; {advice}"),
        other => panic!("expected a refusal, got {other:?}"),
    }
}

#[test]
fn implausible_cameras_are_refused_with_reasons() {
    let lim = Plausibility::default();
    let m = Source::Measured;
    let g = Source::Given;
    // The issue's roll of 47 degrees.
    let why = refusal(vp_calibration::check_plausible(
        &calib(1156.0, 47.24, -1.4, 1.6),
        1280,
        &prov(g, m),
        None,
        &lim,
    ));
    assert!(
        why.contains("roll 47.24") && why.contains("--roll-deg 0"),
        "{why}"
    );
    // f = 58.5 px from a few fragments: a 169 degree field of view.
    let why = refusal(vp_calibration::check_plausible(
        &calib(58.5, 0.0, 2.0, 0.0),
        1280,
        &prov(m, m),
        None,
        &lim,
    ));
    assert!(
        why.contains("field of view") && why.contains("--hfov-deg"),
        "{why}"
    );
    // f = 20000 px for 1280 px: 3.7 degrees.
    refusal(vp_calibration::check_plausible(
        &calib(20000.0, 0.0, 2.0, 0.0),
        1280,
        &prov(m, m),
        None,
        &lim,
    ));
    // A given focal length is not second-guessed.
    vp_calibration::check_plausible(
        &calib(20000.0, 0.0, 2.0, 0.0),
        1280,
        &prov(g, m),
        None,
        &lim,
    )
    .unwrap();
    // The road 40 degrees below the optical axis.
    let why = refusal(vp_calibration::check_plausible(
        &calib(1000.0, 0.0, -40.0, 0.0),
        1280,
        &prov(g, m),
        None,
        &lim,
    ));
    assert!(why.contains("optical axis"), "{why}");
    // Frames that disagree: roll 17 +/- 43 per frame.
    let ms = |mean, std| MeanStd { mean, std };
    let stats = CalibrationStats {
        frames: 8,
        focal: ms(1156.0, 0.0),
        roll_deg: ms(0.03, 43.0),
        tilt_deg: ms(-1.4, 0.1),
        pan_deg: ms(1.6, 0.1),
    };
    let why = refusal(vp_calibration::check_plausible(
        &calib(1156.0, 0.03, -1.4, 1.6),
        1280,
        &prov(g, m),
        Some(&stats),
        &lim,
    ));
    assert!(why.contains("disagree") && why.contains("roll"), "{why}");
    assert!(
        why.contains("--roll-deg 0 when the roll is what scatters"),
        "{why}"
    );
    // With the focal length measured too, the vertical vanishing point sets both it and the
    // roll, so a given roll alone cannot help: the advice is to give the focal length (a real
    // dash-cam video without poles, solidWhiteRight.mp4, scatters so).
    let why = refusal(vp_calibration::check_plausible(
        &calib(1156.0, 0.03, -1.4, 1.6),
        1280,
        &prov(m, m),
        Some(&stats),
        &lim,
    ));
    assert!(
        why.contains("disagree") && why.contains("--hfov-deg"),
        "{why}"
    );
    assert!(!why.contains("when the roll is what scatters"), "{why}");
    let why = refusal(vp_calibration::check_plausible(
        &calib(1156.0, 47.24, -1.4, 1.6),
        1280,
        &prov(m, m),
        None,
        &lim,
    ));
    assert!(
        why.contains("roll 47.24") && why.contains("--focal PX"),
        "{why}"
    );
    // The same spread of an assumed roll is not a measurement: accepted.
    vp_calibration::check_plausible(
        &calib(1156.0, 0.0, -1.4, 1.6),
        1280,
        &prov(g, Source::Assumed),
        Some(&stats),
        &lim,
    )
    .unwrap();
    // Every synthetic camera of the tests passes.
    for (cam, w) in [(wide_camera(), 1280), (paper_camera(), 640)] {
        let c = Calibration {
            focal: cam.lens.fx(),
            principal_point: [cam.lens.cx(), cam.lens.cy()],
            pose: cam.pose,
            road_vp: [0.0, 0.0],
            vertical_vp: [0.0, 0.0],
        };
        vp_calibration::check_plausible(&c, w, &prov(m, m), None, &lim).unwrap();
    }
}

/// Six copies of one line do not pin a vanishing point down: an error, not a confident pose.
#[test]
fn identical_lines_do_not_give_a_pose() {
    let seg = [200.0, 700.0, 600.0, 420.0];
    let lines = LineSet {
        image_size: [1280, 720],
        road: vec![seg; 6],
        vertical: vec![],
    };
    let e = vp_calibration::calibrate_line_set(
        &lines,
        None,
        Some((1000.0, "given".into())),
        RollChoice::Given(0.0),
        Some(1.3),
        3.7,
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            Error::Scene(SceneError::Unconstrained {
                kind: "road",
                count: 6,
                ..
            })
        ),
        "{e}"
    );
    // Six copies of a vertical line: no roll from them (assumed, and said so).
    let mut l = truth(&wide_camera(), 1280, 720).line_set();
    l.vertical = vec![[100.0, 100.0, 102.0, 600.0]; 6];
    let (_, p) = vp_calibration::calibrate_line_set(
        &l,
        None,
        Some((650.0, "given".into())),
        RollChoice::default(),
        Some(1.3),
        3.6,
    )
    .unwrap();
    assert_eq!(p.roll, Source::Assumed, "{}", p.roll_note);
    assert!(p.roll_note.contains("assumed"), "{}", p.roll_note);
}

// ---------------------------------------------------------------------------------------------
// The command line

fn birdseye(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_birdseye"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
    )
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("birdseye_road_{tag}_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn udacity_camera_file(dir: &Path) -> PathBuf {
    let p = dir.join("udacity_intrinsics.json");
    CameraFile::from_lens(&udacity_lens(), Some([1280, 720]))
        .save(&p)
        .unwrap();
    p
}

#[test]
fn cli_road_only_on_a_udacity_frame() {
    let dir = temp_dir("udacity");
    let intr = udacity_camera_file(&dir);
    let out_path = dir.join("cam.json");
    let img = test_images().join("straight_lines1.jpg");
    let (ok, out) = birdseye(&[
        "calibrate",
        "vanishing",
        "--auto",
        img.to_str().unwrap(),
        "--intrinsics",
        intr.to_str().unwrap(),
        "-o",
        out_path.to_str().unwrap(),
    ]);
    assert!(ok, "{out}");
    assert!(out.contains("1 frame"), "{out}");
    assert!(!out.contains("+/- 0.0000"), "{out}");
    assert!(out.contains("roll ASSUMED"), "{out}");
    let cam = CameraFile::load(&out_path).unwrap();
    let src = &cam.extra["calibration_sources"];
    assert_eq!(src["focal"], "given");
    assert_eq!(src["roll"], "assumed");
    assert_eq!(src["height"], "measured");
    let h = cam.extra["height_m"].as_f64().unwrap();
    assert!((1.1..1.6).contains(&h), "{h}");
    // `measure` then reads the ego lane: the left marking's inner edge.
    let (ok, out) = birdseye(&[
        "measure",
        "--camera",
        out_path.to_str().unwrap(),
        "--lane",
        "300,690,560,490",
        "--json",
    ]);
    assert!(ok, "{out}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn cli_refusals_and_accept() {
    let dir = temp_dir("refuse");
    // A camera rolled 15 degrees, its poles marked: measured, refused, kept with --accept.
    let cam =
        RoadCamera::pinhole(650.0, 639.5, 359.5, Pose::from_degrees(15.0, 6.0, 0.0, 1.3)).unwrap();
    let t = synth::truth(&cam, &Scene::highway(), 1280, 720).unwrap();
    let lines = dir.join("lines.json");
    birdseye::json::write_json(&lines, &t.line_set()).unwrap();
    let out_path = dir.join("c.json");
    let args = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = [
            "calibrate",
            "vanishing",
            "--lines",
            lines.to_str().unwrap(),
            "--focal",
            "650",
            "--height",
            "1.3",
            "-o",
            out_path.to_str().unwrap(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let run = |extra: &[&str]| {
        let a = args(extra);
        birdseye(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let (ok, out) = run(&[]);
    assert!(
        !ok && out.contains("roll 15.00") && out.contains("--roll-deg 0"),
        "{out}"
    );
    assert!(out.contains("--accept"), "{out}");
    assert!(!out_path.exists());
    let (ok, out) = run(&["--accept"]);
    assert!(ok && out.contains("warning"), "{out}");
    assert!(out_path.exists());
    // --roll-deg gives the roll: accepted, and the file says it was given.
    let (ok, out) = run(&["--roll-deg", "0"]);
    assert!(ok, "{out}");
    let c = CameraFile::load(&out_path).unwrap();
    assert_eq!(c.extra["calibration_sources"]["roll"], "given");
    // Six identical road lines with --focal.
    let same = dir.join("same.json");
    std::fs::write(
        &same,
        r#"{"image_size":[1280,720],"road":[[200,700,600,420],[200,700,600,420],[200,700,600,420],[200,700,600,420],[200,700,600,420],[200,700,600,420]],"vertical":[]}"#,
    )
    .unwrap();
    let (ok, out) = birdseye(&[
        "calibrate",
        "vanishing",
        "--lines",
        same.to_str().unwrap(),
        "--focal",
        "1000",
        "--height",
        "1.3",
        "-o",
        dir.join("same_cam.json").to_str().unwrap(),
    ]);
    assert!(!ok && out.contains("do not constrain"), "{out}");
    // `measure` with an absurd height errors instead of printing null.
    let absurd = dir.join("absurd.json");
    let mut f = RoadCamera::pinhole(650.0, 639.5, 359.5, Pose::from_degrees(0.0, 6.0, 0.0, 1.3))
        .unwrap()
        .to_camera_file(Some([1280, 720]));
    f.extra.insert("height_m".into(), serde_json::json!(1e308));
    f.save(&absurd).unwrap();
    let (ok, out) = birdseye(&[
        "measure",
        "--camera",
        absurd.to_str().unwrap(),
        "--lane",
        "300,700,500,500",
        "--json",
    ]);
    // Refused, naming the field: by the camera loader's range check (or, for a camera built
    // in memory, by the measurement's finiteness check).
    assert!(
        !ok && !out.contains("null") && out.contains("height_m"),
        "{out}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// solidWhiteRight.mp4 (no calibration exists): road-only with an assumed field of view. The
/// lane width in metres barely depends on it (a near-level camera sees a lane line's image
/// slope du/dv = X / h whatever f is), so the height from the lane width is nearly the same
/// for 50, 60 and 70 degrees; tilt and distances along the road scale with f instead.
#[test]
fn solid_white_right_video_with_an_assumed_field_of_view() {
    let video = common::data_dir().join("udacity_lane_lines_p1/solidWhiteRight.mp4");
    let mut heights = Vec::new();
    for fov in [50.0, 60.0, 70.0] {
        let mut s = DriveSettings::new(vp_calibration::focal_from_hfov(fov, 960).unwrap());
        s.every = 10;
        let frames = auto::gray_frames(FrameSource::open(std::slice::from_ref(&video)).unwrap());
        let d = auto::calibrate_drive(frames, None, &s).unwrap();
        let [r, t, p] = d.calibration.pose.degrees();
        eprintln!(
            "hfov {fov}: f {:.1} px, roll {r:.3} ({:?}), tilt {t:.3} +/- {:.3}, pan {p:.3} +/- {:.3}, height {:.4} m ({}), {} of {} frames",
            d.calibration.focal,
            d.provenance.roll,
            d.per_frame.tilt_deg.std,
            d.per_frame.pan_deg.std,
            d.calibration.pose.height,
            d.provenance.height_note,
            d.used.len(),
            d.frames_read
        );
        assert!(d.used.len() >= 15, "{:?}", d.rejected);
        assert!(r.abs() < 0.5);
        assert!((1.0..1.6).contains(&d.calibration.pose.height));
        vp_calibration::check_plausible(
            &d.calibration,
            960,
            &d.provenance,
            Some(&d.per_frame),
            &Plausibility::default(),
        )
        .unwrap();
        heights.push(d.calibration.pose.height);
    }
    let change = heights[0] / heights[2] - 1.0;
    eprintln!(
        "lane width at a fixed height changes by {:.3} % from 50 to 70 degrees ({:.4} %/deg)",
        100.0 * change,
        100.0 * change / 20.0
    );
    assert!(change.abs() < 0.01, "{change}");
}

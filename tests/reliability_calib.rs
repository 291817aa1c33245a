//! Hostile calibration input: extreme finite camera values end the solvers with an error
//! instead of a hang; duplicate views and zero-baseline stereo pairs are refused with reasons;
//! camera, homography and line files are validated by one loader each, naming the file, the
//! field and the allowed range; nothing non-finite is ever written; writes are atomic.

mod calib_ref;
mod common;

use std::path::PathBuf;
use std::process::Command;
use std::sync::mpsc;
use std::time::Duration;

use birdseye::calib::dataset::{calibrate_detections, ImageDetection};
use birdseye::calib::files::{load_camera, load_line_set, HomographyFile, StereoFile, YamlWriter};
use birdseye::calib::intrinsics::{calibrate_camera, Options, View};
use birdseye::calib::model::{project, rodrigues, Intrinsics, Pose};
use birdseye::calib::stereo::stereo_calibrate;
use birdseye::calib::{CalibError, Pattern};
use birdseye::camera::{CameraFile, Distortion, Lens};
use birdseye::Error;
use nalgebra::Vector3;

const SIZE: [u32; 2] = [800, 600];
const SQUARE: f64 = 0.03;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("birdseye-reliab-calib-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn lens() -> Lens {
    Lens::new(
        [[720.0, 0.0, 405.0], [0.0, 718.0, 296.0], [0.0, 0.0, 1.0]],
        Distortion {
            k1: -0.2,
            k2: 0.05,
            ..Default::default()
        },
    )
    .unwrap()
}

fn left_poses() -> Vec<Pose> {
    [
        [0.45, 0.1, 0.02],
        [-0.4, 0.35, -0.05],
        [0.1, -0.5, 0.1],
        [-0.45, -0.25, 0.0],
        [0.5, 0.05, -0.1],
        [0.0, 0.5, 0.05],
    ]
    .iter()
    .enumerate()
    .map(|(i, &rv)| {
        let r = rodrigues(&rv);
        let centre = r * Vector3::new(4.0 * SQUARE, 2.5 * SQUARE, 0.0);
        let t = Vector3::new(-0.03, 0.0, 0.62 + 0.02 * i as f64) - centre;
        Pose {
            rvec: rv,
            t: [t.x, t.y, t.z],
        }
    })
    .collect()
}

fn relative() -> (nalgebra::Matrix3<f64>, Vector3<f64>) {
    (
        rodrigues(&[0.012, -0.035, 0.008]),
        Vector3::new(-0.12, 0.004, 0.002),
    )
}

/// Noise-free corner projections of a 9x6 board for a stereo rig.
fn stereo_views() -> (Vec<View>, Vec<View>) {
    let obj = Pattern::new(9, 6).unwrap().object_points(SQUARE);
    let intr = Intrinsics::from_lens(&lens());
    let (r, t) = relative();
    let view = |pose: &Pose| View {
        object: obj.clone(),
        image: obj
            .iter()
            .map(|x| project(&intr, pose, x).unwrap())
            .collect(),
    };
    let mut left = Vec::new();
    let mut right = Vec::new();
    for pl in left_poses() {
        let pr = Pose::from_rt(&(r * pl.rotation()), &(r * Vector3::from(pl.t) + t));
        left.push(view(&pl));
        right.push(view(&pr));
    }
    (left, right)
}

/// Runs `f` on a thread and fails the test if it has not returned after `limit`: a hang is a
/// failure, not a stuck test run.
fn within<T: Send + 'static>(limit: Duration, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(limit)
        .unwrap_or_else(|_| panic!("did not return within {limit:?} (hang)"))
}

fn extreme_lenses() -> Vec<Lens> {
    let mut out = Vec::new();
    for (fx, cx, p1) in [
        (1e-300, 1e308, 1e308),
        (1e-300, 1e308, -1e308),
        (1e300, -1e308, 1e308),
        (1e-300, 400.0, 0.0),
    ] {
        out.push(Lens {
            k: [[fx, 0.0, cx], [0.0, fx, 300.0], [0.0, 0.0, 1.0]],
            dist: Distortion {
                p1,
                ..Default::default()
            },
        });
    }
    out
}

#[test]
fn stereo_with_extreme_finite_camera_values_fails_fast() {
    let (left, right) = stereo_views();
    // Sanity: the same views calibrate with the true lens.
    let good = stereo_calibrate(&left, &right, &lens(), &lens(), SIZE, true).unwrap();
    let baseline = Vector3::from(good.t).norm();
    assert!((baseline - 0.12).abs() < 1e-3, "baseline {baseline}");
    for extreme in extreme_lenses() {
        for fixed in [true, false] {
            let (l, r) = (left.clone(), right.clone());
            let result = within(Duration::from_secs(60), move || {
                stereo_calibrate(&l, &r, &extreme, &extreme, SIZE, fixed).map(|s| s.t)
            });
            let e = result.expect_err("extreme camera must not calibrate");
            println!(
                "fx {:e} p1 {:e} fixed {fixed}: {e}",
                extreme.fx(),
                extreme.dist.p1
            );
        }
    }
}

#[test]
fn homography_dlt_on_extreme_points_returns() {
    let src: Vec<[f64; 2]> = (0..9)
        .map(|i| [1e300 * (i % 3) as f64, 1e-300 * (i / 3) as f64])
        .collect();
    let dst: Vec<[f64; 2]> = (0..9)
        .map(|i| [1e308 - i as f64, -1e308 * (i % 2) as f64])
        .collect();
    let r = within(Duration::from_secs(30), move || {
        birdseye::calib::homography::dlt(&src, &dst).map(|_| ())
    });
    assert!(r.is_err());
}

fn write_camera_json(name: &str, k: [[f64; 3]; 3], dist: [f64; 5]) -> PathBuf {
    let p = tmp(name);
    let v = serde_json::json!({"camera_matrix": k, "dist_coeffs": dist, "image_size": [800, 600]});
    std::fs::write(&p, v.to_string()).unwrap();
    p
}

fn write_camera_yaml(name: &str, k: [[f64; 3]; 3], dist: [f64; 5]) -> PathBuf {
    let p = tmp(name);
    let mut w = YamlWriter::new();
    w.int("image_width", 800)
        .int("image_height", 600)
        .matrix("camera_matrix", 3, 3, &k.concat())
        .matrix("distortion_coefficients", 1, 5, &dist);
    w.save(&p).unwrap();
    p
}

#[test]
fn calibrate_stereo_cli_refuses_extreme_camera_files_fast() {
    let pattern = Pattern::new(9, 6).unwrap();
    let (r, t) = relative();
    let mut left = Vec::new();
    let mut right = Vec::new();
    for (i, pl) in left_poses().iter().take(4).enumerate() {
        let pr = Pose::from_rt(&(r * pl.rotation()), &(r * Vector3::from(pl.t) + t));
        for (side, pose, list) in [("l", pl, &mut left), ("r", &pr, &mut right)] {
            let img =
                calib_ref::synth::render_board(&lens(), pose, pattern, SQUARE, SIZE, i as u64);
            let p = tmp(&format!("{side}{i}.png"));
            img.save(&p).unwrap();
            list.push(p.display().to_string());
        }
    }
    let k = [[1e-300, 0.0, 1e308], [0.0, 1e-300, 300.0], [0.0, 0.0, 1.0]];
    for (name, cam) in [
        (
            "json",
            write_camera_json("extreme.json", k, [0.0, 0.0, 1e308, 0.0, 0.0]),
        ),
        (
            "yaml",
            write_camera_yaml("extreme.yml", k, [0.0, 0.0, -1e308, 0.0, 0.0]),
        ),
    ] {
        let out = tmp(&format!("stereo_{name}.json"));
        let mut args: Vec<String> = [
            "calibrate",
            "stereo",
            "--pattern",
            "9x6",
            "--square",
            "0.03",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        args.push("--left".into());
        args.extend(left.iter().cloned());
        args.push("--right".into());
        args.extend(right.iter().cloned());
        for flag in ["--left-camera", "--right-camera"] {
            args.push(flag.into());
            args.push(cam.display().to_string());
        }
        args.push("-o".into());
        args.push(out.display().to_string());
        let o = within(Duration::from_secs(120), move || {
            Command::new(env!("CARGO_BIN_EXE_birdseye"))
                .args(&args)
                .output()
                .unwrap()
        });
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{name}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            err.contains("extreme.") && err.contains("camera_matrix") && err.contains("fx"),
            "{name}: {err}"
        );
        assert!(!out.exists());
    }
}

fn camera_err(text: &str, name: &str) -> String {
    let p = tmp(name);
    std::fs::write(&p, text).unwrap();
    let e = load_camera(&p).map(|_| ()).unwrap_err().to_string();
    assert!(e.contains(name), "{e}");
    e
}

#[test]
fn camera_files_are_checked_for_types_and_plausible_ranges() {
    let k = r#"[[1000, 0, 640], [0, 1000, 360], [0, 0, 1]]"#;
    let ok = format!(
        r#"{{"camera_matrix": {k}, "dist_coeffs": [-0.2, 0.05, 0, 0, 0], "image_size": [1280, 720], "tilt_deg": 5}}"#
    );
    let p = tmp("ok.json");
    std::fs::write(&p, &ok).unwrap();
    let (l, size) = load_camera(&p).unwrap();
    assert_eq!((l.fx(), size), (1000.0, Some([1280, 720])));
    // The same checks through CameraFile::load (what run, warp, bench, measure use).
    assert!(CameraFile::load(&p).is_ok());

    let e = camera_err(
        &ok.replace("\"tilt_deg\": 5", "\"tilt_deg\": \"5\""),
        "tilt_string.json",
    );
    assert!(
        e.contains("tilt_deg") && e.contains("wrong type") && e.contains("a string"),
        "{e}"
    );
    let e = camera_err(&ok.replace("-0.2,", "\"x\","), "dist_string.json");
    assert!(
        e.contains("dist_coeffs[0]") && e.contains("wrong type"),
        "{e}"
    );
    let e = camera_err(&ok.replace("-0.2,", "1e308,"), "k1_huge.json");
    assert!(
        e.contains("dist_coeffs") && e.contains("k1") && e.contains("<= 10"),
        "{e}"
    );
    let e = camera_err(&ok.replace("[[1000,", "[[1e-300,"), "fx_tiny.json");
    assert!(
        e.contains("camera_matrix") && e.contains("fx") && e.contains("allowed"),
        "{e}"
    );
    let e = camera_err(&ok.replace("640]", "1e308]"), "cx_huge.json");
    assert!(e.contains("cx") && e.contains("principal point"), "{e}");
    let e = camera_err(&ok.replace(", 0, 0, 0]", ", 1e308, 0, 0]"), "p1_huge.json");
    assert!(e.contains("p1"), "{e}");
    let e = camera_err(&ok.replace("[1280, 720]", "[23000, 720]"), "size.json");
    assert!(e.contains("image_size") && e.contains("16384"), "{e}");
    let e = camera_err(
        &ok.replace("\"tilt_deg\": 5", "\"height_m\": 1e308"),
        "height.json",
    );
    assert!(e.contains("height_m") && e.contains("out of range"), "{e}");
    let e = camera_err(
        &ok.replace("\"camera_matrix\"", "\"matrix\""),
        "missing.json",
    );
    assert!(e.contains("camera_matrix") && e.contains("missing"), "{e}");

    // YAML goes through the same checks.
    let yk = [[1000.0, 0.0, 640.0], [0.0, 1000.0, 360.0], [0.0, 0.0, 1.0]];
    let p = write_camera_yaml("ok.yml", yk, [-0.2, 0.05, 0.0, 0.0, 0.0]);
    assert!(CameraFile::load(&p).is_ok());
    let p = write_camera_yaml("k1.yml", yk, [1e308, 0.05, 0.0, 0.0, 0.0]);
    let e = CameraFile::load(&p).unwrap_err().to_string();
    assert!(e.contains("k1.yml") && e.contains("k1"), "{e}");
}

#[test]
fn homography_files_are_validated_and_translation_is_not_singular() {
    let write = |name: &str, text: &str| {
        let p = tmp(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let p = write(
        "shift.json",
        r#"{"H": [[1, 0, 250000], [0, 1, -1e6], [0, 0, 1]]}"#,
    );
    let h = HomographyFile::load(&p).unwrap();
    assert_eq!(h.h[1][2], -1e6);
    let p = write(
        "fit.json",
        r#"{"H": [[1.2, 0.1, 5], [0.02, 0.9, 3], [1e-4, 2e-4, 1]], "rms": 0.3}"#,
    );
    assert_eq!(HomographyFile::load(&p).unwrap().extra["rms"], 0.3);
    for (name, text, needle) in [
        (
            "singular.json",
            r#"{"H": [[1, 2, 3], [2, 4, 6], [0, 0, 1]]}"#,
            "singular",
        ),
        (
            "zero.json",
            r#"{"H": [[0, 0, 0], [0, 0, 0], [0, 0, 0]]}"#,
            "zero",
        ),
        (
            "string.json",
            r#"{"H": [[1, 0, "5"], [0, 1, 0], [0, 0, 1]]}"#,
            "wrong type",
        ),
        ("rows.json", r#"{"H": [[1, 0, 0], [0, 1, 0]]}"#, "2 rows"),
        (
            "noh.json",
            r#"{"h": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}"#,
            "missing",
        ),
        ("list.json", r#"[1, 2, 3]"#, "JSON object"),
        (
            "huge.json",
            r#"{"H": [[1e999, 0, 0], [0, 1, 0], [0, 0, 1]]}"#,
            "huge.json",
        ),
    ] {
        let e = HomographyFile::load(&write(name, text))
            .unwrap_err()
            .to_string();
        assert!(e.contains(name) && e.contains(needle), "{name}: {e}");
    }
    let e = HomographyFile::new([[f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        .save(&tmp("nan_h.json"))
        .unwrap_err();
    assert!(matches!(e, Error::NonFinite { .. }), "{e}");
    assert!(!tmp("nan_h.json").exists());
}

#[test]
fn line_files_are_validated() {
    let write = |name: &str, text: &str| {
        let p = tmp(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let ok = r#"{"image_size": [1280, 720], "road": [[500, 700, 600, 450], [800, 700, 700, 450]], "vertical": [[100, 600, 102, 300]]}"#;
    let set = load_line_set(&write("lines.json", ok)).unwrap();
    assert_eq!((set.road.len(), set.vertical.len()), (2, 1));
    for (name, text, needle) in [
        (
            "str.json",
            &ok.replace("[500, 700", "[\"500\", 700"),
            "road[0][0]",
        ),
        (
            "novert.json",
            &ok.replace("\"vertical\"", "\"vert\""),
            "vertical",
        ),
        (
            "far.json",
            &ok.replace("[500, 700", "[1e300, 700"),
            "road[0]",
        ),
        (
            "point.json",
            &ok.replace("[100, 600, 102, 300]", "[100, 600, 100, 600]"),
            "zero-length",
        ),
        (
            "size.json",
            &ok.replace("[1280, 720]", "[1280.5, 720]"),
            "image_size",
        ),
    ] {
        let e = load_line_set(&write(name, text)).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains(needle), "{name}: {e}");
    }
}

#[test]
fn the_same_view_given_three_times_is_refused() {
    let (left, _) = stereo_views();
    let same = vec![left[0].clone(), left[0].clone(), left[0].clone()];
    let e = calibrate_camera(&same, SIZE, &Options::default()).unwrap_err();
    assert!(matches!(e, CalibError::Degenerate(_)), "{e}");
    assert!(e.to_string().contains("same pixels"), "{e}");
    // Three distinct views plus a repeat: refused too (library callers pass views directly).
    let mut views = left[..3].to_vec();
    views.push(left[1].clone());
    assert!(calibrate_camera(&views, SIZE, &Options::default()).is_err());
    assert!(calibrate_camera(&left[..3], SIZE, &Options::default()).is_ok());

    // A photo set: the duplicates are rejected with their reason and the rest calibrates.
    let det = |name: &str, v: &View| ImageDetection {
        path: PathBuf::from(name),
        size: SIZE,
        corners: Ok(v.image.clone()),
    };
    let pattern = Pattern::new(9, 6).unwrap();
    let three = [
        det("a.jpg", &left[0]),
        det("b.jpg", &left[0]),
        det("c.jpg", &left[0]),
    ];
    let e = calibrate_detections(&three, pattern, SQUARE, &Options::default()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("b.jpg") && msg.contains("same view as a.jpg"),
        "{msg}"
    );
    let mut set: Vec<ImageDetection> = left
        .iter()
        .enumerate()
        .map(|(i, v)| det(&format!("{i}.jpg"), v))
        .collect();
    set.push(det("again.jpg", &left[2]));
    let s = calibrate_detections(&set, pattern, SQUARE, &Options::default()).unwrap();
    assert_eq!(s.used.len(), left.len());
    assert!(s
        .rejected
        .iter()
        .any(|(p, r)| p.ends_with("again.jpg") && r.contains("same view as 2.jpg")));
    assert!(
        (s.calibration.lens.fx() - 720.0).abs() < 0.5,
        "{}",
        s.calibration.lens.fx()
    );
}

#[test]
fn the_real_chessboard_photo_given_three_times_is_refused() {
    let photo = common::data_dir().join("udacity_advanced_lane_lines/camera_cal/calibration2.jpg");
    let out = tmp("three.json");
    let o = Command::new(env!("CARGO_BIN_EXE_birdseye"))
        .args([
            "calibrate",
            "chessboard",
            "--pattern",
            "9x6",
            "--square",
            "0.025",
        ])
        .args([&photo, &photo, &photo])
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("same view as"), "{err}");
    assert!(!out.exists());
}

#[test]
fn identical_left_and_right_photos_have_no_baseline() {
    let (left, _) = stereo_views();
    let e = stereo_calibrate(&left, &left.clone(), &lens(), &lens(), SIZE, true).unwrap_err();
    assert!(matches!(e, CalibError::Degenerate(_)), "{e}");
    assert!(e.to_string().contains("no baseline"), "{e}");
}

#[test]
fn non_finite_values_are_never_written() {
    let mut lens = lens();
    lens.dist.k1 = f64::NAN;
    let p = tmp("nan_camera.json");
    let e = CameraFile::from_lens(&lens, Some(SIZE))
        .save(&p)
        .unwrap_err();
    assert!(matches!(e, Error::NonFinite { .. }), "{e}");
    assert!(e.to_string().contains("dist_coeffs[0]"), "{e}");
    assert!(!p.exists());
    let mut pose = CameraFile::from_lens(&self::lens(), Some(SIZE));
    pose.extra
        .insert("tilt_deg".into(), serde_json::json!(f64::NAN));
    assert!(pose.save(&p).is_err());
    assert!(!p.exists());

    let mut w = YamlWriter::new();
    w.matrix("camera_matrix", 1, 2, &[1.0, f64::INFINITY]);
    let y = tmp("inf.yml");
    assert!(matches!(w.save(&y), Err(Error::NonFinite { .. })));
    assert!(!y.exists());

    // A stereo file with a NaN translation is refused.
    let (l, r) = stereo_views();
    let s = stereo_calibrate(&l, &r, &self::lens(), &self::lens(), SIZE, true).unwrap();
    let rect = birdseye::calib::stereo::stereo_rectify(&s, 0.0).unwrap();
    let mut f = StereoFile::new(&s, &rect, 0.0).unwrap();
    f.save(&tmp("stereo_ok.json")).unwrap();
    f.T[0] = f64::NAN;
    let sp = tmp("stereo_nan.json");
    assert!(matches!(f.save(&sp), Err(Error::NonFinite { .. })));
    assert!(!sp.exists());
}

#[test]
fn writes_are_atomic_and_say_write() {
    let p = tmp("atomic.json");
    birdseye::json::write_json(&p, &serde_json::json!({"a": 1})).unwrap();
    birdseye::json::write_json(&p, &serde_json::json!({"a": 2})).unwrap();
    let back: serde_json::Value = birdseye::json::read_json(&p).unwrap();
    assert_eq!(back["a"], 2);
    let dir = p.parent().unwrap();
    let leftovers: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    // A target that cannot be replaced (a folder): the old content stays, no temporary is
    // left, and the error says "cannot write".
    let blocked = tmp("blocked");
    std::fs::create_dir_all(blocked.join("inside")).unwrap();
    let e = birdseye::json::write_json(&blocked, &1).unwrap_err();
    assert!(matches!(e, Error::Write { .. }), "{e:?}");
    assert!(e.to_string().starts_with("cannot write"), "{e}");
    assert!(blocked.join("inside").is_dir());
    let e = birdseye::json::write_json(&tmp("no/such/dir/x.json"), &1).unwrap_err();
    assert!(e.to_string().contains("cannot write"), "{e}");
}

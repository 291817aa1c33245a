//! camera.json, stereo.json and OpenCV FileStorage YAML: round trips, files OpenCV wrote, and
//! malformed files (errors name the file and the field).

mod calib_ref;
mod common;

use std::path::PathBuf;

use birdseye::calib::dataset::SetCalibration;
use birdseye::calib::files::{
    camera_file, load_camera, parse_yaml, read_camera_yaml, write_camera_yaml, YamlNode,
};
use birdseye::calib::intrinsics::{calibrate_camera, Options, View};
use birdseye::calib::Pattern;
use birdseye::camera::{Distortion, Lens};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("birdseye_calib_files_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn lens() -> Lens {
    Lens::new(
        [
            [1156.4576003396062, 0.0, 671.3196599673556],
            [0.0, 1151.2672601805828, 389.2167250759927],
            [0.0, 0.0, 1.0],
        ],
        Distortion {
            k1: -0.2466704929442123,
            k2: -0.025444450477757268,
            p1: -0.0006702240918294168,
            p2: 0.00013403432523008022,
            k3: 0.01067131229374726,
        },
    )
    .unwrap()
}

#[test]
fn camera_json_round_trip_with_report() {
    let r = calib_ref::udacity();
    let pattern = Pattern::new(9, 6).unwrap();
    let obj = pattern.object_points(0.025);
    let views: Vec<View> = r
        .images
        .iter()
        .filter(|i| i.found)
        .map(|i| View {
            object: obj.clone(),
            image: i.subpix.clone(),
        })
        .collect();
    let c = calibrate_camera(&views, [1280, 720], &Options::default()).unwrap();
    let set = SetCalibration {
        used: r
            .images
            .iter()
            .filter(|i| i.found)
            .map(|i| i.path.clone())
            .collect(),
        rejected: vec![(r.images[0].path.clone(), "no chessboard found".into())],
        size_adjusted: vec![],
        calibration: c.clone(),
    };
    let path = tmp("camera.json");
    camera_file(&set, pattern, 0.025).save(&path).unwrap();
    let (l, size) = load_camera(&path).unwrap();
    // serde_json reads floats back to within an ulp or so.
    for (a, b) in l.k.iter().flatten().zip(c.lens.k.iter().flatten()) {
        assert!((a - b).abs() <= 1e-12 * b.abs().max(1.0));
    }
    for (a, b) in l.dist.to_array().iter().zip(c.lens.dist.to_array()) {
        assert!((a - b).abs() <= 1e-14);
    }
    assert_eq!(size, Some([1280, 720]));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(v["per_view_rms"].as_array().unwrap().len(), 17);
    assert!((v["rms"].as_f64().unwrap() - r.rms).abs() < 1e-6);
    assert!((v["std_dev_intrinsics"]["fx"].as_f64().unwrap() - r.std_dev[0]).abs() < 1e-3);
    assert_eq!(v["images_rejected"][0]["reason"], "no chessboard found");
    // Translations are in the square's unit.
    assert!((v["poses"][0]["tvec"][2].as_f64().unwrap() - 7.947268774823349 * 0.025).abs() < 1e-3);
}

#[test]
fn yaml_round_trip() {
    let path = tmp("camera.yml");
    write_camera_yaml(&path, &lens(), Some([1280, 720]), Some(1.0028)).unwrap();
    let (l, size) = read_camera_yaml(&path).unwrap();
    assert_eq!(size, Some([1280, 720]));
    for r in 0..3 {
        for c in 0..3 {
            assert_eq!(l.k[r][c], lens().k[r][c]);
        }
    }
    assert_eq!(l.dist, lens().dist);
    assert!(std::fs::read_to_string(&path)
        .unwrap()
        .starts_with("%YAML:1.0\n---\n"));
}

/// Exactly what cv2.FileStorage (opencv-python-headless 5.1.0) wrote for
/// fs.write('camera_matrix', K) / fs.write('distortion_coefficients', D).
const OPENCV_WRITTEN: &str = "%YAML 1.2
---
image_width: 1280
image_height: 720
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1156.45, 0., 671.29999999999995, 0., 1151.26,
       389.19999999999999, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.24660000000000001, -0.025399999999999999,
       -0.00067000000000000002, 0.000134, 0.010670000000000001 ]
";

#[test]
fn reads_what_opencv_writes() {
    let path = tmp("opencv.yml");
    std::fs::write(&path, OPENCV_WRITTEN).unwrap();
    let (l, size) = load_camera(&path).unwrap();
    assert_eq!(size, Some([1280, 720]));
    assert_eq!(l.fx(), 1156.45);
    assert_eq!(l.cy(), 389.2); // written by OpenCV as 389.19999999999999
    assert_eq!(l.dist.k1, -0.2466);
    assert_eq!(l.dist.k3, 0.01067);
}

fn err_of(text: &str, name: &str) -> String {
    let path = tmp(name);
    std::fs::write(&path, text).unwrap();
    load_camera(&path).map(|_| ()).unwrap_err().to_string()
}

#[test]
fn malformed_files_name_the_field() {
    let e = err_of(r#"{"dist_coeffs": [0, 0, 0, 0, 0]}"#, "nok.json");
    assert!(e.contains("camera_matrix") && e.contains("nok.json"), "{e}");
    let e = err_of(
        r#"{"camera_matrix": [[1, 0, 1], [0, 1, 1], [0, 0, 1]], "dist_coeffs": [0.1]}"#,
        "short.json",
    );
    assert!(e.contains("dist_coeffs"), "{e}");
    let e = err_of(
        r#"{"camera_matrix": [[-5, 0, 1], [0, 1, 1], [0, 0, 1]], "dist_coeffs": [0, 0, 0, 0]}"#,
        "neg.json",
    );
    assert!(e.contains("camera_matrix") && e.contains("positive"), "{e}");
    let e = err_of(
        r#"{"camera_matrix": [[1, 0, 1], [0, 1, 1]], "dist_coeffs": [0, 0, 0, 0]}"#,
        "rows.json",
    );
    assert!(e.contains("rows.json"), "{e}");
    let e = err_of("not json", "garbage.json");
    assert!(e.contains("garbage.json"), "{e}");

    let bad_count = OPENCV_WRITTEN.replace("0., 0., 1. ]", "0., 1. ]");
    let e = err_of(&bad_count, "count.yml");
    assert!(e.contains("camera_matrix") && e.contains("8 values"), "{e}");
    let e = err_of(&OPENCV_WRITTEN.replace("1151.26", "abc"), "number.yml");
    assert!(e.contains("camera_matrix") && e.contains("abc"), "{e}");
    let e = err_of(
        &OPENCV_WRITTEN.replace("distortion_coefficients", "dist"),
        "missing.yml",
    );
    assert!(
        e.contains("distortion_coefficients") && e.contains("missing"),
        "{e}"
    );
    let e = err_of(&OPENCV_WRITTEN.replace("%YAML 1.2", "foo: 1"), "header.yml");
    assert!(e.contains("header"), "{e}");
    let e = err_of(&OPENCV_WRITTEN.replace("   rows: 1\n", ""), "norows.yml");
    assert!(
        e.contains("distortion_coefficients") && e.contains("rows"),
        "{e}"
    );
    let e = load_camera(&tmp("does_not_exist.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("does_not_exist.json"), "{e}");
}

#[test]
fn yaml_parser_keeps_scalars_and_matrices() {
    let m = parse_yaml(OPENCV_WRITTEN, &tmp("x.yml")).unwrap();
    assert_eq!(m["image_width"], YamlNode::Scalar("1280".into()));
    match &m["distortion_coefficients"] {
        YamlNode::Matrix { rows, cols, data } => assert_eq!((*rows, *cols, data.len()), (1, 5, 5)),
        other => panic!("{other:?}"),
    }
}

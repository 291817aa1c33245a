//! The scene commands end to end: synth, then calibrate from its truth lines, then measure.

use std::path::Path;
use std::process::Command;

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

fn num_after(text: &str, key: &str) -> f64 {
    let i = text
        .find(key)
        .unwrap_or_else(|| panic!("{key:?} not in {text}"))
        + key.len();
    text[i..]
        .split_whitespace()
        .next()
        .unwrap()
        .trim_end_matches(',')
        .parse()
        .unwrap()
}

#[test]
fn synth_calibrate_measure() {
    let dir = std::env::temp_dir().join(format!("birdseye_cli_{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let (ok, out) = birdseye(&[
        "synth",
        "--out",
        d,
        "--width",
        "640",
        "--height",
        "360",
        "--focal",
        "500",
        "--roll-deg",
        "0.8",
        "--tilt-deg",
        "5",
        "--pan-deg",
        "-1",
        "--height-m",
        "1.3",
        "--supersample",
        "1",
    ]);
    assert!(ok, "{out}");
    assert!(dir.join("image.png").is_file());
    let truth: birdseye::scene::synth::Truth =
        birdseye::json::read_json(&dir.join("truth.json")).unwrap();
    let lines = truth.line_set();
    let lines_path = dir.join("lines.json");
    birdseye::json::write_json(&lines_path, &lines).unwrap();
    let cam_path = dir.join("camera_est.json");
    let (ok, out) = birdseye(&[
        "calibrate",
        "vanishing",
        "--lines",
        lines_path.to_str().unwrap(),
        "--height",
        "1.3",
        "-o",
        cam_path.to_str().unwrap(),
    ]);
    assert!(ok, "{out}");
    assert!((num_after(&out, "f = ") - 500.0).abs() < 0.01, "{out}");
    assert!((num_after(&out, "tilt = ") - 5.0).abs() < 1e-3, "{out}");
    let cam = birdseye::camera::CameraFile::load(&cam_path).unwrap();
    for k in ["roll_deg", "tilt_deg", "pan_deg", "height_m"] {
        assert!(cam.extra[k].is_f64(), "{k}");
    }
    // The left marking's inner edge (x = -1.725): 0.825 m from a car 1.8 m wide.
    let e = &truth.markings[0].edges[1];
    assert!((e.x + 1.725).abs() < 1e-9);
    let [x1, y1, x2, y2] = e.image_line;
    let lane = format!("{x1},{y1},{x2},{y2}");
    let (ok, out) = birdseye(&[
        "measure",
        "--camera",
        cam_path.to_str().unwrap(),
        "--lane",
        &lane,
        "--half-width",
        "0.9",
        "--json",
    ]);
    assert!(ok, "{out}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(
        (v["distance_m"].as_f64().unwrap() - 0.825).abs() < 1e-3,
        "{out}"
    );
    assert_eq!(v["side"], "left");
    let b = truth.vehicle.unwrap();
    let bbox = format!("{},{},{},{}", b.bbox[0], b.bbox[1], b.bbox[2], b.bbox[3]);
    let (ok, out) = birdseye(&[
        "measure",
        "--camera",
        cam_path.to_str().unwrap(),
        "--vehicle-box",
        &bbox,
        "--front-offset",
        "1.5",
    ]);
    assert!(ok, "{out}");
    let m = num_after(&out, "vehicle ahead: ");
    assert!(
        (m - (b.range_m - 1.5)).abs() / (b.range_m - 1.5) < 0.005,
        "{out}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn cli_errors_name_the_problem() {
    let dir = std::env::temp_dir().join(format!("birdseye_cli_err_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let lines = dir.join("lines.json");
    std::fs::write(&lines, r#"{"image_size":[640,480],"road":[[0,400,300,200]],"vertical":[[10,0,10,400],[600,0,601,400]]}"#).unwrap();
    let out_path = dir.join("c.json");
    let (ok, out) = birdseye(&[
        "calibrate",
        "vanishing",
        "--lines",
        lines.to_str().unwrap(),
        "--height",
        "1.2",
        "-o",
        out_path.to_str().unwrap(),
    ]);
    assert!(!ok && out.contains("at least 2 road lines"), "{out}");
    let (ok, out) = birdseye(&[
        "calibrate",
        "vanishing",
        "--lines",
        lines.to_str().unwrap(),
        "--height",
        "0",
        "-o",
        out_path.to_str().unwrap(),
    ]);
    assert!(!ok && out.contains("height"), "{out}");
    let (ok, out) = birdseye(&[
        "calibrate",
        "vanishing",
        "--lines",
        "/nonexistent/l.json",
        "--height",
        "1.2",
        "-o",
        out_path.to_str().unwrap(),
    ]);
    assert!(!ok && out.contains("/nonexistent/l.json"), "{out}");
    // A roll given, or taken from the lanes, without a focal length would be ignored (the focal
    // length is then measured from the vertical vanishing point, which fixes the roll): an
    // error naming the flag and what to give.
    for flag in [&["--roll-deg", "0"][..], &["--roll-from-lanes"][..]] {
        let mut args = vec![
            "calibrate",
            "vanishing",
            "--lines",
            lines.to_str().unwrap(),
            "--height",
            "1.2",
            "-o",
            out_path.to_str().unwrap(),
        ];
        args.extend_from_slice(flag);
        let (ok, out) = birdseye(&args);
        assert!(
            !ok && out.contains(flag[0]) && out.contains("--hfov-deg"),
            "{out}"
        );
    }
    // A checkerboard-only camera file has no pose.
    let cam = dir.join("cam.json");
    std::fs::write(
        &cam,
        r#"{"camera_matrix":[[500,0,320],[0,500,240],[0,0,1]],"dist_coeffs":[0,0,0,0,0]}"#,
    )
    .unwrap();
    let (ok, out) = birdseye(&[
        "measure",
        "--camera",
        cam.to_str().unwrap(),
        "--lane",
        "1,2,3,4",
    ]);
    assert!(!ok && out.contains("roll_deg"), "{out}");
    let (ok, out) = birdseye(&[
        "measure",
        "--camera",
        cam.to_str().unwrap(),
        "--lane",
        "1,2,3",
    ]);
    assert!(!ok && out.contains("four"), "{out}");
    assert!(!Path::new(&out_path).exists());
    std::fs::remove_dir_all(&dir).ok();
}

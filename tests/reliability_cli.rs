//! The command line as a hostile or careless user meets it (issue 11): negative numbers in the
//! plain form, list flags that stop at the next flag, every count, size and rate flag bounded
//! with an error naming the flag, and every command reading camera, homography and line files
//! through the one validated loader (errors name the file and the field).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use birdseye::calib::files::write_camera_yaml;
use birdseye::camera::{CameraFile, Distortion, Lens};
use birdseye::frame::Gray8;

fn birdseye(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_birdseye"))
        .args(args)
        .output()
        .expect("run birdseye")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "birdseye-reliability-cli-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn text(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

fn assert_ok(o: &Output) {
    assert!(o.status.success(), "failed: {}", stderr(o));
}

/// Fails cleanly (non-zero, no panic) with a message holding every needle.
fn assert_refused(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert!(
        !o.status.success(),
        "expected a failure, got success: {err}"
    );
    assert!(!err.contains("panicked"), "panicked: {err}");
    for needle in needles {
        assert!(
            err.to_lowercase().contains(&needle.to_lowercase()),
            "error does not mention {needle:?}: {err}"
        );
    }
}

fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// A small gray test card: a ramp with a bright square, so a shift shows.
fn test_card(path: &Path) -> Gray8 {
    let (w, h) = (96u32, 64u32);
    let mut g = Gray8::new(w, h).unwrap();
    for y in 0..h {
        for x in 0..w {
            let square = (30..50).contains(&x) && (20..36).contains(&y);
            g.data[(y * w + x) as usize] = if square {
                250
            } else {
                ((x * 2 + y) % 200) as u8
            };
        }
    }
    g.save(path).unwrap();
    g
}

// ------------------------------------------------------------------ negative numbers

#[test]
fn negative_numbers_are_taken_in_the_plain_form() {
    let dir = scratch("negatives");
    let out = dir.join("synth");
    let o = birdseye(&[
        "synth",
        "--out",
        text(&out),
        "--width",
        "64",
        "--height",
        "48",
        "--supersample",
        "1",
        "--focal",
        "60",
        "--roll-deg",
        "-1.5",
        "--pan-deg",
        "-2",
        "--k1",
        "-0.05",
        "--curvature",
        "-0.001",
    ]);
    assert_ok(&o);
    let cam = read_json(&out.join("camera.json"));
    assert!(
        (cam["roll_deg"].as_f64().unwrap() + 1.5).abs() < 1e-9,
        "{cam}"
    );
    assert!(
        (cam["pan_deg"].as_f64().unwrap() + 2.0).abs() < 1e-9,
        "{cam}"
    );
    assert_eq!(cam["dist_coeffs"][0].as_f64().unwrap(), -0.05, "{cam}");

    // Points with a negative first coordinate, plain, in a list that ends at `-o`.
    let src = [[-5.0, 3.0], [-100.0, -20.0], [50.0, -40.0], [80.0, 90.0]];
    let map = |p: [f64; 2]| [2.0 * p[0] + 10.0, 3.0 * p[1] - 7.0];
    let src_args: Vec<String> = src.iter().map(|p| format!("{},{}", p[0], p[1])).collect();
    let dst_args: Vec<String> = src
        .iter()
        .map(|&p| {
            let q = map(p);
            format!("{},{}", q[0], q[1])
        })
        .collect();
    let h_path = dir.join("H.json");
    let mut args = vec!["homography", "--ransac-threshold", "0", "--src"];
    args.extend(src_args.iter().map(String::as_str));
    args.push("--dst");
    args.extend(dst_args.iter().map(String::as_str));
    args.extend(["-o", text(&h_path)]);
    assert_ok(&birdseye(&args));
    let h = read_json(&h_path)["H"].clone();
    let h: Vec<Vec<f64>> = serde_json::from_value(h).unwrap();
    for p in src {
        let w = h[2][0] * p[0] + h[2][1] * p[1] + h[2][2];
        let x = (h[0][0] * p[0] + h[0][1] * p[1] + h[0][2]) / w;
        let y = (h[1][0] * p[0] + h[1][1] * p[1] + h[1][2]) / w;
        let q = map(p);
        assert!((x - q[0]).abs() < 1e-6 && (y - q[1]).abs() < 1e-6, "{p:?}");
    }

    // The plain form and the `--flag=-x` form give the same answer.
    let cam_path = out.join("camera.json");
    let plain = birdseye(&[
        "measure",
        "--camera",
        text(&cam_path),
        "--lane",
        "10,47,20,30",
        "--lateral-offset",
        "-0.3",
        "--json",
    ]);
    let equals = birdseye(&[
        "measure",
        "--camera",
        text(&cam_path),
        "--lane",
        "10,47,20,30",
        "--lateral-offset=-0.3",
        "--json",
    ]);
    assert_ok(&plain);
    assert_ok(&equals);
    assert_eq!(plain.stdout, equals.stdout);
    let zero = birdseye(&[
        "measure",
        "--camera",
        text(&cam_path),
        "--lane",
        "10,47,20,30",
        "--json",
    ]);
    assert_ok(&zero);
    assert_ne!(plain.stdout, zero.stdout, "the offset was not applied");
}

#[test]
fn list_flags_stop_at_the_next_flag() {
    let dir = scratch("lists");
    let input = dir.join("card.png");
    test_card(&input);
    let output = dir.join("out.png");
    // Three points for --src: the count is the error, not a swallowed `--dst` read as a point.
    let o = birdseye(&[
        "warp",
        "--input",
        text(&input),
        "--output",
        text(&output),
        "--src",
        "0,0",
        "95,0",
        "95,63",
        "--dst",
        "0,0",
        "95,0",
        "95,63",
        "0,63",
        "--backend",
        "cpu",
    ]);
    assert_refused(&o, &["--src", "4 values", "3 were provided"]);
    assert!(!stderr(&o).contains("bad number"), "{}", stderr(&o));

    // A flag with a value missing says so instead of taking the next flag as its value.
    let o = birdseye(&[
        "synth",
        "--out",
        text(&dir.join("s")),
        "--roll-deg",
        "--frames",
        "3",
    ]);
    assert_refused(&o, &["--roll-deg", "value is required"]);

    // Four points each, negative ones included, followed by more flags: all parsed.
    let o = birdseye(&[
        "warp",
        "--input",
        text(&input),
        "--output",
        text(&output),
        "--src",
        "-10,0",
        "95,0",
        "95,63",
        "-10,63",
        "--dst",
        "0,0",
        "95,0",
        "95,63",
        "0,63",
        "--backend",
        "cpu",
        "--gray",
    ]);
    assert_ok(&o);
    assert_eq!(Gray8::load(&output).unwrap().width, 96);
}

// ------------------------------------------------------------------ bounds

#[test]
fn count_size_and_rate_flags_are_bounded_with_the_flag_named() {
    let dir = scratch("bounds");
    let out = dir.join("synth");
    let o = text(&out);
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["synth", "--out", o, "--frames", "18446744073709551615"],
            &["--frames", "1..=100000"],
        ),
        (&["synth", "--out", o, "--frames", "0"], &["--frames"]),
        (
            &[
                "synth", "--out", o, "--frames", "2", "--imu", "--imu-hz", "1e12",
            ],
            &["--imu-hz", "10000"],
        ),
        (
            &[
                "synth", "--out", o, "--frames", "2", "--imu", "--imu-hz", "1e9",
            ],
            &["--imu-hz"],
        ),
        (&["synth", "--out", o, "--imu-hz", "NaN"], &["--imu-hz"]),
        (&["synth", "--out", o, "--fps", "0"], &["--fps"]),
        (&["synth", "--out", o, "--fps", "1e308"], &["--fps"]),
        (&["synth", "--out", o, "--width", "0"], &["--width"]),
        (&["synth", "--out", o, "--height", "23000"], &["--height"]),
        (
            &["synth", "--out", o, "--supersample", "0"],
            &["--supersample"],
        ),
        (&["synth", "--out", o, "--k1", "NaN"], &["--k1"]),
        (&["synth", "--out", o, "--k1", "1e308"], &["--k1"]),
        (
            &["synth", "--out", o, "--height-m", "1e308"],
            &["--height-m"],
        ),
        (&["synth", "--out", o, "--noise", "-1"], &["--noise"]),
        (&["synth", "--out", o, "--focal", "-5"], &["--focal"]),
        (
            &["bench", "--runs", "18446744073709551615"],
            &["--runs", "1..=10000"],
        ),
        (&["bench", "--runs", "100000000000"], &["--runs"]),
        (&["bench", "--runs", "0"], &["--runs"]),
        (&["bench", "--in-flight", "0"], &["--in-flight"]),
        (&["bench", "--queues", "0"], &["--queues", "1..=8"]),
        (&["bench", "--queues", "9"], &["--queues", "1..=8"]),
        (
            &["bench", "--queues", "1,2,3,4,5,6,7,8,1"],
            &["--queues", "at most 8"],
        ),
        (
            &["bench", "--queues", "8", "--in-flight", "9"],
            &["queues", "at most 64 frames on the device"],
        ),
        (&["bench", "--in-flight", "1,65"], &["--in-flight"]),
        (
            &["bench", "--in-flight", "1,2,3,4,5,6,7,8,9"],
            &["--in-flight"],
        ),
        (
            &["bench", "--stages", "gray,sobel"],
            &["--stages", "sobel", "warp-rgba"],
        ),
        (&["bench", "--backend", "tpu"], &["--backend", "tpu"]),
        (&["bench", "--size", "0x720"], &["--size", "0x720"]),
        (&["bench", "--size", "20000x10"], &["--size", "16384"]),
        (&["bench", "--size", "1280"], &["--size", "WxH"]),
        (&["bench", "--frames", "0"], &["--frames"]),
        (
            &["bench", "--warm-up", "10001"],
            &["--warm-up", "0..=10000"],
        ),
        (&["bench", "--warm-up", "-1"], &["--warm-up"]),
        (&["run", "--in-flight", "0"], &["--in-flight"]),
        (&["run", "--in-flight", "65"], &["--in-flight"]),
        (&["run", "--queues", "0"], &["--queues", "1..=8"]),
        (
            &["run", "--queues", "8", "--in-flight", "9"],
            &["queues", "at most 64 frames on the GPU"],
        ),
        (&["batch", "--queues", "9"], &["--queues", "1..=8"]),
        (&["run", "--every", "0"], &["--every"]),
        (&["run", "--frames", "0"], &["--frames"]),
        (&["run", "--fps", "-30"], &["--fps"]),
        (&["run", "--half-width", "1e308"], &["--half-width"]),
        (
            &[
                "measure",
                "--camera",
                "c.json",
                "--lane",
                "1,2,3,4",
                "--half-width",
                "1e308",
            ],
            &["--half-width"],
        ),
        (
            &[
                "calibrate",
                "vanishing",
                "--lines",
                "l.json",
                "-o",
                "c.json",
                "--every",
                "0",
            ],
            &["--every"],
        ),
        (
            &[
                "calibrate",
                "vanishing",
                "--lines",
                "l.json",
                "-o",
                "c.json",
                "--hfov-deg",
                "400",
            ],
            &["--hfov-deg"],
        ),
        (
            &[
                "homography",
                "--src",
                "1,2",
                "--dst",
                "1,2",
                "-o",
                "h.json",
                "--ransac-threshold",
                "-1",
            ],
            &["--ransac-threshold"],
        ),
        (
            &[
                "blur", "--input", "a.png", "--output", "b.png", "--sigma", "1e308",
            ],
            &["--sigma"],
        ),
    ];
    for (args, needles) in cases {
        let o = birdseye(args);
        assert!(!o.status.success(), "{args:?} was accepted");
        assert_refused(&o, needles);
        assert!(!out.exists(), "{args:?} wrote output before refusing");
    }

    // --frames x --imu-hz beyond the sample limit: refused by the library's check before the
    // first frame is rendered (the folder is not even created).
    let o = birdseye(&[
        "synth",
        "--out",
        text(&out),
        "--frames",
        "100000",
        "--fps",
        "1",
        "--imu",
        "--imu-hz",
        "10000",
    ]);
    assert_refused(&o, &["imu rate", "samples"]);
    assert!(!out.exists());

    // Within the bounds it works, and the IMU file has the promised samples.
    let o = birdseye(&[
        "synth",
        "--out",
        text(&out),
        "--width",
        "48",
        "--height",
        "32",
        "--supersample",
        "1",
        "--focal",
        "40",
        "--frames",
        "2",
        "--fps",
        "10",
        "--imu",
        "--imu-hz",
        "100",
    ]);
    assert_ok(&o);
    let csv = std::fs::read_to_string(out.join("imu.csv")).unwrap();
    // 0.1 s at 100 Hz: samples at 0, 0.01, ..., 0.1, and the header.
    assert_eq!(csv.lines().count(), 12, "{csv}");
}

#[test]
fn sequence_config_refuses_before_rendering() {
    use birdseye::scene::synth::{Oscillation, SequenceConfig, MAX_IMU_SAMPLES};
    let too_many = SequenceConfig {
        frames: 100_000,
        fps: 1.0,
        oscillation: Oscillation::default(),
        imu_hz: Some(10_000.0),
    };
    assert!(too_many.imu_samples() > MAX_IMU_SAMPLES);
    assert!(too_many.check().is_err());
    let huge = SequenceConfig {
        frames: usize::MAX,
        imu_hz: None,
        ..too_many
    };
    assert!(huge.check().is_err());
    let fine = SequenceConfig {
        frames: 31,
        fps: 30.0,
        oscillation: Oscillation::default(),
        imu_hz: Some(200.0),
    };
    fine.check().unwrap();
    assert_eq!(fine.imu_samples(), 201);
}

// ------------------------------------------------------------------ one loader per file kind

fn lens() -> Lens {
    Lens::new(
        [[80.0, 0.0, 47.5], [0.0, 80.0, 31.5], [0.0, 0.0, 1.0]],
        Distortion {
            k1: -0.2,
            k2: 0.05,
            ..Default::default()
        },
    )
    .unwrap()
}

#[test]
fn every_command_reads_camera_files_through_the_validated_loader() {
    let dir = scratch("camera");
    let input = dir.join("card.png");
    test_card(&input);
    // One lens as JSON and as YAML: `warp` takes both and gives the same pixels.
    let json = dir.join("camera.json");
    CameraFile::from_lens(&lens(), Some([96, 64]))
        .save(&json)
        .unwrap();
    let yaml = dir.join("camera.yml");
    write_camera_yaml(&yaml, &lens(), Some([96, 64]), None).unwrap();
    let mut outputs = Vec::new();
    for cam in [&json, &yaml] {
        let out = dir.join(format!(
            "undistorted_{}.png",
            cam.extension().unwrap().to_str().unwrap()
        ));
        assert_ok(&birdseye(&[
            "warp",
            "--input",
            text(&input),
            "--output",
            text(&out),
            "--camera",
            text(cam),
            "--gray",
            "--backend",
            "cpu",
        ]));
        outputs.push(Gray8::load(&out).unwrap().data);
    }
    assert_eq!(outputs[0], outputs[1]);

    // An implausible camera is refused by every command that takes one, naming the file and
    // the field.
    let bad = dir.join("bad_camera.json");
    std::fs::write(
        &bad,
        r#"{"camera_matrix": [[1e308, 0, 47.5], [0, 80, 31.5], [0, 0, 1]], "dist_coeffs": [0, 0, 0, 0, 0], "image_size": [96, 64]}"#,
    )
    .unwrap();
    let b = text(&bad);
    let commands: &[&[&str]] = &[
        &[
            "warp",
            "--input",
            text(&input),
            "--output",
            "x.png",
            "--camera",
            b,
        ],
        &["bench", "--camera", b, "--runs", "1", "--backend", "cpu"],
        &["measure", "--camera", b, "--lane", "1,2,3,4"],
        &[
            "run",
            "--input",
            text(&input),
            "--camera",
            b,
            "--backend",
            "cpu",
        ],
        &[
            "calibrate",
            "vanishing",
            "--lines",
            "missing.json",
            "--intrinsics",
            b,
            "-o",
            "out.json",
        ],
    ];
    for args in commands {
        assert_refused(&birdseye(args), &["bad_camera.json", "camera_matrix"]);
    }

    // A camera file without the pose `measure` needs: the file and the field are named.
    assert_refused(
        &birdseye(&["measure", "--camera", text(&json), "--lane", "1,2,3,4"]),
        &["camera.json", "roll_deg", "missing"],
    );
    // A pose field of the wrong type is a wrong type, not "missing".
    let mut posed = CameraFile::from_lens(&lens(), Some([96, 64]));
    for (k, v) in [
        ("roll_deg", serde_json::json!(0.0)),
        ("tilt_deg", serde_json::json!("4")),
        ("pan_deg", serde_json::json!(0.0)),
        ("height_m", serde_json::json!(1.3)),
    ] {
        posed.extra.insert(k.into(), v);
    }
    let string_tilt = dir.join("string_tilt.json");
    std::fs::write(&string_tilt, serde_json::to_string(&posed).unwrap()).unwrap();
    assert_refused(
        &birdseye(&[
            "measure",
            "--camera",
            text(&string_tilt),
            "--lane",
            "1,2,3,4",
        ]),
        &["string_tilt.json", "tilt_deg", "wrong type"],
    );
}

#[test]
fn homography_and_line_files_name_the_file_and_field() {
    let dir = scratch("homography");
    let input = dir.join("card.png");
    test_card(&input);
    let singular = dir.join("singular_H.json");
    std::fs::write(&singular, r#"{"H": [[1, 2, 3], [2, 4, 6], [0, 0, 1]]}"#).unwrap();
    let short = dir.join("short_H.json");
    std::fs::write(&short, r#"{"H": [[1, 0, 0], [0, 1, 0]]}"#).unwrap();
    for (file, field) in [(&singular, "singular"), (&short, "rows")] {
        for args in [
            vec![
                "warp",
                "--input",
                text(&input),
                "--output",
                "x.png",
                "--homography",
            ],
            vec![
                "run",
                "--input",
                text(&input),
                "--backend",
                "cpu",
                "--homography",
            ],
            vec!["bench", "--runs", "1", "--backend", "cpu", "--homography"],
        ] {
            let mut args = args.clone();
            args.push(text(file));
            let name = file.file_name().unwrap().to_str().unwrap();
            assert_refused(&birdseye(&args), &[name, "field H", field]);
        }
    }

    let lines = dir.join("bad_lines.json");
    std::fs::write(
        &lines,
        r#"{"image_size": [96, 64], "road": [[1, 2, 1, 2]], "vertical": []}"#,
    )
    .unwrap();
    assert_refused(
        &birdseye(&[
            "calibrate",
            "vanishing",
            "--lines",
            text(&lines),
            "--focal",
            "80",
            "-o",
            text(&dir.join("c.json")),
        ]),
        &["bad_lines.json", "road[0]"],
    );
}

#[test]
fn a_pure_translation_is_not_singular() {
    let dir = scratch("translation");
    let input = dir.join("card.png");
    let card = test_card(&input);
    // A shift by (7, -3): the output pixel (x, y) is the input's (x - 7, y + 3).
    let h = dir.join("shift.json");
    std::fs::write(&h, r#"{"H": [[1, 0, 7], [0, 1, -3], [0, 0, 1]]}"#).unwrap();
    let out = dir.join("shifted.png");
    for backend in ["cpu", "gpu"] {
        assert_ok(&birdseye(&[
            "warp",
            "--input",
            text(&input),
            "--output",
            text(&out),
            "--homography",
            text(&h),
            "--gray",
            "--backend",
            backend,
            "--adapter",
            "cpu",
        ]));
        let shifted = Gray8::load(&out).unwrap();
        for y in 0..60u32 {
            for x in 7..96u32 {
                assert_eq!(
                    shifted.data[(y * 96 + x) as usize],
                    card.data[((y + 3) * 96 + x - 7) as usize],
                    "{backend} at {x},{y}"
                );
            }
        }
    }
    // A shift of a million pixels leaves nothing in view, but is a valid homography: the
    // output is all border, not "singular".
    std::fs::write(&h, r#"{"H": [[1, 0, 1e6], [0, 1, 1e6], [0, 0, 1]]}"#).unwrap();
    assert_ok(&birdseye(&[
        "warp",
        "--input",
        text(&input),
        "--output",
        text(&out),
        "--homography",
        text(&h),
        "--gray",
        "--backend",
        "cpu",
        "--border-value",
        "9",
    ]));
    assert!(Gray8::load(&out).unwrap().data.iter().all(|&v| v == 9));
    // The library's inverse is exact for it.
    let t = [[1.0, 0.0, 1e6], [0.0, 1.0, -2e6], [0.0, 0.0, 1.0]];
    let inv = birdseye::stages::warp::invert_homography(&t, "H").unwrap();
    let expected: [[f64; 3]; 3] = [[1.0, 0.0, -1e6], [0.0, 1.0, 2e6], [0.0, 0.0, 1.0]];
    for r in 0..3 {
        for c in 0..3 {
            let tol = 1e-9 * expected[r][c].abs().max(1.0);
            assert!((inv[r][c] - expected[r][c]).abs() <= tol, "{inv:?}");
        }
    }
}

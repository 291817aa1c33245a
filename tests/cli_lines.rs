//! `birdseye edges` and `birdseye lines` on good and bad input.

mod common;

use std::path::PathBuf;
use std::process::{Command, Output};

use birdseye::frame::Gray8;

fn birdseye(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_birdseye"))
        .args(args)
        .output()
        .expect("run birdseye")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("birdseye-lines-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &std::path::Path) -> String {
    p.to_str().unwrap().to_string()
}

fn assert_clean_failure(o: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!o.status.success(), "expected failure: {err}");
    assert!(!err.contains("panicked"), "panicked: {err}");
    assert!(
        err.to_lowercase().contains(&needle.to_lowercase()),
        "{needle:?} not in: {err}"
    );
}

#[test]
fn edges_and_lines_on_both_backends_equal_opencv() {
    let dir = scratch("ok");
    let frame = s(&common::opencv_ref("straight_lines1_decoded_bgr.png"));
    let canny_ref = common::opencv_ref("straight_lines1_canny_50_150.png");
    let mut reports = Vec::new();
    for backend in ["cpu", "gpu"] {
        let out = dir.join(format!("edges_{backend}.png"));
        let o = birdseye(&[
            "edges",
            "--input",
            &frame,
            "--output",
            &s(&out),
            "--backend",
            backend,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(
            Gray8::load(&out).unwrap(),
            Gray8::load(&canny_ref).unwrap(),
            "{backend}"
        );
        let json = dir.join(format!("lines_{backend}.json"));
        let overlay = dir.join(format!("overlay_{backend}.png"));
        let o = birdseye(&[
            "lines",
            "--input",
            &frame,
            "--segments",
            "--threshold",
            "100",
            "--json",
            &s(&json),
            "--overlay",
            &s(&overlay),
            "--backend",
            backend,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(overlay.is_file());
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        assert_eq!(v["lines"].as_array().unwrap().len(), 263);
        assert_eq!(v["lines"][0]["rho"], 592.0);
        assert_eq!(v["lines"][0]["votes"], 317);
        assert!(!v["segments"].as_array().unwrap().is_empty());
        reports.push(v);
    }
    assert_eq!(reports[0], reports[1], "CPU and GPU reports differ");
}

#[test]
fn bad_edge_and_line_arguments_fail_cleanly() {
    let dir = scratch("bad");
    let blur5 = s(&common::opencv_ref("straight_lines1_blur5.png"));
    let out = s(&dir.join("x.png"));
    let json = s(&dir.join("x.json"));
    let o = birdseye(&[
        "edges", "--input", &blur5, "--output", &out, "--low", "200", "--high", "100",
    ]);
    assert_clean_failure(&o, "above the high threshold");
    let o = birdseye(&["edges", "--input", &blur5, "--output", &out, "--blur", "4"]);
    assert_clean_failure(&o, "ksize");
    for (flag, value, needle) in [
        ("--rho", "0", "rho"),
        ("--rho", "-2", "rho"),
        ("--theta-deg", "0", "theta"),
        ("--theta-deg", "-1", "theta"),
        ("--min-length", "-5", "min_length"),
        ("--max-gap", "-1", "max_gap"),
        ("--rho", "0.00001", "rho"),
    ] {
        let o = birdseye(&[
            "lines",
            "--input",
            &blur5,
            flag,
            value,
            "--json",
            &json,
            "--backend",
            "cpu",
        ]);
        assert_clean_failure(&o, needle);
    }
    let o = birdseye(&[
        "lines", "--input", &blur5, "--roi", "1,2", "3,4", "--json", &json,
    ]);
    assert_clean_failure(&o, "roi");
    let o = birdseye(&[
        "lines", "--input", &blur5, "--roi", "1,2", "3,x", "5,6", "--json", &json,
    ]);
    assert_clean_failure(&o, "bad number");
    let o = birdseye(&[
        "lines",
        "--input",
        &s(&dir.join("missing.png")),
        "--json",
        &json,
    ]);
    assert_clean_failure(&o, "missing.png");
}

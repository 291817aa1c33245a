//! The command line on good and bad input: bad input gets a clear error naming the problem and
//! a non-zero exit, never a panic.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BEV_SRC: [&str; 4] = ["585,455", "705,455", "1130,720", "190,720"];
const BEV_DST: [&str; 4] = ["320,0", "960,0", "960,720", "320,720"];

fn birdseye(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_birdseye"))
        .args(args)
        .output()
        .expect("run birdseye")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("birdseye-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// Fails with a message that contains `needle`, without a panic.
fn assert_clean_failure(o: &Output, needle: &str) {
    let err = stderr(o);
    assert!(!o.status.success(), "expected failure, got success: {err}");
    assert!(!err.contains("panicked"), "panicked: {err}");
    assert!(
        err.to_lowercase().contains(&needle.to_lowercase()),
        "error does not mention {needle:?}: {err}"
    );
}

fn path_str(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn gray_blur_and_warp_run_on_both_backends_and_agree() {
    let dir = scratch("agree");
    let input = common::opencv_ref("straight_lines1_decoded_bgr.png");
    for backend in ["cpu", "gpu"] {
        let gray = dir.join(format!("gray_{backend}.png"));
        let o = birdseye(&[
            "gray",
            "--input",
            path_str(&input),
            "--output",
            path_str(&gray),
            "--backend",
            backend,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let blur = dir.join(format!("blur_{backend}.png"));
        let o = birdseye(&[
            "blur",
            "--input",
            path_str(&gray),
            "--output",
            path_str(&blur),
            "--backend",
            backend,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let mut args = vec!["warp", "--input", path_str(&input)];
        let warped = dir.join(format!("warp_{backend}.png"));
        args.extend(["--output", path_str(&warped), "--backend", backend, "--src"]);
        args.extend(BEV_SRC);
        args.push("--dst");
        args.extend(BEV_DST);
        let o = birdseye(&args);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let load = |name: &str| birdseye::Gray8::load(&dir.join(name)).unwrap();
    let reference =
        birdseye::Gray8::load(&common::opencv_ref("straight_lines1_blur5.png")).unwrap();
    assert_eq!(load("blur_cpu.png"), reference);
    assert_eq!(load("blur_gpu.png"), reference);
    let (a, b) = (load("warp_cpu.png"), load("warp_gpu.png"));
    let (over, _) = common::diff_stats(&a.data, &b.data, 1);
    assert_eq!(over, 0);
}

#[test]
fn unreadable_and_corrupt_images_are_clear_errors() {
    let dir = scratch("corrupt");
    let out = dir.join("out.png");
    let o = birdseye(&[
        "gray",
        "--input",
        "/nonexistent/frame.png",
        "--output",
        path_str(&out),
        "--backend",
        "cpu",
    ]);
    assert_clean_failure(&o, "/nonexistent/frame.png");
    let corrupt = dir.join("corrupt.png");
    let mut bytes = std::fs::read(common::opencv_ref("straight_lines1_gray.png")).unwrap();
    bytes.truncate(bytes.len() / 3);
    std::fs::write(&corrupt, &bytes).unwrap();
    let o = birdseye(&[
        "blur",
        "--input",
        path_str(&corrupt),
        "--output",
        path_str(&out),
        "--backend",
        "cpu",
    ]);
    assert_clean_failure(&o, "cannot decode");
    // A PNG header claiming a 0x0 image.
    let zero = dir.join("zero.png");
    let mut png = b"\x89PNG\r\n\x1a\n\x00\x00\x00\x0dIHDR".to_vec();
    png.extend([0, 0, 0, 0, 0, 0, 0, 0, 8, 0, 0, 0, 0, 0, 0, 0, 0]);
    std::fs::write(&zero, &png).unwrap();
    let o = birdseye(&[
        "gray",
        "--input",
        path_str(&zero),
        "--output",
        path_str(&out),
        "--backend",
        "cpu",
    ]);
    assert_clean_failure(&o, "zero.png");
}

#[test]
fn bad_homographies_and_sizes_are_clear_errors() {
    let dir = scratch("homography");
    let input = common::opencv_ref("straight_lines1_gray.png");
    let out = dir.join("out.png");
    let singular = dir.join("singular.json");
    std::fs::write(&singular, r#"{"H": [[1,2,3],[2,4,6],[0,0,0]]}"#).unwrap();
    let malformed = dir.join("malformed.json");
    std::fs::write(&malformed, r#"{"H": [[1,0,0],[0,1"#).unwrap();
    let wrong_shape = dir.join("wrong_shape.json");
    std::fs::write(&wrong_shape, r#"{"H": [[1,0],[0,1]]}"#).unwrap();
    let identity = dir.join("identity.json");
    std::fs::write(&identity, r#"{"H": [[1,0,0],[0,1,0],[0,0,1]]}"#).unwrap();
    for (file, needle) in [
        (&singular, "singular"),
        (&malformed, "malformed"),
        (&wrong_shape, "field H"),
    ] {
        for backend in ["cpu", "gpu"] {
            let o = birdseye(&[
                "warp",
                "--input",
                path_str(&input),
                "--output",
                path_str(&out),
                "--homography",
                path_str(file),
                "--backend",
                backend,
            ]);
            assert_clean_failure(&o, needle);
        }
    }
    for size in ["0x100", "100x0", "16385x10", "20000x20000"] {
        let o = birdseye(&[
            "warp",
            "--input",
            path_str(&input),
            "--output",
            path_str(&out),
            "--homography",
            path_str(&identity),
            "--size",
            size,
        ]);
        assert_clean_failure(&o, "output size");
    }
    let o = birdseye(&[
        "warp",
        "--input",
        path_str(&input),
        "--output",
        path_str(&out),
        "--src",
        "0,0",
        "1,1",
        "2,2",
        "3,3",
        "--dst",
        "0,0",
        "1,0",
        "1,1",
        "0,1",
    ]);
    assert_clean_failure(&o, "degenerate");
    let o = birdseye(&[
        "warp",
        "--input",
        path_str(&input),
        "--output",
        path_str(&out),
        "--src",
        "0,0",
        "1,1",
        "2,2",
        "nan,3",
        "--dst",
        "0,0",
        "1,0",
        "1,1",
        "0,1",
    ]);
    assert_clean_failure(&o, "nan");
}

#[test]
fn bad_camera_files_are_clear_errors() {
    let dir = scratch("camera");
    let input = common::opencv_ref("straight_lines1_gray.png");
    let out = dir.join("out.png");
    let identity = dir.join("identity.json");
    std::fs::write(&identity, r#"{"H": [[1,0,0],[0,1,0],[0,0,1]]}"#).unwrap();
    let cases = [
        (
            r#"{"camera_matrix": [[0,0,640],[0,1000,360],[0,0,1]], "dist_coeffs": [0,0,0,0,0]}"#,
            "camera_matrix",
        ),
        (
            r#"{"camera_matrix": [[1000,0,640],[0,1000,360],[0,0,1]], "dist_coeffs": [0,0]}"#,
            "dist_coeffs",
        ),
        (
            r#"{"camera_matrix": [[1000,0,640],[0,1000,360],[0,0,1]]}"#,
            "dist_coeffs",
        ),
        (r#"{"camera_matrix": "#, "malformed"),
    ];
    for (i, (text, needle)) in cases.iter().enumerate() {
        let camera = dir.join(format!("camera{i}.json"));
        std::fs::write(&camera, text).unwrap();
        let o = birdseye(&[
            "warp",
            "--input",
            path_str(&input),
            "--output",
            path_str(&out),
            "--homography",
            path_str(&identity),
            "--camera",
            path_str(&camera),
        ]);
        assert_clean_failure(&o, needle);
    }
}

#[test]
fn bad_blur_parameters_are_clear_errors() {
    let dir = scratch("blur");
    let input = common::opencv_ref("straight_lines1_gray.png");
    let out = dir.join("out.png");
    for k in ["4", "0", "17"] {
        let o = birdseye(&[
            "blur",
            "--input",
            path_str(&input),
            "--output",
            path_str(&out),
            "--ksize",
            k,
        ]);
        assert_clean_failure(&o, "ksize");
    }
    let o = birdseye(&[
        "blur",
        "--input",
        path_str(&input),
        "--output",
        path_str(&out),
        "--sigma",
        "NaN",
    ]);
    assert_clean_failure(&o, "sigma");
}

#[test]
fn batch_run_goes_past_bad_frames_and_reports_them() {
    let dir = scratch("batch");
    let frames = dir.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    std::fs::copy(
        common::opencv_ref("straight_lines1_decoded_bgr.png"),
        frames.join("a.png"),
    )
    .unwrap();
    std::fs::write(frames.join("b.png"), b"not an image").unwrap();
    let small = image::RgbImage::new(64, 48);
    small.save(frames.join("c.png")).unwrap();
    std::fs::copy(
        common::opencv_ref("straight_lines1_decoded_bgr.png"),
        frames.join("d.png"),
    )
    .unwrap();
    let out = dir.join("bev");
    let summary = dir.join("summary.json");
    for backend in ["cpu", "gpu"] {
        let mut args = vec![
            "run",
            "--input",
            path_str(&frames),
            "--out",
            path_str(&out),
            "--summary",
            path_str(&summary),
            "--backend",
            backend,
            "--src",
        ];
        args.extend(BEV_SRC);
        args.push("--dst");
        args.extend(BEV_DST);
        let o = birdseye(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        let text = String::from_utf8_lossy(&o.stdout).to_string();
        assert!(text.contains("processed 2 frames"), "{text}");
        assert!(text.contains("2 failed"), "{text}");
        assert!(text.contains("b.png") && text.contains("c.png"), "{text}");
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
        assert_eq!(s["frames_ok"], 2);
        assert_eq!(s["failures"].as_array().unwrap().len(), 2);
        assert!(out.join("bev_000000.png").exists() && out.join("bev_000003.png").exists());
        args.push("--strict");
        let o = birdseye(&args);
        assert_clean_failure(&o, "2 frames failed");
    }
}

#[test]
fn without_a_matching_adapter_auto_falls_back_to_the_cpu_and_gpu_fails_clearly() {
    let dir = scratch("adapter");
    let input = common::opencv_ref("straight_lines1_gray.png");
    let out = dir.join("out.png");
    let run = |backend: &str| {
        Command::new(env!("CARGO_BIN_EXE_birdseye"))
            .args([
                "blur",
                "--input",
                path_str(&input),
                "--output",
                path_str(&out),
                "--backend",
                backend,
            ])
            .env("BIRDSEYE_ADAPTER", "no-such-adapter")
            .output()
            .unwrap()
    };
    let auto = run("auto");
    assert!(auto.status.success(), "{}", stderr(&auto));
    let notes: Vec<String> = stderr(&auto)
        .lines()
        .filter(|l| l.contains("no-such-adapter"))
        .map(String::from)
        .collect();
    assert_eq!(notes.len(), 1, "one clear line: {notes:?}");
    assert!(notes[0].contains("running on the CPU"));
    let reference =
        birdseye::Gray8::load(&common::opencv_ref("straight_lines1_blur5.png")).unwrap();
    assert_eq!(birdseye::Gray8::load(&out).unwrap(), reference);
    assert_clean_failure(&run("gpu"), "no-such-adapter");
}

#[test]
fn run_with_a_posed_camera_file_gives_a_metric_birds_eye_view() {
    // synth writes a frame and the camera.json (K, distortion, roll/tilt/pan, height) it was
    // rendered with; run then warps to the road rectangle -6..6 m across, 5..35 m ahead.
    let dir = scratch("metric");
    let o = birdseye(&["synth", "--out", path_str(&dir)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let results = dir.join("results.jsonl");
    let o = birdseye(&[
        "run",
        "--input",
        path_str(&dir.join("image.png")),
        "--camera",
        path_str(&dir.join("camera.json")),
        "--road",
        "-6,6,5,35",
        "--size",
        "1280x720",
        "--results",
        path_str(&results),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let line = std::fs::read_to_string(&results).unwrap();
    let record: serde_json::Value = serde_json::from_str(line.lines().next().unwrap()).unwrap();
    // The left marking is at x = -1.8 m: the metric fit's constant term is its offset at the
    // car (a straight line: no slope, no curvature).
    let left = record["lanes"]["left"]["fit_m"][2].as_f64().unwrap();
    assert!(
        (left + 1.8).abs() < 0.1,
        "left line at x = {left} m: {record}"
    );
    let pose = &record["pose"];
    assert!(pose["tilt"].as_f64().is_some(), "{record}");
    let o = birdseye(&[
        "run",
        "--input",
        path_str(&dir.join("image.png")),
        "--camera",
        path_str(&dir.join("camera.json")),
        "--road",
        "-6,6,-5,35",
    ]);
    assert_clean_failure(&o, "road");
}

#[test]
fn run_streams_a_video_through_ffmpeg() {
    // CI installs ffmpeg (.ci/run); a missing ffmpeg is a failure here, not a skip.
    let dir = scratch("video");
    let video = dir.join("drive.mp4");
    let made = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-loop", "1", "-i"])
        .arg(common::opencv_ref("straight_lines1_decoded_bgr.png"))
        .args([
            "-frames:v",
            "6",
            "-c:v",
            "mpeg4",
            "-q:v",
            "2",
            "-pix_fmt",
            "yuv420p",
        ])
        .arg(&video)
        .status()
        .expect("ffmpeg is needed for the video test (apt-get install ffmpeg)");
    assert!(made.success());
    let summary = dir.join("summary.json");
    let mut args = vec![
        "run",
        "--input",
        path_str(&video),
        "--summary",
        path_str(&summary),
        "--backend",
        "cpu",
        "--src",
    ];
    args.extend(BEV_SRC);
    args.push("--dst");
    args.extend(BEV_DST);
    let o = birdseye(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(s["frames_ok"], 6, "{s}");
    assert_eq!(s["frames_failed"], 0, "{s}");
    // A file that claims to be a video but is not: one clear failure, then the summary.
    let fake = dir.join("fake.mp4");
    std::fs::write(&fake, b"not a video").unwrap();
    let o = birdseye(&[
        "run",
        "--input",
        path_str(&fake),
        "--homography",
        path_str(&dir.join("none.json")),
    ]);
    assert_clean_failure(&o, "none.json");
    let identity = dir.join("identity.json");
    std::fs::write(&identity, r#"{"H": [[1,0,0],[0,1,0],[0,0,1]]}"#).unwrap();
    let o = birdseye(&[
        "run",
        "--input",
        path_str(&fake),
        "--homography",
        path_str(&identity),
    ]);
    assert_clean_failure(&o, "no frame could be processed");
    assert!(String::from_utf8_lossy(&o.stdout).contains("fake.mp4"));
}

/// A worker count the environment names is the user's: birdseye runs lavapipe with it and says
/// so, where without one it sets its own (the next test).
#[test]
fn bench_keeps_the_software_rasterizers_worker_count_the_environment_names() {
    let dir = scratch("bench-workers");
    let json = dir.join("bench.json");
    let o = Command::new(env!("CARGO_BIN_EXE_birdseye"))
        .args([
            "bench",
            "--backend",
            "gpu",
            "--adapter",
            "cpu",
            "--runs",
            "1",
            "--stages",
            "gray",
            "--size",
            "64x36",
            "--json",
            path_str(&json),
        ])
        .env("LP_NUM_THREADS", "3")
        .output()
        .expect("run birdseye");
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(report["software_gpu"], true, "{report}");
    assert_eq!(report["software_gpu_threads"], "3", "{report}");
    assert_eq!(
        report["software_gpu_threads_set_by"], "environment",
        "{report}"
    );
    assert!(String::from_utf8_lossy(&o.stdout)
        .contains("its worker threads: LP_NUM_THREADS=3, from the environment"));
}

#[test]
fn bench_times_the_cpu_whole_frame_on_one_thread_in_row_bands_and_frames_across_cores() {
    // With all threads, the CPU's whole frame both ways on every core: one frame at a time in
    // row bands (the least latency a frame) and whole frames side by side (the most frames a
    // second); the same results as one thread (the bench fails on a different digest).
    let dir = scratch("bench-cpu-spread");
    let json = dir.join("bench.json");
    let o = birdseye(&[
        "bench",
        "--backend",
        "cpu",
        "--threads",
        "1,all",
        "--stages",
        "frame",
        "--size",
        "320x180",
        "--runs",
        "2",
        "--frames",
        "4",
        "--warm-up",
        "0",
        "--json",
        path_str(&json),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let cores = report["cores"].as_u64().unwrap();
    let rows = report["pipeline"].as_array().unwrap();
    let labels: Vec<&str> = rows
        .iter()
        .map(|r| r["backend"].as_str().unwrap())
        .collect();
    assert_eq!(
        labels,
        [
            "cpu".to_string(),
            format!("cpu, row bands on {cores} cores"),
            format!("cpu, frames across {cores} cores"),
        ],
        "{report}"
    );
    for row in rows {
        assert_eq!(row["digest"], rows[0]["digest"], "{row}");
        assert_eq!(row["frames"].as_u64(), Some(4), "{row}");
    }
    assert!(String::from_utf8_lossy(&o.stdout).contains("cpu, row bands on"));
}

#[test]
fn bench_times_the_chosen_stages_at_the_chosen_size_on_both_backends() {
    let dir = scratch("bench");
    let (json, plot) = (dir.join("bench.json"), dir.join("bench.png"));
    let o = birdseye(&[
        "bench",
        "--backend",
        "cpu,gpu",
        "--runs",
        "2",
        "--warm-up",
        "50",
        "--stages",
        "gray,warp-rgba,canny,frame",
        "--size",
        "320x180",
        "--in-flight",
        "1,2",
        "--queues",
        "1,2",
        "--frames",
        "4",
        "--json",
        path_str(&json),
        "--plot",
        path_str(&plot),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(
        (report["width"].as_u64(), report["height"].as_u64()),
        (Some(320), Some(180))
    );
    // Each measurement's warm-up, as asked, in the JSON and on the screen.
    assert_eq!(report["warm_up_ms"].as_u64(), Some(50), "{report}");
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("median of 2 runs after 50 ms of warm-up each")
    );
    // Whether the kernels voted across subgroups, in the JSON and on the screen.
    assert!(report["subgroup_vote"].is_boolean(), "{report}");
    let shown = if report["subgroup_vote"] == true {
        "subgroup vote: on"
    } else {
        "subgroup vote: off"
    };
    assert!(String::from_utf8_lossy(&o.stdout).contains(shown));
    // On a software rasterizer, how many worker threads it ran (Mesa's LP_NUM_THREADS) and who
    // chose them: the environment's count where it names one, else birdseye's two a core.
    if report["software_gpu"] == true {
        let (shown, set_by) = match std::env::var("LP_NUM_THREADS") {
            Ok(n) => (
                format!("its worker threads: LP_NUM_THREADS={n}, from the environment"),
                "environment",
            ),
            Err(_) => {
                let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
                let n = birdseye::gpu::software::default_workers(cores);
                (
                    format!("its worker threads: LP_NUM_THREADS={n}, birdseye's default"),
                    "birdseye",
                )
            }
        };
        assert_eq!(report["software_gpu_threads_set_by"], set_by, "{report}");
        assert!(
            String::from_utf8_lossy(&o.stdout).contains(&shown),
            "{shown}"
        );
    }
    // Whether the stages ran their 64-bit-integer kernels, likewise.
    let shown = match report["shader_int64"].as_bool() {
        Some(true) => "64-bit integers: on",
        Some(false) => "64-bit integers: off",
        None => panic!("no shader_int64 in {report}"),
    };
    assert!(String::from_utf8_lossy(&o.stdout).contains(shown));
    // And how the whole-frame rows upload a frame.
    let upload = if report["mapped_frame_upload"] == true {
        "frame upload: mapped"
    } else {
        assert_eq!(report["mapped_frame_upload"], false, "{report}");
        "frame upload: staged"
    };
    assert!(String::from_utf8_lossy(&o.stdout).contains(upload));
    let rows = report["stages"].as_array().unwrap();
    let stages: Vec<(&str, &str)> = rows
        .iter()
        .map(|r| {
            (
                r["stage"].as_str().unwrap(),
                &r["backend"].as_str().unwrap()[..3],
            )
        })
        .collect();
    let want = ["gray", "warp rgba", "canny 50/150"];
    let expected: Vec<(&str, &str)> = ["cpu", "gpu"]
        .iter()
        .flat_map(|b| want.iter().map(move |s| (*s, *b)))
        .collect();
    assert_eq!(stages, expected);
    for s in want {
        let digests: Vec<&str> = rows
            .iter()
            .filter(|r| r["stage"] == s)
            .map(|r| r["digest"].as_str().unwrap())
            .collect();
        assert_eq!(digests[0], digests[1], "{s}");
    }
    // What a call reads and writes, the same on both backends: 320x180 RGBA in, gray out for
    // gray; RGBA both ways for the RGBA warp; gray both ways for Canny.
    let pixels = 320 * 180;
    for row in rows {
        let want = match row["stage"].as_str().unwrap() {
            "gray" => (4 * pixels, pixels),
            "warp rgba" => (4 * pixels, 4 * pixels),
            _ => (pixels, pixels),
        };
        let bytes = &row["bytes"];
        assert_eq!(
            (bytes["read"].as_u64(), bytes["written"].as_u64()),
            (Some(want.0), Some(want.1)),
            "{row}"
        );
    }
    assert!(String::from_utf8_lossy(&o.stdout).contains("kB in -> out"));
    assert!(String::from_utf8_lossy(&o.stdout).contains("230 -> 58"));
    let pipeline = report["pipeline"].as_array().unwrap();
    assert_eq!(
        pipeline.len(),
        5,
        "cpu, then gpu at 1 and 2 in flight on one queue and on two"
    );
    let spread: Vec<(u64, u64)> = pipeline
        .iter()
        .map(|r| {
            (
                r["queues"].as_u64().unwrap(),
                r["in_flight"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(spread, [(1, 1), (1, 1), (1, 2), (2, 1), (2, 2)]);
    for row in pipeline {
        assert_eq!(row["frames"].as_u64(), Some(4));
        // The GPU rows upload a frame a frame: the RGBA source.
        if row["backend"].as_str().unwrap().starts_with("gpu") {
            assert_eq!(row["upload_bytes"].as_u64(), Some(4 * pixels), "{row}");
        }
        assert_eq!(row["digest"], pipeline[0]["digest"]);
        // Every row ran once a round, the rows in turn, and reports its median round.
        let mut rounds: Vec<f64> = row["rounds_ms_per_frame"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(rounds.len(), birdseye::bench::WHOLE_FRAME_ROUNDS, "{row}");
        rounds.sort_by(f64::total_cmp);
        assert_eq!(
            row["ms_per_frame"].as_f64(),
            Some(rounds[rounds.len() / 2]),
            "{row}"
        );
    }
    assert!(pipeline[0]["warped_by_run_map"].is_null(), "the CPU row");
    // Each row's CPU time (the whole process's: a software adapter's workers too) and the cores
    // it kept busy, at most the machine's; the CPU row runs its frame on one thread.
    let cores = report["cores"].as_f64().unwrap();
    for row in pipeline {
        let (cpu, busy) = (
            row["process_cpu_ms_per_frame"].as_f64().unwrap(),
            row["cores_busy"].as_f64().unwrap(),
        );
        assert!(cpu > 0.0 && busy > 0.0 && busy <= cores + 0.1, "{row}");
    }
    assert!(
        pipeline[0]["cores_busy"].as_f64().unwrap() < 1.5,
        "{}",
        pipeline[0]
    );
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(
        text.matches("    CPU time of this process: ").count(),
        5,
        "{text}"
    );
    assert!(
        text.contains("  gpu, frames in flight 1, 2 on one queue: "),
        "{text}"
    );
    assert!(
        text.contains("  gpu, frames in flight 1, 2 on 2 queues (each): "),
        "{text}"
    );
    assert!(text.contains(" 2 queues, in flight  2 each: "), "{text}");
    for row in &pipeline[1..] {
        // The bench's frames share one homography: after the warm-up frame, every frame's
        // colour warp reads the run map.
        assert_eq!(row["warped_by_run_map"].as_u64(), Some(4), "{row}");
        if report["device_timestamps"] == true {
            let stages = row["device_stages"].as_array().unwrap();
            // The bench's frame has the colour branch: its warp pass makes both views from the
            // frame, so there is no gray pass.
            let names: Vec<&str> = stages
                .iter()
                .map(|s| s["stage"].as_str().unwrap())
                .collect();
            assert_eq!(
                names,
                [
                    "undistort + warp gray (+ colour or its paint from the frame, with lanes)",
                    "blur",
                    "edges (Canny, list, Hough, histogram)",
                    "lane features + list"
                ],
                "{row}"
            );
            let total: f64 = stages.iter().map(|s| s["ms"].as_f64().unwrap()).sum();
            assert!(total > 0.0 && total <= 1.01 * row["device_ms_per_frame"].as_f64().unwrap());
        }
    }
    assert!(String::from_utf8_lossy(&o.stdout)
        .contains("warp by the run map (the homography repeats): 4 of 4 frames"));
    assert!(std::fs::metadata(&plot).unwrap().len() > 1000);
    std::fs::remove_dir_all(&dir).ok();
}

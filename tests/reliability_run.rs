//! `run` under stress (issue 11): interrupted mid-batch by SIGTERM, and its memory over a long
//! batch.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "birdseye-reliability-run-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn text(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Complete lines of a file being written (a last line without its newline is not counted).
fn complete_lines(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .map(|t| t.matches('\n').count())
        .unwrap_or(0)
}

#[test]
fn sigterm_mid_batch_leaves_whole_result_lines_and_the_summary() {
    let dir = scratch("sigterm");
    let results = dir.join("results.jsonl");
    let summary = dir.join("summary.json");
    let log = dir.join("stderr.txt");
    // The built-in drive: 75 rendered frames, far more than are done when the signal comes.
    let mut child = Command::new(env!("CARGO_BIN_EXE_birdseye"))
        .args([
            "run",
            "--backend",
            "cpu",
            "--quiet",
            "--results",
            text(&results),
            "--summary",
            text(&summary),
        ])
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .expect("start birdseye run");
    let started = Instant::now();
    while complete_lines(&results) < 3 {
        if let Some(status) = child.try_wait().unwrap() {
            panic!(
                "run ended ({status}) before the signal: {}",
                std::fs::read_to_string(&log).unwrap_or_default()
            );
        }
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "no results after 300 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if started.elapsed() > Duration::from_secs(300) {
            let _ = child.kill();
            panic!("run did not stop after SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let err = std::fs::read_to_string(&log).unwrap();
    assert!(!status.success(), "an interrupted run must exit non-zero");
    assert!(err.contains("interrupted"), "{err}");
    assert!(!err.contains("panicked"), "{err}");

    let text = std::fs::read_to_string(&results).unwrap();
    assert!(text.ends_with('\n'), "the last line is cut: {text:?}");
    let mut indices = Vec::new();
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line)
            .unwrap_or_else(|e| panic!("not a whole JSON line ({e}): {line:?}"));
        indices.push(v["index"].as_u64().expect("a frame index"));
    }
    // In frame order, none twice, and the batch really was cut short.
    assert!(indices.windows(2).all(|w| w[0] < w[1]), "{indices:?}");
    assert!(indices.len() >= 3 && indices.len() < 75, "{indices:?}");

    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(s["interrupted"], serde_json::json!(true), "{s}");
    let done = s["frames_ok"].as_u64().unwrap() + s["frames_failed"].as_u64().unwrap();
    assert_eq!(done as usize, indices.len(), "{s}");
}

/// Max RSS of `birdseye run` over the first `frames` frames of `video`, kB (`/usr/bin/time -v`).
fn run_max_rss_kb(video: &Path, frames: u32, dir: &Path) -> u64 {
    let results = dir.join(format!("results_{frames}.jsonl"));
    let o = Command::new("/usr/bin/time")
        .arg("-v")
        .arg(env!("CARGO_BIN_EXE_birdseye"))
        .args([
            "run",
            "--input",
            text(video),
            "--frames",
            &frames.to_string(),
        ])
        .args(["--backend", "cpu", "--quiet", "--results", text(&results)])
        .args(["--src", "100,100", "220,100", "300,179", "20,179"])
        .args(["--dst", "80,0", "240,0", "240,179", "80,179"])
        .output()
        .expect("/usr/bin/time");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert_eq!(complete_lines(&results), frames as usize);
    err.lines()
        .find_map(|l| l.trim().strip_prefix("Maximum resident set size (kbytes):"))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("no max RSS in: {err}"))
}

#[test]
fn memory_over_1000_frames_stays_within_10_percent_of_100() {
    let dir = scratch("memory");
    let video = dir.join("drive.mp4");
    let o = Command::new("ffmpeg")
        .args(["-loglevel", "error", "-y", "-f", "lavfi"])
        .args(["-i", "testsrc=size=320x180:rate=25", "-frames:v", "1000"])
        .args(["-pix_fmt", "yuv420p", text(&video)])
        .output()
        .expect("ffmpeg");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let short = run_max_rss_kb(&video, 100, &dir);
    let long = run_max_rss_kb(&video, 1000, &dir);
    println!("max RSS: 100 frames {short} kB, 1000 frames {long} kB");
    assert!(
        (long as f64) <= 1.10 * short as f64,
        "1000 frames {long} kB against 100 frames {short} kB"
    );
}

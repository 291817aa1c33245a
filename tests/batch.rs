//! Fleet batches (issue 13): the manifest's errors, the shard assignment, the resumable drive
//! outputs (a task killed at several points and rerun gives the same final outputs), the merge,
//! and the deploy files' structure. Drives are tiny (synthetic 160x90 frames, a 40x100
//! bird's-eye view) so the whole file runs in seconds.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use birdseye::batch::{manifest::DriveEntry, Entry, Manifest, Shard};

const BIN: &str = env!("CARGO_BIN_EXE_birdseye");
/// The options every batch of this file runs with.
const OPTIONS: [&str; 6] = ["--size", "40x100", "--backend", "cpu", "--blur", "3"];

fn scratch(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("birdseye-batch-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Six synthetic frames with their camera, rendered once for every test.
fn frames() -> &'static Path {
    static FRAMES: OnceLock<PathBuf> = OnceLock::new();
    FRAMES.get_or_init(|| {
        let dir =
            std::env::temp_dir().join(format!("birdseye-batch-test-{}-frames", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let out = Command::new(BIN)
            .args([
                "synth", "--width", "160", "--height", "90", "--focal", "125",
            ])
            .args([
                "--frames",
                "6",
                "--supersample",
                "1",
                "--curvature",
                "0.002",
                "--out",
            ])
            .arg(&dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        dir
    })
}

/// A manifest in `dir`: drive `a` (the frames), `b` (the frames three times over: a longer
/// drive to kill in the middle of), `c` (the frames again), each with the camera.
fn write_manifest(dir: &Path) -> PathBuf {
    let f = frames().display().to_string();
    let camera = frames().join("camera.json").display().to_string();
    let text = format!(
        "{{\"id\": \"a\", \"input\": \"{f}\", \"camera\": \"{camera}\"}}\n\
         {{\"id\": \"b\", \"input\": [\"{f}\", \"{f}\", \"{f}\"], \"camera\": \"{camera}\"}}\n\
         {{\"id\": \"c\", \"input\": [\"{f}\"], \"camera\": \"{camera}\"}}\n"
    );
    let path = dir.join("drives.jsonl");
    std::fs::write(&path, text).unwrap();
    path
}

fn batch(manifest: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut cmd = Command::new(BIN);
    cmd.arg("batch")
        .arg("--manifest")
        .arg(manifest)
        .arg("--out")
        .arg(out)
        .args(OPTIONS)
        .args(extra)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("JOB_COMPLETION_INDEX")
        .env_remove("AWS_BATCH_JOB_ARRAY_INDEX")
        .env_remove(birdseye::batch::output::PAUSE_VARIABLE);
    cmd
}

fn run_ok(cmd: &mut Command) -> Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{:?} failed: {}",
        cmd,
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Every file under `out` but the task records, with its bytes; summary.json without its
/// timings (seconds, frames per second and the stage times differ between runs, the rest may
/// not).
fn final_outputs(out: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut files = BTreeMap::new();
    let mut stack = vec![out.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let rel = path.strip_prefix(out).unwrap().display().to_string();
            if rel == "_tasks" {
                continue;
            }
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            let mut bytes = std::fs::read(&path).unwrap();
            if path.file_name().unwrap() == "summary.json" {
                let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
                let o = v.as_object_mut().unwrap();
                assert!(o.remove("seconds").is_some());
                assert!(o.remove("frames_per_second").is_some());
                assert!(o.remove("stage_ms").is_some());
                bytes = serde_json::to_vec(&v).unwrap();
            }
            files.insert(rel, bytes);
        }
    }
    files
}

/// The outputs of an uninterrupted batch over [`write_manifest`]'s drives.
fn reference() -> &'static BTreeMap<String, Vec<u8>> {
    static REFERENCE: OnceLock<BTreeMap<String, Vec<u8>>> = OnceLock::new();
    REFERENCE.get_or_init(|| {
        let dir = scratch("reference");
        let manifest = write_manifest(&dir);
        let out = dir.join("out");
        run_ok(&mut batch(&manifest, &out, &[]));
        let files = final_outputs(&out);
        for id in ["a", "b", "c"] {
            assert!(
                files.contains_key(&format!("{id}/complete.json")),
                "{files:?}"
            );
            let records = &files[&format!("{id}/results.jsonl")];
            let lines = records.iter().filter(|&&b| b == b'\n').count();
            assert_eq!(lines, if id == "b" { 18 } else { 6 }, "drive {id}");
        }
        files
    })
}

fn wait_for(what: &str, child: &mut std::process::Child, mut done: impl FnMut() -> bool) {
    let start = Instant::now();
    while !done() {
        if let Ok(Some(status)) = child.try_wait() {
            panic!("the batch ended ({status}) before {what}");
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// The partial folder of drive `id`, if one exists.
fn partial(out: &Path, id: &str) -> Option<PathBuf> {
    std::fs::read_dir(out).ok()?.find_map(|e| {
        let path = e.ok()?.path();
        let name = path.file_name()?.to_string_lossy().into_owned();
        name.starts_with(&format!(".{id}.partial-")).then_some(path)
    })
}

fn lines_in(path: &Path) -> usize {
    std::fs::read(path).map_or(0, |b| b.iter().filter(|&&c| c == b'\n').count())
}

/// Kills a batch at a point (`pause`: the task waits there; otherwise `ready` says when), reruns
/// it, and checks the final outputs are the reference's, and that nothing looked complete
/// before the rerun unless it was.
fn kill_and_rerun(name: &str, pause: Option<&str>, signal: &str, ready: impl Fn(&Path) -> bool) {
    let dir = scratch(name);
    let manifest = write_manifest(&dir);
    let out = dir.join("out");
    let mut cmd = batch(&manifest, &out, &[]);
    if let Some(point) = pause {
        cmd.env(
            birdseye::batch::output::PAUSE_VARIABLE,
            format!("{point}:b:60000"),
        );
    }
    let mut child = cmd
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_for(name, &mut child, || ready(&out));
    let killed = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    assert!(
        !status.success(),
        "{name}: the killed batch exited {status}"
    );
    // Stopped while drive b is in flight: b does not look complete. SIGKILL leaves its partial
    // folder; SIGTERM stops the drive after its frame, removes the folder and records the task
    // as interrupted.
    assert!(!out.join("b").exists(), "{name}: b/ exists after the kill");
    if signal == "-KILL" {
        assert!(
            partial(&out, "b").is_some(),
            "{name}: no partial folder of b"
        );
    } else {
        assert!(
            partial(&out, "b").is_none(),
            "{name}: SIGTERM left b's partial folder"
        );
        let task: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("_tasks/shard-0-of-1.json")).unwrap())
                .unwrap();
        assert_eq!(task["interrupted"], true, "{name}: {task}");
    }
    assert!(
        out.join("a/complete.json").exists(),
        "{name}: a was complete before b"
    );
    let a_marker = std::fs::metadata(out.join("a/results.jsonl"))
        .unwrap()
        .modified()
        .unwrap();

    let rerun = run_ok(&mut batch(&manifest, &out, &[]));
    let log = String::from_utf8_lossy(&rerun.stderr);
    assert!(log.contains("drive a: complete, skipped"), "{name}: {log}");
    assert_eq!(
        std::fs::metadata(out.join("a/results.jsonl"))
            .unwrap()
            .modified()
            .unwrap(),
        a_marker,
        "{name}: the complete drive a was rewritten"
    );
    assert!(
        partial(&out, "b").is_none(),
        "{name}: the stale partial folder is still there"
    );
    let files = final_outputs(&out);
    assert_eq!(
        files.keys().collect::<Vec<_>>(),
        reference().keys().collect::<Vec<_>>()
    );
    for (rel, bytes) in reference() {
        assert!(
            files[rel] == *bytes,
            "{name}: {rel} differs from the uninterrupted run"
        );
    }
}

#[test]
fn killed_before_the_first_frame_then_rerun_gives_the_same_outputs() {
    reference();
    kill_and_rerun("kill-start", Some("drive-start"), "-KILL", |out| {
        partial(out, "b").is_some()
    });
}

#[test]
fn killed_mid_drive_then_rerun_gives_the_same_outputs() {
    reference();
    kill_and_rerun("kill-mid", Some("frame-3"), "-KILL", |out| {
        partial(out, "b").is_some_and(|p| lines_in(&p.join("results.jsonl")) >= 3)
    });
}

#[test]
fn terminated_mid_drive_then_rerun_gives_the_same_outputs() {
    // SIGTERM is what scancel and Kubernetes send: b stops after its frame and stays unmarked.
    reference();
    kill_and_rerun("term-mid", Some("frame-3"), "-TERM", |out| {
        partial(out, "b").is_some_and(|p| lines_in(&p.join("results.jsonl")) >= 3)
    });
}

#[test]
fn killed_after_the_summary_before_the_marker_then_rerun_gives_the_same_outputs() {
    reference();
    kill_and_rerun("kill-summary", Some("marker"), "-KILL", |out| {
        partial(out, "b").is_some_and(|p| p.join("summary.json").exists())
    });
}

#[test]
fn killed_with_the_marker_written_before_the_rename_then_rerun_gives_the_same_outputs() {
    reference();
    kill_and_rerun("kill-rename", Some("rename"), "-KILL", |out| {
        partial(out, "b").is_some_and(|p| p.join("complete.json").exists())
    });
}

#[test]
fn a_rerun_skips_complete_drives_and_other_options_redo_them() {
    let dir = scratch("skip");
    let manifest = write_manifest(&dir);
    let out = dir.join("out");
    run_ok(&mut batch(&manifest, &out, &["--shard", "0/2"]));
    let before = std::fs::metadata(out.join("a/results.jsonl"))
        .unwrap()
        .modified()
        .unwrap();
    let again = run_ok(&mut batch(&manifest, &out, &["--shard", "0/2"]));
    let log = String::from_utf8_lossy(&again.stderr);
    assert!(log.contains("drive a: complete, skipped"), "{log}");
    assert!(log.contains("drive c: complete, skipped"), "{log}");
    assert!(!log.contains("drive b"), "b is shard 1's: {log}");
    let task: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("_tasks/shard-0-of-2.json")).unwrap())
            .unwrap();
    assert_eq!(
        (task["skipped"].as_u64(), task["done"].as_u64()),
        (Some(2), Some(0))
    );
    let after = std::fs::metadata(out.join("a/results.jsonl"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(before, after, "a complete drive was rewritten");
    // Other options: the markers no longer match, the drives are redone.
    let redo = run_ok(&mut batch(
        &manifest,
        &out,
        &["--shard", "0/2", "--half-width", "0.8"],
    ));
    let log = String::from_utf8_lossy(&redo.stderr);
    assert!(log.contains("drive a: running"), "{log}");
    assert!(!log.contains("skipped"), "{log}");
}

#[test]
fn manifest_errors_name_their_line_and_do_not_stop_the_others() {
    let dir = scratch("manifest-errors");
    let f = frames().display().to_string();
    let camera = frames().join("camera.json").display().to_string();
    let text = format!(
        "{{\"id\": \"good\", \"input\": \"{f}\", \"camera\": \"{camera}\"}}\n\
         this is not json\n\
         \n\
         {{\"id\": \"gone\", \"input\": \"no-such-video.mp4\"}}\n\
         {{\"id\": \"good\", \"input\": \"{f}\"}}\n\
         {{\"input\": \"{f}\", \"camra\": \"x.json\"}}\n\
         {{\"id\": \"../escape\", \"input\": \"{f}\"}}\n\
         {{\"input\": []}}\n\
         {{\"id\": \"nocam\", \"input\": \"{f}\", \"camera\": \"missing-camera.json\"}}\n"
    );
    let path = dir.join("drives.jsonl");
    std::fs::write(&path, text).unwrap();
    let manifest = Manifest::load(&path).unwrap();
    let bad: Vec<(usize, usize, String)> = manifest
        .bad_lines()
        .map(|b| (b.position, b.line, b.error.to_string()))
        .collect();
    let lines: Vec<usize> = bad.iter().map(|b| b.1).collect();
    assert_eq!(lines, [2, 4, 5, 6, 7, 8, 9], "{bad:?}");
    // The blank line 3 takes no position: line 4 is position 2.
    assert_eq!(bad[1].0, 2);
    let expect = [
        "line 2: not a manifest entry",
        "line 4: field input: \"no-such-video.mp4\" does not exist",
        "line 5: id \"good\" is already the id of line 1",
        "line 6: not a manifest entry (unknown field `camra`",
        "line 7: field id \"../escape\"",
        "line 8: field input: needs at least one",
        "line 9: field camera: \"missing-camera.json\" does not exist",
    ];
    for ((_, _, msg), want) in bad.iter().zip(expect) {
        assert!(msg.contains(want), "{msg:?} lacks {want:?}");
        assert!(
            msg.contains("drives.jsonl"),
            "{msg:?} does not name the manifest"
        );
    }
    let good: Vec<&str> = manifest.drives().map(|d| d.id.as_str()).collect();
    assert_eq!(good, ["good"]);

    // The CLI: the good drive runs, the bad lines are reported, the exit status is non-zero.
    let out = dir.join("out");
    let result = batch(&path, &out, &["--frames", "1"]).output().unwrap();
    assert!(!result.status.success());
    let log = String::from_utf8_lossy(&result.stderr);
    assert!(log.contains("line 2: not a manifest entry"), "{log}");
    assert!(log.contains("line 9: field camera"), "{log}");
    assert!(out.join("good/complete.json").exists(), "{log}");
}

#[test]
fn default_ids_are_stable_folder_names() {
    let dir = scratch("default-ids");
    let f = frames().display().to_string();
    std::fs::write(
        dir.join("drives.jsonl"),
        format!("{{\"input\": \"{f}\"}}\n"),
    )
    .unwrap();
    let one = Manifest::load(&dir.join("drives.jsonl")).unwrap();
    let two = Manifest::load(&dir.join("drives.jsonl")).unwrap();
    let id = &one.drives().next().unwrap().id;
    assert_eq!(id, &two.drives().next().unwrap().id);
    let stem = frames().file_name().unwrap().to_string_lossy().into_owned();
    assert!(id.starts_with(&format!("{stem}-")), "{id}");
    assert!(birdseye::batch::manifest::check_id(id).is_ok(), "{id}");
}

#[test]
fn every_drive_falls_to_exactly_one_shard_by_position() {
    for n in 1..=5u32 {
        let shards: Vec<Shard> = (0..n).map(|k| Shard::new(k, n).unwrap()).collect();
        for position in 0..23usize {
            let owners: Vec<u32> = shards
                .iter()
                .filter(|s| s.owns(position))
                .map(|s| s.index)
                .collect();
            assert_eq!(
                owners,
                [(position % n as usize) as u32],
                "position {position} of {n}"
            );
        }
    }
    assert_eq!(Shard::parse("2/3").unwrap(), Shard { index: 2, count: 3 });
    // A manifest's drives split by position, blank lines not counted.
    let text = "{\"id\":\"p0\",\"input\":\".\"}\n\n{\"id\":\"p1\",\"input\":\".\"}\n{\"id\":\"p2\",\"input\":\".\"}\n";
    let manifest = Manifest::parse(text, Path::new("m.jsonl"), Path::new("."));
    let of = |k| -> Vec<String> {
        let shard = Shard::new(k, 2).unwrap();
        manifest
            .entries
            .iter()
            .filter(|e| shard.owns(e.position()))
            .map(|e| match e {
                Entry::Drive(DriveEntry { id, .. }) => id.clone(),
                Entry::Bad(b) => panic!("{}", b.error),
            })
            .collect()
    };
    assert_eq!(of(0), ["p0", "p2"]);
    assert_eq!(of(1), ["p1"]);
}

#[test]
fn bad_shards_are_refused_naming_the_flag_or_the_variables() {
    let dir = scratch("bad-shards");
    let manifest = write_manifest(&dir);
    for (shard, want) in [
        ("3/2", "shard 3 of 2 does not exist"),
        ("0/0", "the shard count must be at least 1"),
        ("1", "expected K/N or auto"),
        ("a/2", "is not a whole number"),
    ] {
        let out = batch(&manifest, &dir.join("out"), &["--shard", shard])
            .output()
            .unwrap();
        assert!(!out.status.success(), "--shard {shard}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("--shard") && err.contains(want),
            "--shard {shard}: {err}"
        );
    }
    let out = batch(&manifest, &dir.join("out"), &["--shard", "auto"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    for var in [
        "SLURM_ARRAY_TASK_ID",
        "JOB_COMPLETION_INDEX",
        "AWS_BATCH_JOB_ARRAY_INDEX",
    ] {
        assert!(err.contains(var), "{err}");
    }
    assert!(!dir.join("out").exists(), "a refused shard wrote output");
    // Inside a Slurm array: the task takes its shard and says where it came from.
    let out = batch(
        &manifest,
        &dir.join("slurm"),
        &["--shard", "auto", "--frames", "1"],
    )
    .env("SLURM_ARRAY_TASK_ID", "5")
    .env("SLURM_ARRAY_TASK_MIN", "4")
    .env("SLURM_ARRAY_TASK_COUNT", "2")
    .output()
    .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("shard 1/2 from Slurm (SLURM_ARRAY_TASK_ID=5"),
        "{err}"
    );
    assert!(dir.join("slurm/b/complete.json").exists());
    assert!(!dir.join("slurm/a").exists());
}

#[test]
fn merge_names_missing_and_failed_drives_and_is_deterministic() {
    let dir = scratch("merge");
    let manifest = write_manifest(&dir);
    // A fourth drive that fails (not a video), a fifth line that is not JSON.
    std::fs::write(dir.join("broken.mp4"), vec![b'x'; 4096]).unwrap();
    let mut text = std::fs::read_to_string(&manifest).unwrap();
    text.push_str("{\"id\": \"broken\", \"input\": \"broken.mp4\"}\nnot json\n");
    std::fs::write(&manifest, text).unwrap();
    let out = dir.join("out");
    // Shard 0 of 2 only: a, c, and the bad line (position 4); b and broken (1, 3) missing.
    let result = batch(&manifest, &out, &["--shard", "0/2", "--frames", "2"])
        .output()
        .unwrap();
    assert!(
        !result.status.success(),
        "a bad line in the shard is a failure"
    );
    let merge = |to: &Path| {
        Command::new(BIN)
            .arg("merge")
            .arg(&out)
            .arg("--manifest")
            .arg(&manifest)
            .arg("-o")
            .arg(to)
            .output()
            .unwrap()
    };
    let first = merge(&dir.join("fleet.json"));
    assert!(first.status.success());
    let stdout = String::from_utf8_lossy(&first.stdout);
    assert!(stdout.contains("missing b (manifest line 2)"), "{stdout}");
    assert!(
        stdout.contains("missing broken (manifest line 4)"),
        "{stdout}"
    );
    assert!(stdout.contains("resubmit shards: --array=0,1"), "{stdout}");
    let fleet: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("fleet.json")).unwrap()).unwrap();
    assert_eq!(fleet["drives_total"], 5);
    assert_eq!(
        (
            fleet["done"].as_u64(),
            fleet["failed"].as_u64(),
            fleet["missing"].as_u64()
        ),
        (Some(2), Some(1), Some(2))
    );
    assert_eq!(fleet["frames_ok"], 4);
    let incomplete: Vec<(&str, u64)> = fleet["incomplete"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| (i["id"].as_str().unwrap(), i["shard"].as_u64().unwrap()))
        .collect();
    assert_eq!(incomplete, [("b", 1), ("broken", 1), ("line 5", 0)]);
    assert!(fleet["failures"][0]["reason"]
        .as_str()
        .unwrap()
        .contains("line 5"));
    assert_eq!(fleet["tasks"][0]["shard"], "0/2");
    // The rest of the fleet: shard 1 runs b and fails broken, with the reason.
    let rest = batch(&manifest, &out, &["--shard", "1/2", "--frames", "2"])
        .output()
        .unwrap();
    assert!(!rest.status.success());
    let second = merge(&dir.join("fleet2.json"));
    assert!(second.status.success());
    let fleet: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("fleet2.json")).unwrap()).unwrap();
    assert_eq!(
        (
            fleet["done"].as_u64(),
            fleet["failed"].as_u64(),
            fleet["missing"].as_u64()
        ),
        (Some(3), Some(2), Some(0))
    );
    let failures: Vec<&str> = fleet["failures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["id"].as_str().unwrap())
        .collect();
    assert_eq!(failures, ["broken", "line 5"]);
    assert!(
        fleet["failures"][0]["reason"]
            .as_str()
            .unwrap()
            .contains("broken.mp4"),
        "{}",
        fleet["failures"][0]
    );
    assert_eq!(fleet["tasks"].as_array().unwrap().len(), 2);
    // The same folder merges to the same bytes.
    assert!(merge(&dir.join("fleet3.json")).status.success());
    assert_eq!(
        std::fs::read(dir.join("fleet2.json")).unwrap(),
        std::fs::read(dir.join("fleet3.json")).unwrap()
    );
    // --strict: non-zero while a drive is not done.
    let strict = Command::new(BIN)
        .arg("merge")
        .arg(&out)
        .arg("--manifest")
        .arg(&manifest)
        .arg("-o")
        .arg(dir.join("fleet4.json"))
        .arg("--strict")
        .output()
        .unwrap();
    assert!(!strict.status.success());
}

/// Block YAML (maps, lists, plain or double-quoted scalars, `#` comment lines) as JSON: the
/// subset the deploy manifest keeps to, so its structure is checked without a YAML library.
/// Anything outside the subset fails the test.
fn block_yaml(text: &str) -> serde_json::Value {
    let mut lines: Vec<(usize, String)> = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .map(|l| {
            assert!(!l.contains('\t'), "tab in YAML: {l:?}");
            let indent = l.len() - l.trim_start().len();
            (indent, l.trim().to_string())
        })
        .collect();
    let mut i = 0;
    let value = yaml_block(&mut lines, &mut i, 0);
    assert_eq!(
        i,
        lines.len(),
        "YAML not understood from line {:?}",
        lines.get(i)
    );
    value
}

fn yaml_scalar(s: &str) -> serde_json::Value {
    if let Some(inner) = s.strip_prefix('"') {
        let inner = inner
            .strip_suffix('"')
            .unwrap_or_else(|| panic!("unclosed quote: {s}"));
        return serde_json::Value::String(inner.to_string());
    }
    assert!(
        !s.contains(" #") && !s.starts_with(['{', '[', '&', '*', '|', '>']),
        "outside the subset: {s}"
    );
    match s.parse::<i64>() {
        Ok(n) => serde_json::Value::from(n),
        Err(_) => serde_json::Value::String(s.to_string()),
    }
}

fn yaml_block(lines: &mut Vec<(usize, String)>, i: &mut usize, indent: usize) -> serde_json::Value {
    if lines[*i].1.starts_with("- ") {
        let mut list = Vec::new();
        while *i < lines.len() && lines[*i].0 == indent && lines[*i].1.starts_with("- ") {
            let rest = lines[*i].1[2..].trim().to_string();
            if rest.contains(": ") || rest.ends_with(':') {
                // `- key: value` opens a map whose keys sit two columns in.
                lines[*i] = (indent + 2, rest);
                list.push(yaml_block(lines, i, indent + 2));
            } else {
                list.push(yaml_scalar(&rest));
                *i += 1;
            }
        }
        return serde_json::Value::Array(list);
    }
    let mut map = serde_json::Map::new();
    while *i < lines.len() && lines[*i].0 == indent && !lines[*i].1.starts_with("- ") {
        let line = lines[*i].1.clone();
        let (key, rest) = match line.split_once(": ") {
            Some((k, v)) => (k.to_string(), v.trim().to_string()),
            None => (
                line.strip_suffix(':')
                    .unwrap_or_else(|| panic!("not key: value: {line}"))
                    .to_string(),
                String::new(),
            ),
        };
        *i += 1;
        let value = if rest.is_empty() {
            assert!(
                *i < lines.len() && lines[*i].0 > indent,
                "{key}: has no value"
            );
            let child = lines[*i].0;
            yaml_block(lines, i, child)
        } else {
            yaml_scalar(&rest)
        };
        assert!(
            map.insert(key.clone(), value).is_none(),
            "duplicate key {key}"
        );
    }
    assert!(
        *i >= lines.len() || lines[*i].0 < indent,
        "bad indentation at {:?}",
        lines[*i]
    );
    serde_json::Value::Object(map)
}

fn repo_file(rel: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel))
        .unwrap_or_else(|e| panic!("{rel}: {e}"))
}

fn keys_within(value: &serde_json::Value, allowed: &[&str], what: &str) {
    for key in value
        .as_object()
        .unwrap_or_else(|| panic!("{what} is not a map"))
        .keys()
    {
        assert!(
            allowed.contains(&key.as_str()),
            "{what}: unknown field {key}"
        );
    }
}

#[test]
fn the_kubernetes_indexed_job_is_well_formed() {
    let job = block_yaml(&repo_file("deploy/kubernetes/birdseye-batch-job.yaml"));
    keys_within(&job, &["apiVersion", "kind", "metadata", "spec"], "Job");
    assert_eq!(job["apiVersion"], "batch/v1");
    assert_eq!(job["kind"], "Job");
    assert!(job["metadata"]["name"]
        .as_str()
        .is_some_and(|n| !n.is_empty()));
    let spec = &job["spec"];
    keys_within(
        spec,
        &[
            "completionMode",
            "completions",
            "parallelism",
            "backoffLimit",
            "backoffLimitPerIndex",
            "maxFailedIndexes",
            "template",
            "ttlSecondsAfterFinished",
            "activeDeadlineSeconds",
            "podFailurePolicy",
        ],
        "Job spec",
    );
    assert_eq!(spec["completionMode"], "Indexed");
    let completions = spec["completions"]
        .as_i64()
        .expect("completions is a number");
    let parallelism = spec["parallelism"]
        .as_i64()
        .expect("parallelism is a number");
    assert!(completions >= 1 && (1..=completions).contains(&parallelism));
    let pod = &spec["template"]["spec"];
    keys_within(&spec["template"], &["metadata", "spec"], "pod template");
    keys_within(
        pod,
        &[
            "restartPolicy",
            "containers",
            "volumes",
            "nodeSelector",
            "tolerations",
        ],
        "pod spec",
    );
    // backoffLimitPerIndex needs restartPolicy Never.
    assert_eq!(pod["restartPolicy"], "Never");
    let containers = pod["containers"].as_array().expect("containers is a list");
    assert_eq!(containers.len(), 1);
    let c = &containers[0];
    keys_within(
        c,
        &[
            "name",
            "image",
            "command",
            "args",
            "env",
            "resources",
            "volumeMounts",
        ],
        "container",
    );
    assert!(
        c["image"].as_str().is_some_and(|i| i.contains(':')),
        "image with a tag"
    );
    let command: Vec<&str> = c["command"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().expect("command items are strings"))
        .collect();
    assert_eq!(&command[..2], ["birdseye", "batch"]);
    let flag = |name: &str| {
        let k = command
            .iter()
            .position(|a| *a == name)
            .unwrap_or_else(|| panic!("no {name}"));
        command[k + 1]
    };
    assert_eq!(flag("--shard"), "auto");
    assert_eq!(
        flag("--shard-count"),
        completions.to_string(),
        "--shard-count must equal completions"
    );
    // The flags parse: the same arguments through the real binary's parser (help exits 0 only
    // when every flag before it is known).
    let mut check = Command::new(BIN);
    check.args(&command[1..]).arg("--help");
    assert!(
        check.output().unwrap().status.success(),
        "{command:?} does not parse"
    );
    assert_eq!(
        c["resources"]["limits"]["nvidia.com/gpu"], "1",
        "one GPU per pod"
    );
    let mounts: Vec<&str> = c["volumeMounts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["name"].as_str().unwrap())
        .collect();
    let volumes: Vec<&str> = pod["volumes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["name"].as_str().unwrap())
        .collect();
    for m in &mounts {
        assert!(volumes.contains(m), "volumeMount {m} has no volume");
    }
    let data = c["volumeMounts"][0]["mountPath"].as_str().unwrap();
    assert!(
        flag("--manifest").starts_with(data) && flag("--out").starts_with(data),
        "manifest and out on the shared volume"
    );
}

#[test]
fn the_yaml_checker_catches_a_broken_job() {
    // The check above can fail: a wrong completion mode and an unknown field are caught.
    let text = repo_file("deploy/kubernetes/birdseye-batch-job.yaml");
    let job = block_yaml(&text.replace("completionMode: Indexed", "completionMode: NonIndexed"));
    assert_ne!(job["spec"]["completionMode"], "Indexed");
    let typo = block_yaml(&text.replace("  parallelism:", "  paralelism:"));
    let r = std::panic::catch_unwind(|| {
        keys_within(
            &typo["spec"],
            &[
                "completionMode",
                "completions",
                "parallelism",
                "backoffLimitPerIndex",
                "maxFailedIndexes",
                "template",
            ],
            "Job spec",
        )
    });
    assert!(r.is_err());
    assert!(
        std::panic::catch_unwind(|| block_yaml("a:\n  b: 1\n c: 2\n")).is_err(),
        "bad indentation accepted"
    );
}

#[test]
fn the_dockerfile_builds_with_the_readme_commands() {
    let readme = repo_file("README.md");
    let section = readme
        .split("## Fleet batches")
        .nth(1)
        .expect("README has a Fleet batches section");
    let block = section
        .split("```sh\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .expect("a sh block");
    let readme_commands: Vec<&str> = block
        .lines()
        .map(|l| l.split(" #").next().unwrap().trim())
        .filter(|l| !l.is_empty())
        .take(2)
        .collect();
    let dockerfile = repo_file("Dockerfile");
    let build: Vec<&str> = dockerfile
        .lines()
        .skip_while(|l| !l.starts_with("FROM"))
        .take_while(|l| !l.is_empty())
        .filter_map(|l| l.strip_prefix("RUN "))
        .collect();
    assert_eq!(
        build, readme_commands,
        "the Dockerfile's build steps are the README's two commands"
    );
    // The deploy script runs the same batch command.
    let sbatch = repo_file("deploy/slurm/birdseye-batch.sbatch");
    assert!(sbatch.contains("#SBATCH --array=0-"));
    assert!(sbatch.contains("##SBATCH --gres=gpu:1"));
    assert!(sbatch.contains(
        "batch --manifest \"$MANIFEST\" --out \"$OUT\" --shard auto --shard-count \"$SHARDS\""
    ));
}

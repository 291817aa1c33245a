//! A shard's drives, each written so that nothing is lost and nothing is done twice.
//!
//! For each drive of the shard, in manifest order:
//! 1. `OUT/<id>/complete.json` exists and names this birdseye version, this options hash and
//!    this inputs hash: the drive is done, it is skipped.
//! 2. Otherwise any `OUT/.<id>.*` left by a killed task is removed, and the drive runs from
//!    scratch into `OUT/.<id>.partial-<pid>/`.
//! 3. The drive's marker is written into that folder (flushed to disk with every file there):
//!    `complete.json` when the drive ran, `failed.json` with the reason when it did not.
//! 4. An old `OUT/<id>/` (failed, or from other options) is first renamed aside, then the
//!    partial folder is renamed to `OUT/<id>/` in one step.
//!
//! So `OUT/<id>/` exists only whole, and a task killed at any moment leaves at most a hidden
//! partial folder that the next run removes. A failed drive does not stop the shard, and the
//! next run of the shard tries it again (a failure is not a completion). The caller's `stop`
//! flag ends the shard before the next drive; a drive that fails while it is set was cut short
//! and is left unmarked (the CLI sets it on SIGTERM and SIGINT).
//!
//! The task's own record goes to `OUT/_tasks/shard-<K>-of-<N>.json`: drives run, skipped and
//! failed, frames and frames per second of this task.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use super::manifest::{DriveEntry, Entry, Manifest};
use super::shard::Shard;
use super::stable_hash;
use crate::error::{Error, Result};

/// Marker of a drive whose outputs are whole.
pub const COMPLETE_MARKER: &str = "complete.json";
/// Marker of a drive that failed, with the reason.
pub const FAILED_MARKER: &str = "failed.json";
/// The per-drive summary the runner writes (read back for frame counts).
pub const SUMMARY_FILE: &str = "summary.json";
/// Folder of the per-task records.
pub const TASKS_DIR: &str = "_tasks";
/// Environment variable for the kill tests: `POINT:ID:MILLISECONDS` pauses the task at `POINT`
/// of drive `ID` (`drive-start`: partial folder made, no frame read; `frame-N`: N records
/// written ([`super::PipelineRunner`]); `marker`: the drive's files written, summary included,
/// no marker yet; `rename`: marker written, not yet renamed into place) so a test can kill it
/// there; the stop flag ends the pause. Never set in production; unset it costs nothing.
pub const PAUSE_VARIABLE: &str = "BIRDSEYE_BATCH_PAUSE";

/// Runs one drive, writing its outputs (results.jsonl, summary.json, overlays/) into the folder
/// it is given. `Err` marks the drive failed with the error as the reason.
pub trait DriveRunner {
    fn run_drive(&mut self, drive: &DriveEntry, dir: &Path) -> Result<()>;
}

impl<F: FnMut(&DriveEntry, &Path) -> Result<()>> DriveRunner for F {
    fn run_drive(&mut self, drive: &DriveEntry, dir: &Path) -> Result<()> {
        self(drive, dir)
    }
}

#[derive(Clone, Debug)]
pub struct ShardConfig {
    pub out: PathBuf,
    pub shard: Shard,
    /// The per-drive options, as one canonical text (the same options give the same text):
    /// hashed into the marker, so other options redo the drive.
    pub options: String,
}

/// What the marker of a drive says.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Marker {
    pub id: String,
    /// `done` or `failed`.
    pub status: String,
    pub birdseye_version: String,
    /// [`stable_hash`] of the options text, hex.
    pub options_hash: String,
    /// [`stable_hash`] of the drive's paths ([`DriveEntry::paths_text`]), hex.
    pub inputs_hash: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

impl Marker {
    fn new(drive: &DriveEntry, options: &str, failure: Option<String>) -> Self {
        Self {
            id: drive.id.clone(),
            status: if failure.is_some() { "failed" } else { "done" }.into(),
            birdseye_version: env!("CARGO_PKG_VERSION").into(),
            options_hash: format!("{:016x}", stable_hash(options.as_bytes())),
            inputs_hash: format!("{:016x}", stable_hash(drive.paths_text().as_bytes())),
            reason: failure,
        }
    }
}

/// How one drive of the shard ended in this task.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "status")]
pub enum DriveOutcome {
    /// Ran and completed here.
    Done {
        id: String,
        frames_ok: u64,
    },
    /// Already complete with the same version, options and inputs.
    Skipped {
        id: String,
    },
    Failed {
        id: String,
        reason: String,
    },
    /// A manifest line that cannot be run (not JSON, missing file, duplicate id).
    BadLine {
        line: usize,
        reason: String,
    },
}

/// The task's record, `OUT/_tasks/shard-<K>-of-<N>.json`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ShardReport {
    pub shard: Shard,
    pub birdseye_version: String,
    pub drives: Vec<DriveOutcome>,
    pub done: u64,
    pub skipped: u64,
    pub failed: u64,
    /// Frames processed by this task (drives run here, not the skipped ones).
    pub frames_ok: u64,
    pub seconds: f64,
    pub frames_per_second: f64,
    /// Stopped by the caller's `stop` flag before the shard's end.
    pub interrupted: bool,
}

impl ShardReport {
    /// Whether every drive of the shard is complete.
    pub fn all_complete(&self) -> bool {
        self.failed == 0 && !self.interrupted
    }
}

pub fn marker_matches(dir: &Path, expected: &Marker) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join(COMPLETE_MARKER)) else {
        return false;
    };
    serde_json::from_str::<Marker>(&text).is_ok_and(|m| &m == expected)
}

/// Runs the shard's drives of `manifest` with `runner`; `stop` (set by the caller's signal
/// handler) ends the shard after the drive in flight. Bad manifest lines of the shard count as
/// failed drives. Errors only when `OUT` itself cannot be written.
pub fn run_shard(
    manifest: &Manifest,
    config: &ShardConfig,
    stop: &AtomicBool,
    runner: &mut dyn DriveRunner,
) -> Result<ShardReport> {
    let out = &config.out;
    std::fs::create_dir_all(out).map_err(|e| Error::write(out, e))?;
    let started = Instant::now();
    let mut drives = Vec::new();
    let (mut done, mut skipped, mut failed, mut frames_ok) = (0u64, 0u64, 0u64, 0u64);
    let mut interrupted = false;
    for entry in &manifest.entries {
        if !config.shard.owns(entry.position()) {
            continue;
        }
        if stop.load(Ordering::SeqCst) {
            interrupted = true;
            break;
        }
        let drive = match entry {
            Entry::Bad(bad) => {
                eprintln!("{}", bad.error);
                failed += 1;
                drives.push(DriveOutcome::BadLine {
                    line: bad.line,
                    reason: bad.error.to_string(),
                });
                continue;
            }
            Entry::Drive(d) => d,
        };
        let final_dir = out.join(&drive.id);
        let expected = Marker::new(drive, &config.options, None);
        if marker_matches(&final_dir, &expected) {
            eprintln!("drive {}: complete, skipped", drive.id);
            skipped += 1;
            drives.push(DriveOutcome::Skipped {
                id: drive.id.clone(),
            });
            continue;
        }
        remove_leftovers(out, &drive.id)?;
        let partial = out.join(format!(".{}.partial-{}", drive.id, std::process::id()));
        std::fs::create_dir_all(&partial).map_err(|e| Error::write(&partial, e))?;
        pause_at("drive-start", &drive.id, stop);
        eprintln!("drive {}: running (manifest line {})", drive.id, drive.line);
        let result = runner.run_drive(drive, &partial);
        if result.is_err() && stop.load(Ordering::SeqCst) {
            // Cut short by the signal, not a failure of the drive: no marker, redone next time.
            let _ = std::fs::remove_dir_all(&partial);
            interrupted = true;
            break;
        }
        pause_at("marker", &drive.id, stop);
        let marker = match &result {
            Ok(()) => expected,
            Err(e) => Marker::new(
                drive,
                &config.options,
                Some(failure_reason(e, &partial.join(SUMMARY_FILE))),
            ),
        };
        let marker_name = if result.is_ok() {
            COMPLETE_MARKER
        } else {
            FAILED_MARKER
        };
        crate::json::write_json(&partial.join(marker_name), &marker)?;
        sync_tree(&partial)?;
        pause_at("rename", &drive.id, stop);
        if final_dir.exists() {
            let aside = out.join(format!(".{}.old-{}", drive.id, std::process::id()));
            std::fs::rename(&final_dir, &aside).map_err(|e| Error::write(&final_dir, e))?;
            std::fs::remove_dir_all(&aside).map_err(|e| Error::write(&aside, e))?;
        }
        std::fs::rename(&partial, &final_dir).map_err(|e| Error::write(&final_dir, e))?;
        sync_dir(out)?;
        match result {
            Ok(()) => {
                let frames = summary_frames(&final_dir.join(SUMMARY_FILE));
                frames_ok += frames;
                done += 1;
                eprintln!("drive {}: complete ({frames} frames)", drive.id);
                drives.push(DriveOutcome::Done {
                    id: drive.id.clone(),
                    frames_ok: frames,
                });
            }
            Err(_) => {
                let reason = marker.reason.unwrap_or_default();
                eprintln!("drive {}: FAILED: {reason}", drive.id);
                failed += 1;
                drives.push(DriveOutcome::Failed {
                    id: drive.id.clone(),
                    reason,
                });
            }
        }
    }
    let seconds = started.elapsed().as_secs_f64();
    let report = ShardReport {
        shard: config.shard,
        birdseye_version: env!("CARGO_PKG_VERSION").into(),
        drives,
        done,
        skipped,
        failed,
        frames_ok,
        seconds,
        frames_per_second: if seconds > 0.0 {
            frames_ok as f64 / seconds
        } else {
            0.0
        },
        interrupted,
    };
    let tasks = out.join(TASKS_DIR);
    std::fs::create_dir_all(&tasks).map_err(|e| Error::write(&tasks, e))?;
    crate::json::write_json(
        &tasks.join(format!(
            "shard-{}-of-{}.json",
            config.shard.index, config.shard.count
        )),
        &report,
    )?;
    Ok(report)
}

/// The error and its causes in one line.
fn error_chain(error: &Error) -> String {
    let mut text = error.to_string();
    let mut source = std::error::Error::source(error);
    while let Some(s) = source {
        let s_text = s.to_string();
        if !text.contains(&s_text) {
            text.push_str(": ");
            text.push_str(&s_text);
        }
        source = s.source();
    }
    text
}

/// The drive's error, and the first frame failure its summary records (a drive that failed
/// because no frame could be read says why the first one could not).
fn failure_reason(error: &Error, summary: &Path) -> String {
    let mut reason = error_chain(error);
    let first = std::fs::read_to_string(summary)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| {
            let f = v.get("failures")?.get(0)?;
            Some(format!(
                "frame {} ({}): {}",
                f.get("index")?.as_u64()?,
                f.get("name")?.as_str()?,
                f.get("reason")?.as_str()?
            ))
        });
    if let Some(first) = first {
        reason.push_str("; first failure: ");
        reason.push_str(&first);
    }
    reason
}

/// `frames_ok` of a summary.json, 0 when it cannot be read.
pub fn summary_frames(path: &Path) -> u64 {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v.get("frames_ok").and_then(|f| f.as_u64()))
        .unwrap_or(0)
}

/// Removes `OUT/.<id>.*` (partial and set-aside folders of a killed task).
fn remove_leftovers(out: &Path, id: &str) -> Result<()> {
    let prefix = format!(".{id}.");
    let entries = std::fs::read_dir(out).map_err(|e| Error::io(out, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(out, e))?;
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if name.starts_with(&prefix)
            && (name[prefix.len()..].starts_with("partial-")
                || name[prefix.len()..].starts_with("old-"))
        {
            let path = entry.path();
            eprintln!(
                "drive {id}: removing {} left by a stopped task",
                path.display()
            );
            std::fs::remove_dir_all(&path).map_err(|e| Error::write(&path, e))?;
        }
    }
    Ok(())
}

/// Flushes every file under `dir` and the folders themselves, so the rename that follows never
/// publishes a folder whose files a crash of the node could still lose.
fn sync_tree(dir: &Path) -> Result<()> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let path = entry.path();
        let kind = entry.file_type().map_err(|e| Error::io(&path, e))?;
        if kind.is_dir() {
            sync_tree(&path)?;
        } else if kind.is_file() {
            std::fs::File::open(&path)
                .and_then(|f| f.sync_all())
                .map_err(|e| Error::write(&path, e))?;
        }
    }
    sync_dir(dir)
}

fn sync_dir(dir: &Path) -> Result<()> {
    std::fs::File::open(dir)
        .and_then(|f| f.sync_all())
        .map_err(|e| Error::write(dir, e))
}

/// The kill tests' pause (see [`PAUSE_VARIABLE`]): sleeps while `stop` is not set.
pub(crate) fn pause_at(point: &str, id: &str, stop: &AtomicBool) {
    let Ok(spec) = std::env::var(PAUSE_VARIABLE) else {
        return;
    };
    let mut parts = spec.splitn(3, ':');
    if let (Some(at), Some(drive), Some(ms)) = (parts.next(), parts.next(), parts.next()) {
        if at == point && drive == id {
            if let Ok(ms) = ms.parse::<u64>() {
                eprintln!("drive {id}: paused at {point} for {ms} ms ({PAUSE_VARIABLE})");
                let until = Instant::now() + std::time::Duration::from_millis(ms);
                while Instant::now() < until && !stop.load(Ordering::SeqCst) {
                    std::thread::sleep(std::time::Duration::from_millis(5));
                }
            }
        }
    }
}

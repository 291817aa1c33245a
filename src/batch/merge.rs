//! The fleet summary: every manifest entry's state from `OUT/`, the per-drive summaries' frames,
//! failures and departure warnings, and each task's frames per second.
//!
//! A drive is `done` when `OUT/<id>/complete.json` matches the drive (its id and inputs; the
//! options are those of whoever ran it), `failed` when `OUT/<id>/failed.json` is there (or the
//! manifest line is bad), and `missing` otherwise: not run yet, or cut short. `incomplete` names
//! every drive that is not done, with its shard when the tasks' records agree on a shard count,
//! so a user knows what to resubmit. The output depends only on the files: drives in manifest
//! order, tasks by shard.

use std::path::Path;

use super::manifest::{Entry, Manifest};
use super::output::{Marker, COMPLETE_MARKER, FAILED_MARKER, SUMMARY_FILE, TASKS_DIR};
use super::stable_hash;
use crate::error::{Error, Result};

#[derive(Clone, Debug, serde::Serialize)]
pub struct FleetSummary {
    pub manifest: String,
    pub drives_total: u64,
    pub done: u64,
    pub failed: u64,
    pub missing: u64,
    pub frames_ok: u64,
    pub frames_failed: u64,
    pub departure_warning_frames: u64,
    pub drives: Vec<DriveState>,
    /// Every drive that failed, with the reason.
    pub failures: Vec<DriveFailure>,
    /// Every entry without complete output (failed or missing), in manifest order.
    pub incomplete: Vec<Incomplete>,
    /// The shards holding an incomplete drive, when the tasks agree on a shard count.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resubmit_shards: Option<Vec<u32>>,
    pub tasks: Vec<TaskStats>,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct DriveState {
    /// The id, or `line N` for a manifest line without a usable one.
    pub id: String,
    pub line: usize,
    /// `done`, `failed` or `missing`.
    pub status: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames_ok: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames_failed: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub departure_warning_frames: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct DriveFailure {
    pub id: String,
    pub line: usize,
    pub reason: String,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Incomplete {
    pub id: String,
    pub line: usize,
    pub status: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shard: Option<u32>,
}

#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct TaskStats {
    pub shard: String,
    pub done: u64,
    pub skipped: u64,
    pub failed: u64,
    pub frames_ok: u64,
    pub seconds: f64,
    pub frames_per_second: f64,
    pub interrupted: bool,
}

#[derive(serde::Deserialize)]
struct TaskFile {
    shard: TaskShard,
    done: u64,
    skipped: u64,
    failed: u64,
    frames_ok: u64,
    seconds: f64,
    frames_per_second: f64,
    interrupted: bool,
}

#[derive(serde::Deserialize)]
struct TaskShard {
    index: u32,
    count: u32,
}

/// Merges `out` against `manifest`. Errors only when `out` cannot be listed.
pub fn merge(out: &Path, manifest: &Manifest) -> Result<FleetSummary> {
    if !out.is_dir() {
        return Err(Error::file(out, "(folder)", "is not a batch output folder"));
    }
    let tasks = read_tasks(out)?;
    let counts: std::collections::BTreeSet<u32> = tasks.iter().map(|(_, c, _)| *c).collect();
    let shard_count = (counts.len() == 1)
        .then(|| counts.first().copied())
        .flatten();

    let mut summary = FleetSummary {
        manifest: manifest.path.display().to_string(),
        drives_total: manifest.entries.len() as u64,
        done: 0,
        failed: 0,
        missing: 0,
        frames_ok: 0,
        frames_failed: 0,
        departure_warning_frames: 0,
        drives: Vec::new(),
        failures: Vec::new(),
        incomplete: Vec::new(),
        resubmit_shards: None,
        tasks: tasks.into_iter().map(|(_, _, t)| t).collect(),
    };
    for entry in &manifest.entries {
        let state = match entry {
            Entry::Bad(bad) => DriveState {
                id: bad
                    .id
                    .clone()
                    .unwrap_or_else(|| format!("line {}", bad.line)),
                line: bad.line,
                status: "failed",
                frames_ok: None,
                frames_failed: None,
                departure_warning_frames: None,
                reason: Some(bad.error.to_string()),
            },
            Entry::Drive(drive) => {
                let dir = out.join(&drive.id);
                let inputs_hash = format!("{:016x}", stable_hash(drive.paths_text().as_bytes()));
                let marker = |name: &str| -> Option<Marker> {
                    let text = std::fs::read_to_string(dir.join(name)).ok()?;
                    serde_json::from_str::<Marker>(&text)
                        .ok()
                        .filter(|m| m.id == drive.id && m.inputs_hash == inputs_hash)
                };
                let mut state = DriveState {
                    id: drive.id.clone(),
                    line: drive.line,
                    status: "missing",
                    frames_ok: None,
                    frames_failed: None,
                    departure_warning_frames: None,
                    reason: None,
                };
                if marker(COMPLETE_MARKER).is_some() {
                    match read_summary(&dir.join(SUMMARY_FILE)) {
                        Ok(s) => {
                            state.status = "done";
                            state.frames_ok = Some(s.0);
                            state.frames_failed = Some(s.1);
                            state.departure_warning_frames = Some(s.2);
                        }
                        Err(e) => {
                            state.status = "failed";
                            state.reason = Some(e.to_string());
                        }
                    }
                } else if let Some(m) = marker(FAILED_MARKER) {
                    state.status = "failed";
                    if let Ok(s) = read_summary(&dir.join(SUMMARY_FILE)) {
                        state.frames_ok = Some(s.0);
                        state.frames_failed = Some(s.1);
                        state.departure_warning_frames = Some(s.2);
                    }
                    state.reason = Some(m.reason.unwrap_or_else(|| "failed".into()));
                }
                state
            }
        };
        match state.status {
            "done" => summary.done += 1,
            "failed" => summary.failed += 1,
            _ => summary.missing += 1,
        }
        summary.frames_ok += state.frames_ok.unwrap_or(0);
        summary.frames_failed += state.frames_failed.unwrap_or(0);
        summary.departure_warning_frames += state.departure_warning_frames.unwrap_or(0);
        if let (Some(reason), "failed") = (&state.reason, state.status) {
            summary.failures.push(DriveFailure {
                id: state.id.clone(),
                line: state.line,
                reason: reason.clone(),
            });
        }
        if state.status != "done" {
            summary.incomplete.push(Incomplete {
                id: state.id.clone(),
                line: state.line,
                status: state.status,
                shard: shard_count.map(|n| (entry.position() as u64 % n as u64) as u32),
            });
        }
        summary.drives.push(state);
    }
    if let Some(_n) = shard_count {
        let mut shards: Vec<u32> = summary.incomplete.iter().filter_map(|i| i.shard).collect();
        shards.sort_unstable();
        shards.dedup();
        summary.resubmit_shards = Some(shards);
    }
    Ok(summary)
}

/// frames_ok, frames_failed, departure_warning_frames of a drive's summary.
fn read_summary(path: &Path) -> Result<(u64, u64, u64)> {
    let value: serde_json::Value = crate::json::read_json(path)?;
    let field = |name: &str| -> Result<u64> {
        value
            .get(name)
            .and_then(|v| v.as_u64())
            .ok_or_else(|| Error::file(path, name, "missing or not a whole number"))
    };
    Ok((
        field("frames_ok")?,
        field("frames_failed")?,
        field("departure_warning_frames")?,
    ))
}

/// The tasks' records, sorted by shard count then index.
fn read_tasks(out: &Path) -> Result<Vec<(u32, u32, TaskStats)>> {
    let dir = out.join(TASKS_DIR);
    let mut tasks = Vec::new();
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Ok(tasks);
    };
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(&dir, e))?;
        let path = entry.path();
        if path.extension().is_none_or(|e| e != "json") {
            continue;
        }
        // A record that cannot be read is left out (a task killed while writing its record
        // leaves none: records are written atomically).
        let Ok(t) = crate::json::read_json::<TaskFile>(&path) else {
            eprintln!("warning: {} is not a task record, left out", path.display());
            continue;
        };
        tasks.push((
            t.shard.index,
            t.shard.count,
            TaskStats {
                shard: format!("{}/{}", t.shard.index, t.shard.count),
                done: t.done,
                skipped: t.skipped,
                failed: t.failed,
                frames_ok: t.frames_ok,
                seconds: t.seconds,
                frames_per_second: t.frames_per_second,
                interrupted: t.interrupted,
            },
        ));
    }
    tasks.sort_by_key(|(index, count, _)| (*count, *index));
    Ok(tasks)
}

//! A manifest drive through the library's per-drive job, [`crate::pipeline::drive::run_drive`]:
//! the batch's shared options with the drive's own files, its outputs in the folder
//! [`super::run_shard`] hands it, one backend for the whole shard.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use super::manifest::DriveEntry;
use super::output::{DriveRunner, SUMMARY_FILE};
use crate::calib::files::HomographyFile;
use crate::error::Result;
use crate::pipeline::drive::{run_drive, DriveEvent, DriveInput, DriveOptions};
use crate::pipeline::Backend;

/// Per-frame records of a drive, in its folder.
pub const RESULTS_FILE: &str = "results.jsonl";
/// Overlays of a drive, in its folder (with `overlays`).
pub const OVERLAYS_DIR: &str = "overlays";

/// The options of one drive: `shared` with the drive's input, camera, homography, IMU and
/// vehicles from the manifest, and its results, summary (and overlays) in `dir`.
pub fn drive_options(
    shared: &DriveOptions,
    drive: &DriveEntry,
    dir: &Path,
    overlays: bool,
) -> Result<DriveOptions> {
    Ok(DriveOptions {
        input: DriveInput::Files(drive.input.clone()),
        homography: match &drive.homography {
            Some(path) => Some(HomographyFile::load(path)?.h),
            None => None,
        },
        camera: drive.camera.clone(),
        imu: drive.imu.clone(),
        vehicles: drive.vehicles.clone(),
        timestamps: None,
        results: Some(dir.join(RESULTS_FILE)),
        summary: Some(dir.join(SUMMARY_FILE)),
        overlays: overlays.then(|| dir.join(OVERLAYS_DIR)),
        ..shared.clone()
    })
}

/// The text of the shared options that the markers hash: every option that changes a drive's
/// outputs (the per-drive files and output paths cleared; frames in flight and CPU threads left
/// out: they change the speed, not the results).
pub fn options_text(shared: &DriveOptions, overlays: bool) -> String {
    let options = DriveOptions {
        input: DriveInput::Files(Vec::new()),
        homography: None,
        camera: None,
        imu: None,
        vehicles: None,
        timestamps: None,
        results: None,
        summary: None,
        overlays: None,
        in_flight: 0,
        queues: 0,
        threads: 0,
        ..shared.clone()
    };
    format!("{options:?} overlays={overlays}")
}

/// Runs each drive with [`run_drive`] on one backend; a drive fails when it processed no frame,
/// was interrupted, or (strict) lost a frame ([`crate::pipeline::drive::DriveSummary::outcome`]).
pub struct PipelineRunner<'a> {
    pub shared: &'a DriveOptions,
    pub backend: &'a Backend,
    pub stop: &'a AtomicBool,
    pub overlays: bool,
    /// The drives' events (notes, failed frames, progress), with the drive.
    pub events: &'a mut dyn FnMut(&DriveEntry, DriveEvent),
}

impl std::fmt::Debug for PipelineRunner<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PipelineRunner")
            .field("shared", self.shared)
            .field("overlays", &self.overlays)
            .finish_non_exhaustive()
    }
}

impl DriveRunner for PipelineRunner<'_> {
    fn run_drive(&mut self, drive: &DriveEntry, dir: &Path) -> Result<()> {
        let options = drive_options(self.shared, drive, dir, self.overlays)?;
        let events = &mut *self.events;
        let stop = self.stop;
        let summary = run_drive(&options, self.backend, stop, &mut |e| {
            if let DriveEvent::FrameDone { frames_ok, .. } = e {
                super::output::pause_at(&format!("frame-{frames_ok}"), &drive.id, stop);
            }
            events(drive, e)
        })?;
        summary.outcome(options.strict)
    }
}

//! `birdseye run`: the main job. Turns the flags into `pipeline::drive::DriveOptions` and runs
//! `pipeline::drive::run_drive` (frames through the pipeline and the lane job, one JSON line
//! per frame, overlays, a summary); SIGINT/SIGTERM raise its stop flag.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use birdseye::pipeline::drive::{run_drive, DriveEvent, DriveInput, DriveOptions};
use birdseye::Result;

use super::common::{BackendArg, HomographyArg};
use super::drive_flags::DriveFlags;

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Images, folders of images, or videos (decoded with ffmpeg), in order. Without it: the
    /// built-in drive (a rendered 3 s highway drive with a curve, a drift over a line, a
    /// vehicle ahead and its IMU), scored against its truth.
    #[arg(long, num_args = 1..)]
    pub input: Vec<PathBuf>,
    /// Source pixel to bird's-eye pixel.
    #[command(flatten)]
    pub homography: HomographyArg,
    /// camera.json or .yml: undistort in the same pass; with a pose (calibrate vanishing) the
    /// bird's-eye view is metric and the IMU and vehicle distances can be used.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    #[command(flatten)]
    pub drive: DriveFlags,
    /// IMU CSV (`t,roll,pitch,yaw` degrees or `t,qw,qx,qy,qz`, with a header): the bird's-eye
    /// homography follows the attitude at each frame's time.
    #[arg(long)]
    pub imu: Option<PathBuf>,
    /// Frame times, one per line (seconds), instead of the video's or --fps.
    #[arg(long)]
    pub timestamps: Option<PathBuf>,
    /// Vehicles ahead, JSON Lines: {"frame": N, "boxes": [[x, y, w, h], ...]}.
    #[arg(long)]
    pub vehicles: Option<PathBuf>,
    /// Overlays as PNG per frame: the lane area on the camera frame, and the colour bird's-eye
    /// view with windows and fits.
    #[arg(long, alias = "out")]
    pub overlays: Option<PathBuf>,
    /// The overlays as one MP4 (camera frame with lanes and measures, bird's-eye view beside
    /// it), encoded by ffmpeg.
    #[arg(long)]
    pub video_out: Option<PathBuf>,
    /// Ignore the IMU (the built-in drive's, or --imu's): the calibrated pose on every frame.
    #[arg(long)]
    pub no_imu: bool,
    /// CPU backend: frames processed at once on N threads (0: one per core); the results are
    /// the same whatever N.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// The run summary (frames, failures, warnings, frames per second) as JSON.
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// One JSON line per frame.
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// Frames on the GPU at once, on each device queue (1 to 64).
    #[arg(long, default_value_t = 3, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=64))]
    pub in_flight: usize,
    /// GPU device queues (1 to 8): each a device of its own on the adapter, the frames going
    /// to them in turn, so that one frame's kernels can run beside another's (a queue runs
    /// its frames one after another). The results are the same bytes whatever the count.
    #[arg(long, default_value_t = 1, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=birdseye::pipeline::gpu_queues::MAX_QUEUES as u64))]
    pub queues: usize,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Per-frame stage times in each record of --results (`timings_ms`: source, pipeline,
    /// lanes); without it the same input gives the same results file byte for byte.
    #[arg(long)]
    pub timings: bool,
    #[command(flatten)]
    pub backend: BackendArg,
}

impl RunArgs {
    /// The flags as the library's drive options.
    pub fn drive_options(&self) -> Result<DriveOptions> {
        Ok(DriveOptions {
            input: if self.input.is_empty() {
                DriveInput::Builtin
            } else {
                DriveInput::Files(self.input.clone())
            },
            homography: self.homography.given()?,
            camera: self.camera.clone(),
            imu: self.imu.clone(),
            timestamps: self.timestamps.clone(),
            vehicles: self.vehicles.clone(),
            overlays: self.overlays.clone(),
            video_out: self.video_out.clone(),
            ignore_imu: self.no_imu,
            threads: self.threads,
            results: self.results.clone(),
            summary: self.summary.clone(),
            in_flight: self.in_flight,
            queues: self.queues,
            timings: self.timings,
            ..self.drive.options()
        })
    }
}

/// The stop flag that SIGINT and SIGTERM raise: the drive finishes the frames in flight,
/// writes its summary and exits non-zero.
pub fn stop_on_signal() -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    // A second handler cannot be installed (tests run `run` in one process): then Ctrl-C
    // keeps its default meaning.
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst));
    stop
}

/// Prints a drive's events: notes and failed frames on stderr, a progress line on a terminal.
pub struct DriveReporter {
    progress: Option<indicatif::ProgressBar>,
}

impl DriveReporter {
    pub fn new(quiet: bool) -> Self {
        Self {
            progress: (!quiet && std::io::IsTerminal::is_terminal(&std::io::stderr()))
                .then(indicatif::ProgressBar::new_spinner),
        }
    }

    pub fn event(&self, event: DriveEvent) {
        match event {
            DriveEvent::Note(text) => eprintln!("{text}"),
            DriveEvent::FrameFailed {
                index,
                name,
                reason,
            } => eprintln!("frame {index} ({name}): {reason}"),
            DriveEvent::FrameDone {
                frames_ok,
                elapsed_s,
            } => {
                if let Some(p) = &self.progress {
                    p.set_message(format!(
                        "{frames_ok} frames, {:.1} frames/s",
                        frames_ok as f64 / elapsed_s.max(1e-9)
                    ));
                    p.tick();
                }
            }
        }
    }

    pub fn finish(&self) {
        if let Some(p) = &self.progress {
            p.finish_and_clear();
        }
    }
}

pub fn run(args: RunArgs) -> Result<()> {
    let options = args.drive_options()?;
    options.validate()?;
    let backend = args.backend.backend()?;
    let stop = stop_on_signal();
    let reporter = DriveReporter::new(args.quiet);
    let summary = run_drive(&options, &backend, &stop, &mut |e| reporter.event(e));
    reporter.finish();
    let summary = summary?;
    if let Some(score) = &summary.builtin_score {
        println!(
            "built-in drive against its truth{}: lateral offset error max {:.3} m (mean {:.3}), departure distance error max {:.3} m, curvature radius error max {:.1} % on {} curved frames, warnings {:?} against true crossings {:?} ({} frames off): {}",
            if score.frames < score.frames_in_drive {
                format!(" on the {} frames run of {}", score.frames, score.frames_in_drive)
            } else {
                String::new()
            },
            score.max_offset_error_m,
            score.mean_offset_error_m,
            score.max_departure_error_m,
            100.0 * score.max_curvature_error,
            score.frames_curved,
            score.warnings,
            score.true_crossings,
            score.warning_errors,
            if score.pass { "within the bounds" } else { "OUT of the bounds" }
        );
    }
    println!(
        "processed {} frames in {:.2} s ({:.1} frames/s); {} failed; both lines on {}; departure warning on {}",
        summary.frames_ok,
        summary.seconds,
        summary.frames_per_second,
        summary.frames_failed,
        summary.frames_with_both_lines,
        summary.departure_warning_frames
    );
    for f in &summary.failures {
        println!("  failed frame {} ({}): {}", f.index, f.name, f.reason);
    }
    summary.outcome(args.drive.strict)
}

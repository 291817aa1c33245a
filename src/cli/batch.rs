//! `birdseye batch` (a shard of a manifest of drives, resumable) and `birdseye merge` (the
//! fleet summary). The protocol lives in `birdseye::batch`; this file parses flags.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use birdseye::batch::{self, DriveEntry, Manifest, PipelineRunner, Shard, ShardConfig};
use birdseye::pipeline::drive::{DriveEvent, DriveInput, DriveOptions};
use birdseye::{Error, Result};

use super::common::BackendArg;
use super::drive_flags::DriveFlags;

#[derive(clap::Args, Debug)]
pub struct BatchArgs {
    /// The drives, JSON Lines: {"id": ..., "input": [...], "camera": ..., "homography": ...,
    /// "imu": ..., "vehicles": ...}, paths relative to the manifest; only input is required.
    #[arg(long)]
    pub manifest: PathBuf,
    /// Output folder: one OUT/<id>/ per complete drive (results.jsonl, summary.json, marker).
    #[arg(long)]
    pub out: PathBuf,
    /// K/N: the drives at manifest positions i with i mod N = K. `auto`: from the array job's
    /// variables (Slurm, Kubernetes Indexed Job, AWS Batch). Default: every drive.
    #[arg(long)]
    pub shard: Option<String>,
    /// The number of shards, with --shard auto (needed on Kubernetes; with Slurm it makes the
    /// array index the shard number, so a subset of shards can be resubmitted).
    #[arg(long)]
    pub shard_count: Option<u32>,
    /// The options every drive of the batch runs with (those of `run`; the per-drive files
    /// come from the manifest). They are hashed into each drive's marker: other options redo
    /// the drive.
    #[command(flatten)]
    pub drive: DriveFlags,
    /// Overlays in OUT/<id>/overlays/.
    #[arg(long)]
    pub overlays: bool,
    /// Where the pixel stages run (not part of a drive's options: both give the same results).
    #[command(flatten)]
    pub backend: BackendArg,
    /// Frames on the GPU at once, on each device queue (1 to 64).
    #[arg(long, default_value_t = 3, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=64))]
    pub in_flight: usize,
    /// GPU device queues (1 to 8): each a device of its own on the adapter, the frames going
    /// to them in turn, so that one frame's kernels can run beside another's (a queue runs
    /// its frames one after another). The results are the same bytes whatever the count.
    #[arg(long, default_value_t = 1, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=birdseye::pipeline::gpu_queues::MAX_QUEUES as u64))]
    pub queues: usize,
}

#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// The batch's output folder.
    pub out: PathBuf,
    /// The manifest the batch ran.
    #[arg(long)]
    pub manifest: PathBuf,
    /// The fleet summary, JSON.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Exit non-zero unless every drive is done.
    #[arg(long)]
    pub strict: bool,
}

fn shard(args: &BatchArgs) -> Result<Shard> {
    match args.shard.as_deref() {
        None => {
            if args.shard_count.is_some() {
                return Err(Error::param("--shard-count", "goes with --shard auto"));
            }
            Ok(Shard::WHOLE)
        }
        Some("auto") => {
            let (shard, origin) =
                Shard::from_scheduler(|name| std::env::var(name).ok(), args.shard_count)?;
            eprintln!("shard {shard} from {origin}");
            Ok(shard)
        }
        Some(text) => {
            if args.shard_count.is_some() {
                return Err(Error::param("--shard-count", "goes with --shard auto"));
            }
            Shard::parse(text)
        }
    }
}

pub fn batch(args: BatchArgs) -> Result<()> {
    let shard = shard(&args)?;
    let manifest = Manifest::load(&args.manifest)?;
    let shared = DriveOptions {
        in_flight: args.in_flight,
        queues: args.queues,
        ..args.drive.options()
    };
    // The shared options' bounds before any drive runs (each drive's input is the manifest's).
    DriveOptions {
        input: DriveInput::Files(vec![args.manifest.clone()]),
        ..shared.clone()
    }
    .validate()?;
    let backend = args.backend.backend()?;
    eprintln!("backend: {}", backend.describe());
    // SIGTERM (scancel, Kubernetes, a Slurm time limit) and Ctrl-C: the drive in flight stops
    // after its frame and is left unmarked (redone by the next run), the shard stops.
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst)).map_err(|e| {
            Error::param("batch", format!("cannot install the signal handler: {e}"))
        })?;
    }
    let config = ShardConfig {
        out: args.out.clone(),
        shard,
        options: batch::drive::options_text(&shared, args.overlays),
    };
    let mut events = |drive: &DriveEntry, event: DriveEvent| match event {
        DriveEvent::Note(text) => eprintln!("drive {}: {text}", drive.id),
        DriveEvent::FrameFailed {
            index,
            name,
            reason,
        } => eprintln!("drive {}: frame {index} ({name}): {reason}", drive.id),
        DriveEvent::FrameDone { .. } => {}
    };
    let mut runner = PipelineRunner {
        shared: &shared,
        backend: &backend,
        stop: &stop,
        overlays: args.overlays,
        events: &mut events,
    };
    let report = batch::run_shard(&manifest, &config, &stop, &mut runner)?;
    println!(
        "shard {shard}: {} done, {} skipped (complete), {} failed; {} frames in {:.1} s ({:.2} frames/s)",
        report.done, report.skipped, report.failed, report.frames_ok, report.seconds, report.frames_per_second
    );
    if report.interrupted {
        return Err(Error::param(
            "batch",
            "interrupted: rerun the same shard to finish it",
        ));
    }
    if report.failed > 0 {
        return Err(Error::param(
            "batch",
            format!(
                "{} drives of shard {shard} failed (see OUT/<id>/failed.json)",
                report.failed
            ),
        ));
    }
    Ok(())
}

pub fn merge(args: MergeArgs) -> Result<()> {
    let manifest = Manifest::load(&args.manifest)?;
    let summary = batch::merge(&args.out, &manifest)?;
    birdseye::json::write_json(&args.output, &summary)?;
    println!(
        "{} drives: {} done, {} failed, {} missing; {} frames ({} failed), departure warnings on {}",
        summary.drives_total,
        summary.done,
        summary.failed,
        summary.missing,
        summary.frames_ok,
        summary.frames_failed,
        summary.departure_warning_frames
    );
    for i in &summary.incomplete {
        println!("  {} {} (manifest line {})", i.status, i.id, i.line);
    }
    if let Some(shards) = &summary.resubmit_shards {
        if !shards.is_empty() {
            let list: Vec<String> = shards.iter().map(|s| s.to_string()).collect();
            println!("  resubmit shards: --array={}", list.join(","));
        }
    }
    if args.strict && summary.done != summary.drives_total {
        return Err(Error::param(
            "--strict",
            format!(
                "{} of {} drives have no complete output",
                summary.drives_total - summary.done,
                summary.drives_total
            ),
        ));
    }
    Ok(())
}

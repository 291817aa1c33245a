//! `birdseye bench`: parses the flags, runs `birdseye::bench` on the chosen backends and prints
//! its table (OpenCV's medians beside ours when a timings file is given or found).

use std::path::PathBuf;

use birdseye::bench::{self, BenchConfig, BenchReport, PipelineRow, Stage, Timing};
use birdseye::camera::CameraFile;
use birdseye::frame::Rgba8;
use birdseye::pipeline::{Backend, BackendChoice};
use birdseye::scene::builtin;
use birdseye::stages::bands::Threads;
use birdseye::{Error, Result};

use super::common::{parse_size, HomographyArg};

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BenchBackend {
    Cpu,
    Gpu,
}

/// `--threads`: the CPU rows on one thread, or in row bands on every core.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BenchThreads {
    #[value(name = "1")]
    One,
    All,
}

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Frame to time on (default: the built-in frame).
    #[arg(long)]
    pub input: Option<PathBuf>,
    /// camera.json for the fused undistortion (default: the built-in lens).
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Bird's-eye homography to time (default: the built-in camera's road rectangle).
    #[command(flatten)]
    pub homography: HomographyArg,
    /// Repetitions per measurement (the median is reported; at most 10000).
    #[arg(long, default_value_t = 30, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=bench::MAX_RUNS as u64))]
    pub runs: usize,
    /// Milliseconds each measurement repeats its work untimed before its timed runs, so that
    /// an idle machine has brought up its cores and clocks (0 to 10000).
    #[arg(long, value_name = "MS", default_value_t = bench::DEFAULT_WARM_UP_MS, value_parser = clap::builder::RangedU64ValueParser::<u64>::new().range(0..=bench::MAX_WARM_UP_MS))]
    pub warm_up: u64,
    /// Frames in flight for the whole-pipeline rows, comma-separated (each 1 to 64, at most 8
    /// entries).
    #[arg(long, value_delimiter = ',', default_value = "1,3,8", value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=64))]
    pub in_flight: Vec<usize>,
    /// Device queues for the GPU's whole-pipeline rows, comma-separated (each 1 to 8, at most
    /// 8 entries): each queue is a device of its own on the adapter, and frames go to the
    /// queues in turn, `--in-flight` on each; one queue runs its frames one after another.
    #[arg(long, value_delimiter = ',', default_value = "1,2", value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=birdseye::pipeline::gpu_queues::MAX_QUEUES as u64))]
    pub queues: Vec<usize>,
    /// CPU threads for the stage rows, comma-separated: 1 (the calling thread), all (row
    /// bands on every core).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "1")]
    pub threads: Vec<BenchThreads>,
    /// Backends to time, comma-separated (the GPU one needs an adapter; a software one counts).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "cpu,gpu")]
    pub backend: Vec<BenchBackend>,
    /// GPU adapter to use: `gpu`, `cpu` (a software one such as lavapipe) or part of its name.
    #[arg(long, env = "BIRDSEYE_ADAPTER")]
    pub adapter: Option<String>,
    /// OpenCV's timings.json to show beside ours (default: ../shared/data/opencv_ref's, when
    /// it exists; one named here must exist).
    #[arg(long)]
    pub opencv_timings: Option<PathBuf>,
    /// Write the report as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write a PNG bar chart of the per-stage medians, one bar per backend and thread count.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Frame size WxH to time at: the frame resized, the lens and the homography carried over
    /// (default: the frame's own size; each side at most 16384).
    #[arg(long, value_parser = parse_size)]
    pub size: Option<[u32; 2]>,
    /// Frames per whole-pipeline row (default: --runs, and at least three per frame in flight).
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=bench::MAX_RUNS as u64))]
    pub frames: Option<usize>,
    /// Rows to time, comma-separated: gray, blur, warp-gray, warp-rgba, undistort,
    /// undistort-map, canny, hough, hough-segments, chain, frame (the whole-pipeline rows).
    #[arg(long, value_delimiter = ',', value_parser = parse_stage)]
    pub stages: Option<Vec<Stage>>,
}

fn parse_stage(s: &str) -> std::result::Result<Stage, String> {
    Stage::parse(s).map_err(|e| match e {
        Error::InvalidParameter { reason, .. } => reason,
        other => other.to_string(),
    })
}

/// OpenCV's operations by our stage names: the first alternative the timings file has, its
/// operations' medians summed. The first alternative is the like-for-like one (the same
/// channels, the same source); older timings files lack it.
const OPENCV_KEYS: &[(&str, &[&[&str]])] = &[
    ("gray", &[&["cvtColor_BGR2GRAY"]]),
    ("blur 5x5", &[&["GaussianBlur_5x5_sigma0_gray"]]),
    ("warp gray", &[&["warpPerspective_gray_bilinear_1280x720"]]),
    (
        "warp rgba",
        &[
            &["warpPerspective_bgra_bilinear_1280x720"],
            &["warpPerspective_bgr_bilinear_1280x720"],
        ],
    ),
    (
        "undistort + warp gray",
        &[
            &[
                "undistort_remap_gray_16SC2_bilinear",
                "warpPerspective_gray_bilinear_1280x720",
            ],
            &[
                "undistort_remap_bgr_16SC2_bilinear",
                "warpPerspective_gray_bilinear_1280x720",
            ],
        ],
    ),
    (
        bench::MAPPED,
        &[
            &[
                "undistort_remap_gray_16SC2_bilinear",
                "warpPerspective_gray_bilinear_1280x720",
            ],
            &[
                "undistort_remap_bgr_16SC2_bilinear",
                "warpPerspective_gray_bilinear_1280x720",
            ],
        ],
    ),
    ("canny 50/150", &[&["Canny_50_150_gray"]]),
    ("hough lines", &[&["HoughLines_rho1_theta1deg_thr100"]]),
    (
        "hough segments",
        &[&["HoughLinesP_rho1_theta1deg_thr50_min50_gap10"]],
    ),
    (
        bench::CHAIN,
        &[&["chain_gray_undistort_warp_blur_canny_hough"]],
    ),
    (WHOLE_FRAME, &[&["full_chain_with_undistort_remap"]]),
];

/// OpenCV's nearest counterpart of the whole frame: remap (undistort) of the colour frame,
/// cvtColor, warpPerspective, GaussianBlur, Canny, HoughLines, HoughLinesP.
const WHOLE_FRAME: &str = "whole frame";

fn opencv_ms(timings: &serde_json::Value, stage: &str) -> Option<f64> {
    opencv_ms_threads(timings, stage, "threads_1")
}

/// OpenCV's median for our stage under the first `results` entry whose name starts with
/// `threads` (`threads_1`; `threads_default` for `threads_default_<cores>`).
fn opencv_ms_threads(timings: &serde_json::Value, stage: &str, threads: &str) -> Option<f64> {
    let alternatives = OPENCV_KEYS.iter().find(|(s, _)| *s == stage)?.1;
    let results = timings["results"].as_object()?;
    let (_, run) = results.iter().find(|(name, _)| name.starts_with(threads))?;
    alternatives
        .iter()
        .find_map(|keys| keys.iter().map(|k| run[k]["median_ms"].as_f64()).sum())
}

pub fn bench(args: BenchArgs) -> Result<()> {
    // clap's num_args counts occurrences, not the values split at commas.
    if args.in_flight.len() > 8 {
        return Err(Error::param(
            "--in-flight",
            format!("{} entries (at most 8)", args.in_flight.len()),
        ));
    }
    if args.queues.len() > 8 {
        return Err(Error::param(
            "--queues",
            format!("{} entries (at most 8)", args.queues.len()),
        ));
    }
    let frame = match &args.input {
        Some(p) => Rgba8::load(p)?,
        None => builtin::frame()?,
    };
    let lens = match &args.camera {
        Some(p) => CameraFile::load(p)?.checked_lens(p)?,
        None => builtin::lens()?,
    };
    let timings: serde_json::Value = match &args.opencv_timings {
        Some(path) => birdseye::json::read_json(path)?,
        None => {
            let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../shared/data/opencv_ref/timings.json");
            if path.exists() {
                birdseye::json::read_json(&path)?
            } else {
                serde_json::Value::Null
            }
        }
    };
    let homography = match args.homography.given()? {
        Some(h) => h,
        None => builtin::bev_homography(frame.width, frame.height)?,
    };
    let config = BenchConfig {
        frame,
        lens,
        homography,
        runs: args.runs,
        warm_up: std::time::Duration::from_millis(args.warm_up),
        in_flight: args.in_flight.clone(),
        queues: args.queues.clone(),
        threads: args
            .threads
            .iter()
            .map(|t| match t {
                BenchThreads::One => Threads::One,
                BenchThreads::All => Threads::Pool,
            })
            .collect(),
        stages: args.stages.clone().unwrap_or_else(|| Stage::ALL.to_vec()),
        frames: args.frames,
    };
    let config = match args.size {
        Some([w, h]) => config.at_size(w, h)?,
        None => config,
    };
    config.check()?;
    let mut backends = Vec::new();
    for b in &args.backend {
        let choice = match b {
            BenchBackend::Cpu => BackendChoice::Cpu,
            BenchBackend::Gpu => BackendChoice::Gpu,
        };
        let backend = Backend::choose(choice, args.adapter.as_deref())?.0;
        if !backends
            .iter()
            .any(|x: &Backend| x.describe() == backend.describe())
        {
            backends.push(backend);
        }
    }
    if backends.is_empty() {
        return Err(Error::param("backend", "name at least one of cpu, gpu"));
    }
    let report = bench::run(&config, &backends)?;
    print_report(&report, &timings);
    if let Some(path) = &args.json {
        birdseye::json::write_json(path, &with_opencv(&report, &timings)?)?;
    }
    if let Some(path) = &args.plot {
        bench::plot(&report, path)?;
    }
    Ok(())
}

/// The report as JSON with OpenCV's median beside each row (`opencv_ms`, null where the
/// timings file has no counterpart): what the row is compared with, so a reader of the JSON
/// needs no copy of the pairing.
fn with_opencv(r: &BenchReport, timings: &serde_json::Value) -> Result<serde_json::Value> {
    let mut v = serde_json::to_value(r).map_err(|e| Error::param("bench report", e.to_string()))?;
    if let Some(rows) = v["stages"].as_array_mut() {
        for (row, s) in rows.iter_mut().zip(&r.stages) {
            let ms = if s.backend == "cpu" && s.threads > 1 {
                opencv_ms_threads(timings, &s.stage, "threads_default")
            } else {
                opencv_ms(timings, &s.stage)
            };
            row["opencv_ms"] = serde_json::json!(ms);
        }
    }
    if let Some(rows) = v["pipeline"].as_array_mut() {
        for (row, p) in rows.iter_mut().zip(&r.pipeline) {
            let ms = if p.backend.starts_with("cpu, frames across")
                || p.backend.starts_with("cpu, row bands")
            {
                opencv_ms_threads(timings, WHOLE_FRAME, "threads_default")
            } else if p.backend == "cpu" {
                opencv_ms(timings, WHOLE_FRAME)
            } else {
                None
            };
            row["opencv_ms"] = serde_json::json!(ms);
        }
    }
    Ok(v)
}

fn print_report(r: &BenchReport, timings: &serde_json::Value) {
    println!(
        "birdseye bench: {}x{}, median of {} runs after {} ms of warm-up each (p10-p90 in brackets); CPU: {}",
        r.width, r.height, r.runs, r.warm_up_ms, r.cpu
    );
    for b in &r.backends {
        println!("  backend {b}");
    }
    if r.software_gpu {
        println!("note: the GPU adapter is a software rasterizer (a CPU emulation, e.g. lavapipe): its times say nothing of a real GPU's speed");
        match (&r.software_gpu_threads, r.software_gpu_threads_set_by) {
            (Some(n), Some("birdseye")) => println!(
                "  its worker threads: LP_NUM_THREADS={n}, birdseye's default of two a core (Mesa's one a core often runs a lone dispatch on one core; set LP_NUM_THREADS to choose)"
            ),
            (Some(n), _) => println!("  its worker threads: LP_NUM_THREADS={n}, from the environment"),
            (None, _) => println!(
                "  its worker threads: Mesa's default, one a core (LP_NUM_THREADS sets them)"
            ),
        }
    }
    if r.backends.iter().any(|b| b.starts_with("gpu")) {
        if r.device_timestamps {
            println!("device ms: the kernel between two timestamp queries on the device (no submit or host wait)");
        } else {
            println!("device ms: - (the adapter has no TIMESTAMP_QUERY; kernel ms is submit + wait on the host)");
        }
        if r.subgroup_vote {
            println!("subgroup vote: on (kernels skip their rare paths where a whole SIMD group can; shaders/vote.wgsl)");
        } else {
            println!("subgroup vote: off (the device has no subgroups: kernels run their rare paths in every SIMD group)");
        }
        if r.shader_int64 {
            println!("64-bit integers: on (gray's flat kernel and the blur's inner tiles move two words a load and a store, Canny's edge map two words a store; shaders/*_int64.wgsl)");
        } else {
            println!("64-bit integers: off (the device has none: gray, the blur and Canny's edge map move one word a load and a store)");
        }
        if r.mapped_frame_upload {
            println!("frame upload: mapped (the whole-frame rows write each frame into the kernels' buffer: the device shares the host's memory)");
        } else {
            println!("frame upload: staged (the whole-frame rows write each frame through the queue's staging buffer, then a device copy)");
        }
    }
    let t = |t: &Option<Timing>| {
        t.map(|t| format!("{:.3}", t.median_ms))
            .unwrap_or_else(|| "-".into())
    };
    println!(
        "{:<24} {:<10} {:>22} {:>9} {:>9} {:>9} {:>9} {:>10} {:>13}  digest",
        "stage",
        "backend",
        "total ms",
        "up ms",
        "kernel ms",
        "device ms",
        "down ms",
        "opencv ms",
        "kB in -> out"
    );
    let kilobytes = |b: u64| {
        let kb = b as f64 / 1e3;
        if kb >= 10.0 {
            format!("{kb:.0}")
        } else {
            format!("{kb:.1}")
        }
    };
    for s in &r.stages {
        let backend = if s.backend == "cpu" {
            format!("cpu x{}", s.threads)
        } else {
            "gpu".to_string()
        };
        let opencv = if s.backend == "cpu" && s.threads > 1 {
            opencv_ms_threads(timings, &s.stage, "threads_default")
        } else {
            opencv_ms(timings, &s.stage)
        };
        println!(
            "{:<24} {:<10} {:>8.3} [{:>5.2}-{:>5.2}] {:>9} {:>9} {:>9} {:>9} {:>10} {:>13}  {}",
            s.stage,
            backend,
            s.total.median_ms,
            s.total.p10_ms,
            s.total.p90_ms,
            t(&s.upload),
            t(&s.kernel),
            t(&s.device),
            t(&s.download),
            opencv
                .map(|v| format!("{v:.3}"))
                .unwrap_or_else(|| "-".into()),
            format!(
                "{} -> {}",
                kilobytes(s.bytes.read),
                kilobytes(s.bytes.written)
            ),
            s.digest
        );
    }
    println!(
        "whole frame (gray, undistort + bird's-eye warp, blur 5x5, Canny, Hough, histogram, lane \
         features; lane fit and measures on the host), {} rounds of every row in turn, each row \
         its median round:",
        bench::WHOLE_FRAME_ROUNDS
    );
    for p in &r.pipeline {
        let rounds: Vec<String> = p
            .rounds_ms_per_frame
            .iter()
            .map(|ms| format!("{ms:.1}"))
            .collect();
        let spread = if p.queues > 1 {
            format!("{} queues, in flight {:>2} each", p.queues, p.in_flight)
        } else {
            format!("in flight {:>2}", p.in_flight)
        };
        println!(
            "  {:<40} {spread}: {:>8.3} ms/frame (rounds {}), {:>7.1} frames/s, waits/frame {}, uploaded {} B/frame, read back {} B/frame",
            p.backend,
            p.ms_per_frame,
            rounds.join("/"),
            p.frames_per_second,
            p.device_waits_per_frame
                .map(|w| format!("{w:.2}"))
                .unwrap_or_else(|| "-".into()),
            if p.backend.starts_with("cpu") {
                "-".to_string()
            } else {
                p.upload_bytes.to_string()
            },
            p.readback_bytes
                .map(|b| b.to_string())
                .unwrap_or_else(|| "-".into()),
        );
        if let Some(total) = p.device_ms_per_frame {
            let stages: Vec<String> = p
                .device_stages
                .iter()
                .map(|s| format!("{} {:.2}", s.stage, s.ms))
                .collect();
            if p.queues > 1 {
                println!(
                    "    on the device (timestamps, ms/frame, each frame on its own queue): {}; \
                     kernels {total:.2}, {} queues side by side: {:.2} ms of wall time a frame",
                    stages.join(", "),
                    p.queues,
                    p.ms_per_frame
                );
            } else {
                println!(
                    "    on the device (timestamps, ms/frame): {}; kernels {total:.2} of the {:.2} \
                     (the rest: upload, readback, waits, host)",
                    stages.join(", "),
                    p.ms_per_frame
                );
            }
        }
        if let (Some(cpu), Some(busy)) = (p.process_cpu_ms_per_frame, p.cores_busy) {
            let gpu = p.backend.starts_with("gpu");
            let why = match (gpu, r.software_gpu) {
                (true, true) => {
                    " (a software adapter: its kernels run on these cores, so frames in flight \
                     can only fill what they leave idle)"
                }
                (true, false) => {
                    " (the host's work: frames in flight overlap it with the device's)"
                }
                (false, _) => "",
            };
            println!(
                "    CPU time of this process: {cpu:.2} ms/frame, {busy:.2} of {} cores busy{why}",
                r.cores
            );
        }
        if let Some(n) = p.warped_by_run_map {
            println!(
                "    warp by the run map (the homography repeats): {n} of {} frames",
                p.frames
            );
        }
    }
    let gpu_rows: Vec<&PipelineRow> = r
        .pipeline
        .iter()
        .filter(|p| p.backend.starts_with("gpu"))
        .collect();
    if gpu_rows.len() > 1 {
        let mut queue_counts: Vec<usize> = gpu_rows.iter().map(|p| p.queues).collect();
        queue_counts.dedup();
        for queues in queue_counts {
            let on: Vec<&&PipelineRow> = gpu_rows.iter().filter(|p| p.queues == queues).collect();
            let list = |f: &dyn Fn(&PipelineRow) -> String| {
                on.iter().map(|p| f(p)).collect::<Vec<_>>().join(", ")
            };
            let queue_words = if queues == 1 {
                "one queue".to_string()
            } else {
                format!("{queues} queues (each)")
            };
            println!(
                "  gpu, frames in flight {} on {queue_words}: {} frames/s",
                list(&|p| p.in_flight.to_string()),
                list(&|p| format!("{:.1}", p.frames_per_second)),
            );
        }
    }
    let cpu_row = |prefix: &str| r.pipeline.iter().find(|p| p.backend.starts_with(prefix));
    if let (Some(one), Some(bands), Some(across)) = (
        r.pipeline.iter().find(|p| p.backend == "cpu"),
        cpu_row("cpu, row bands"),
        cpu_row("cpu, frames across"),
    ) {
        // Which wins when: the bands finish each frame sooner (latency), the frames side by
        // side finish more of them a second (throughput), each still a one-thread frame long.
        println!(
            "  cpu on every core: one frame at a time in row bands {:.2} ms a frame ({:.1} \
             frames/s), whole frames side by side {:.1} frames/s (each frame about a \
             one-thread frame's {:.2} ms)",
            bands.ms_per_frame, bands.frames_per_second, across.frames_per_second, one.ms_per_frame
        );
    }
    if let Some(ms) = opencv_ms(timings, WHOLE_FRAME) {
        println!(
            "  opencv, one thread (remap, cvtColor, warpPerspective, GaussianBlur, Canny, \
             HoughLines, HoughLinesP): {ms:.3} ms/frame"
        );
    }
    if let Some(ms) = opencv_ms_threads(timings, WHOLE_FRAME, "threads_default") {
        println!("  opencv, all threads (the same chain): {ms:.3} ms/frame");
    }
    println!("every stage's output digest is equal across backends (checked)");
}

//! `birdseye bench` as a library: every stage and the whole frame pipeline timed on each
//! backend in one run, medians with their spread, GPU time split into upload / kernel /
//! download, frames per second at several frames in flight, and a digest of every stage's
//! output on every backend, checked equal during the run (a fast wrong answer is caught, not
//! timed). Every error inside a timed closure is propagated.

use std::time::{Duration, Instant};

use image::ImageEncoder;

use crate::camera::Lens;
use crate::error::{Error, Result};
use crate::frame::{Gray8, Rgba8};
use crate::gpu::{GpuContext, GpuImage, PixelFormat, Readback};
use crate::pipeline::{Backend, EdgeConfig, FrameConfig, FrameOutput, FramePipeline};
use crate::stages::bands::Threads;
use crate::stages::blur::BlurConfig;
use crate::stages::canny::CannyConfig;
use crate::stages::hough::HoughConfig;
use crate::stages::segments::SegmentConfig;
use crate::stages::warp::{Border, WarpConfig};
use crate::stages::{blur, canny, edge_list, gray, hough, segments, warp};

/// The CPU row of the whole chain gray -> undistort + bird's-eye warp -> blur 5x5 -> Canny ->
/// HoughLines (the GPU's whole frame is the pipeline rows). A fixed camera: the warp's source
/// positions are mapped once ([`MAPPED`]), as OpenCV's chain takes its remap maps ready made.
pub const CHAIN: &str = "chain gray..hough";

/// The fused undistort + warp by a [`warp::cpu::WarpMap`] computed once.
pub const MAPPED: &str = "undistort + warp, map";

/// Most repetitions one measurement may take (bounded: `--runs` is user input).
pub const MAX_RUNS: usize = 10_000;

/// Most frames on the device at once in a whole-pipeline row (queues times frames in flight
/// each): every one holds a frame's input and readback.
pub const MAX_FRAMES_ON_DEVICE: usize = 64;

/// The default warm-up of each measurement, in milliseconds (`--warm-up`).
pub const DEFAULT_WARM_UP_MS: u64 = 200;
/// The longest warm-up `--warm-up` may ask for, in milliseconds.
pub const MAX_WARM_UP_MS: u64 = 10_000;

/// The rows `birdseye bench` can time (`--stages`), by their command-line names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    Gray,
    Blur,
    WarpGray,
    WarpRgba,
    Undistort,
    UndistortMap,
    Canny,
    Hough,
    HoughSegments,
    Chain,
    /// The whole frame pipeline rows.
    Frame,
}

impl Stage {
    pub const ALL: [Stage; 11] = [
        Stage::Gray,
        Stage::Blur,
        Stage::WarpGray,
        Stage::WarpRgba,
        Stage::Undistort,
        Stage::UndistortMap,
        Stage::Canny,
        Stage::Hough,
        Stage::HoughSegments,
        Stage::Chain,
        Stage::Frame,
    ];

    /// The name `--stages` takes.
    pub fn flag(self) -> &'static str {
        match self {
            Stage::Gray => "gray",
            Stage::Blur => "blur",
            Stage::WarpGray => "warp-gray",
            Stage::WarpRgba => "warp-rgba",
            Stage::Undistort => "undistort",
            Stage::UndistortMap => "undistort-map",
            Stage::Canny => "canny",
            Stage::Hough => "hough",
            Stage::HoughSegments => "hough-segments",
            Stage::Chain => "chain",
            Stage::Frame => "frame",
        }
    }

    pub fn parse(name: &str) -> Result<Stage> {
        Stage::ALL
            .into_iter()
            .find(|s| s.flag() == name.trim())
            .ok_or_else(|| {
                let known: Vec<&str> = Stage::ALL.iter().map(|s| s.flag()).collect();
                Error::param(
                    "--stages",
                    format!("unknown stage {name:?} (known: {})", known.join(", ")),
                )
            })
    }
}

/// What to time.
#[derive(Clone, Debug)]
pub struct BenchConfig {
    pub frame: Rgba8,
    pub lens: Lens,
    /// Undistorted source pixel -> bird's-eye pixel; the bird's-eye view has the frame's size.
    pub homography: [[f64; 3]; 3],
    /// Repetitions per measurement (the median is reported).
    pub runs: usize,
    /// How long each measurement repeats its work, untimed, before its timed runs: a machine
    /// that was idle needs a while to give a burst of work all its cores at full speed. On a
    /// virtual machine here, the first few hundred milliseconds of lavapipe dispatches after
    /// one-thread CPU rows ran at 0.6-0.9 ms for gray where the same kernel took 0.38-0.45
    /// once the load had lasted (`docs/speed-log.md`, 2026-12-24 03:18). criterion warms up for 3 s.
    pub warm_up: Duration,
    /// Frames in flight for the whole-pipeline rows (the CPU path runs one at a time), on
    /// each device queue.
    pub in_flight: Vec<usize>,
    /// Device queues for the GPU's whole-pipeline rows: one row per queue count and frames in
    /// flight (`pipeline::gpu_queues`).
    pub queues: Vec<usize>,
    /// CPU stage rows on one thread and/or in row bands on all of rayon's threads.
    pub threads: Vec<Threads>,
    /// The rows to time (at least one).
    pub stages: Vec<Stage>,
    /// Frames per whole-pipeline row (default: `runs`, and at least three per frame in flight).
    pub frames: Option<usize>,
}

/// A median and its spread over the runs, in milliseconds.
#[derive(Clone, Copy, Debug, serde::Serialize, PartialEq)]
pub struct Timing {
    pub median_ms: f64,
    pub p10_ms: f64,
    pub p90_ms: f64,
}

/// One stage on one backend.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StageRow {
    pub stage: String,
    pub backend: String,
    /// CPU threads the stage ran on (1 for the GPU rows: one host thread drives the device).
    pub threads: usize,
    /// The whole one-shot call (upload, kernel, download on the GPU).
    pub total: Timing,
    pub upload: Option<Timing>,
    pub kernel: Option<Timing>,
    pub download: Option<Timing>,
    /// The kernel as the device's timestamp queries measured it (adapters with
    /// TIMESTAMP_QUERY): no submit or host wait in it.
    pub device: Option<Timing>,
    /// FNV-1a of the stage's output: equal across backends (checked).
    pub digest: String,
    /// What one call reads and writes.
    pub bytes: StageBytes,
}

/// What one call of a stage reads and writes: its input image, and its output image or the
/// lines or segments it found as the caller gets them (12 bytes a line, 16 a segment). On the
/// GPU rows the images are what the one-shot call uploads and downloads; `up ms` and `down ms`
/// are their transfer times.
#[derive(Clone, Copy, Debug, serde::Serialize, PartialEq, Eq)]
pub struct StageBytes {
    pub read: u64,
    pub written: u64,
}

impl StageBytes {
    /// A stage of a `width` x `height` frame; `result` is the bytes of the lines or segments
    /// found, for the stages that output those.
    fn of(stage: &str, width: u32, height: u32, result: u64) -> Self {
        let pixels = width as u64 * height as u64;
        let (read, written) = match stage {
            "gray" => (4 * pixels, pixels),
            "warp rgba" => (4 * pixels, 4 * pixels),
            "hough lines" | "hough segments" => (pixels, result),
            CHAIN => (4 * pixels, result),
            _ => (pixels, pixels),
        };
        Self { read, written }
    }
}

fn lines_bytes(lines: &[hough::HoughLine]) -> u64 {
    std::mem::size_of_val(lines) as u64
}

fn segments_bytes(segs: &[segments::Segment]) -> u64 {
    std::mem::size_of_val(segs) as u64
}

/// The whole frame pipeline on one backend at one number of frames in flight.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PipelineRow {
    pub backend: String,
    /// Frames in flight on each device queue (1 on the CPU).
    pub in_flight: usize,
    /// Device queues the frames went to in turn (1 on the CPU).
    pub queues: usize,
    /// Frames a round.
    pub frames: usize,
    /// The median round's ([`WHOLE_FRAME_ROUNDS`] rounds, the rows in turn), as every field
    /// but `rounds_ms_per_frame`.
    pub ms_per_frame: f64,
    pub frames_per_second: f64,
    /// Every round's ms per frame, in round order.
    pub rounds_ms_per_frame: Vec<f64>,
    /// Host waits for the device per frame (GPU).
    pub device_waits_per_frame: Option<f64>,
    /// The device's time for one frame's stage passes (timestamp queries; the mean over the
    /// row's frames): where the frame's milliseconds go, and, against `ms_per_frame`, how much
    /// is upload, readback and waiting rather than kernels.
    pub device_ms_per_frame: Option<f64>,
    pub device_stages: Vec<DeviceStageRow>,
    /// CPU time of the whole process per frame over the row (every thread's: a software
    /// adapter's workers are threads of this process), and that time over the wall time: how
    /// many cores the row kept busy. Where the GPU is a real one, the CPU time is the host's own
    /// work, which frames in flight overlap with the device's; on a software adapter the
    /// kernels run on these same cores, so frames in flight can only fill what they leave idle.
    /// `None` where the platform has no process CPU clock (not Unix).
    pub process_cpu_ms_per_frame: Option<f64>,
    pub cores_busy: Option<f64>,
    /// Bytes uploaded and read back per frame.
    pub upload_bytes: u64,
    pub readback_bytes: Option<u64>,
    /// GPU frames of the row whose colour warp read the run map instead of computing its
    /// positions (the row's frames share one homography, so all but the warm-up: as the CPU
    /// pipeline warps by its `WarpMap`).
    pub warped_by_run_map: Option<u64>,
    pub digest: String,
}

/// One stage pass of the GPU's whole frame, timed on the device.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DeviceStageRow {
    pub stage: String,
    pub ms: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchReport {
    pub width: u32,
    pub height: u32,
    pub runs: usize,
    /// Each measurement's untimed warm-up (`BenchConfig::warm_up`).
    pub warm_up_ms: u64,
    pub cpu: String,
    pub backends: Vec<String>,
    /// A software rasterizer (lavapipe, llvmpipe): its times are a CPU emulation's.
    pub software_gpu: bool,
    /// Mesa's `LP_NUM_THREADS` where set: the software rasterizer's worker threads (its default
    /// is one a core), which decide how many cores a lavapipe kernel runs on.
    pub software_gpu_threads: Option<String>,
    /// Who set `software_gpu_threads`: `environment` (the user), `birdseye` (the program's
    /// default, two a core: `gpu::software`), or null (Mesa's default).
    pub software_gpu_threads_set_by: Option<&'static str>,
    /// The cores this process may run on (the most `cores_busy` can be).
    pub cores: usize,
    /// The GPU rows' `device` times come from timestamp queries (false: the adapter has none,
    /// and only the host-side kernel times are shown).
    pub device_timestamps: bool,
    /// The GPU kernels vote across subgroups (shaders/vote.wgsl) to skip their rare paths a
    /// SIMD group at a time (false: the device has no subgroups, and the fallback runs them).
    pub subgroup_vote: bool,
    /// The GPU stages run their 64-bit-integer kernels (`stages::SHADERS_INT64`: gray's flat
    /// kernel and the blur's inner tiles load and store two words a component, Canny's edge
    /// map stores two), the device having 64-bit integers.
    pub shader_int64: bool,
    /// The GPU frame pipeline writes each frame into the kernels' own buffer, mapped (the
    /// device shares the host's memory; src/gpu/upload.rs), rather than through the queue's
    /// staging buffer and a device copy.
    pub mapped_frame_upload: bool,
    pub stages: Vec<StageRow>,
    pub pipeline: Vec<PipelineRow>,
}

impl BenchConfig {
    /// The same bench at another frame size (`--size`): the frame resized (bilinear), and the
    /// lens and the bird's-eye homography carried over to its pixels (pixel centres at integer
    /// coordinates: x' = s (x + 0.5) - 0.5), so the view shows the same road.
    pub fn at_size(mut self, width: u32, height: u32) -> Result<Self> {
        if width == 0
            || height == 0
            || width > crate::frame::MAX_SIDE
            || height > crate::frame::MAX_SIDE
        {
            return Err(Error::param(
                "--size",
                format!(
                    "{width}x{height} (each side 1..={})",
                    crate::frame::MAX_SIDE
                ),
            ));
        }
        let (w0, h0) = (self.frame.width, self.frame.height);
        let source = image::RgbaImage::from_raw(w0, h0, std::mem::take(&mut self.frame.data))
            .ok_or_else(|| Error::param("bench frame", "its bytes do not match its size"))?;
        let resized = image::imageops::resize(
            &source,
            width,
            height,
            image::imageops::FilterType::Triangle,
        );
        self.frame = Rgba8::from_vec(width, height, resized.into_raw())?;
        let (sx, sy) = (width as f64 / w0 as f64, height as f64 / h0 as f64);
        let (tx, ty) = ((sx - 1.0) / 2.0, (sy - 1.0) / 2.0);
        let scale = [[sx, 0.0, tx], [0.0, sy, ty], [0.0, 0.0, 1.0]];
        let unscale = [
            [1.0 / sx, 0.0, -tx / sx],
            [0.0, 1.0 / sy, -ty / sy],
            [0.0, 0.0, 1.0],
        ];
        self.homography = mat3_mul(&mat3_mul(&scale, &self.homography), &unscale);
        self.lens = Lens::new(mat3_mul(&scale, &self.lens.k), self.lens.dist)?;
        Ok(self)
    }

    pub fn check(&self) -> Result<()> {
        if self.runs == 0 || self.runs > MAX_RUNS {
            return Err(Error::param(
                "runs",
                format!("{} (allowed 1..={MAX_RUNS})", self.runs),
            ));
        }
        if self.warm_up > Duration::from_millis(MAX_WARM_UP_MS) {
            return Err(Error::param(
                "warm-up",
                format!(
                    "{} ms (allowed 0..={MAX_WARM_UP_MS})",
                    self.warm_up.as_millis()
                ),
            ));
        }
        if self.threads.is_empty() {
            return Err(Error::param("threads", "name at least one of 1, all"));
        }
        if self.in_flight.is_empty() || self.in_flight.iter().any(|&n| n == 0 || n > 64) {
            return Err(Error::param(
                "in-flight",
                format!("{:?} (each 1..=64)", self.in_flight),
            ));
        }
        if self.queues.is_empty()
            || self
                .queues
                .iter()
                .any(|&q| q == 0 || q > crate::pipeline::gpu_queues::MAX_QUEUES)
        {
            return Err(Error::param(
                "queues",
                format!(
                    "{:?} (each 1..={})",
                    self.queues,
                    crate::pipeline::gpu_queues::MAX_QUEUES
                ),
            ));
        }
        let most = |v: &[usize]| v.iter().copied().max().unwrap_or(1);
        if most(&self.queues) * most(&self.in_flight) > MAX_FRAMES_ON_DEVICE {
            return Err(Error::param(
                "queues",
                format!(
                    "{} queues with {} frames in flight each: at most {MAX_FRAMES_ON_DEVICE} frames on the device at once",
                    most(&self.queues),
                    most(&self.in_flight)
                ),
            ));
        }
        if self.stages.is_empty() {
            return Err(Error::param("stages", "name at least one stage"));
        }
        if let Some(n) = self.frames.filter(|&n| n == 0 || n > MAX_RUNS) {
            return Err(Error::param(
                "frames",
                format!("{n} (allowed 1..={MAX_RUNS})"),
            ));
        }
        Ok(())
    }
}

fn mat3_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| (0..3).map(|k| a[r][k] * b[k][c]).sum()))
}

fn timing(mut ms: Vec<f64>) -> Timing {
    ms.sort_by(f64::total_cmp);
    let at = |q: f64| ms[((ms.len() - 1) as f64 * q).round() as usize];
    Timing {
        median_ms: at(0.5),
        p10_ms: at(0.1),
        p90_ms: at(0.9),
    }
}

/// How one measurement samples: its untimed warm-up, then its timed runs.
#[derive(Clone, Copy, Debug)]
struct Sampling {
    runs: usize,
    warm_up: Duration,
}

impl Sampling {
    fn of(config: &BenchConfig) -> Self {
        Self {
            runs: config.runs,
            warm_up: config.warm_up,
        }
    }

    /// Runs `f` at least once, and until the warm-up has passed, untimed.
    fn warm<T>(self, mut f: impl FnMut() -> Result<T>) -> Result<()> {
        let start = Instant::now();
        f()?;
        while start.elapsed() < self.warm_up {
            f()?;
        }
        Ok(())
    }

    /// Warms up on `sample`, then takes `runs` of its milliseconds; the first error stops the
    /// measurement.
    fn collect(self, mut sample: impl FnMut() -> Result<f64>) -> Result<Timing> {
        self.warm(&mut sample)?;
        let ms = (0..self.runs)
            .map(|_| sample())
            .collect::<Result<Vec<_>>>()?;
        Ok(timing(ms))
    }
}

/// `f`'s wall time, sampled as `sampling` says.
fn measure(sampling: Sampling, mut f: impl FnMut() -> Result<()>) -> Result<Timing> {
    sampling.collect(|| {
        let start = Instant::now();
        f()?;
        Ok(start.elapsed().as_secs_f64() * 1e3)
    })
}

/// FNV-1a, 64 bits, as hex: a cheap fingerprint of a stage's output.
pub fn digest(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

fn output_digest(outputs: &[FrameOutput]) -> String {
    let mut bytes = Vec::new();
    for o in outputs {
        bytes.extend_from_slice(&o.edge_count.to_le_bytes());
        for c in &o.histogram {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
        for l in &o.lines {
            bytes.extend_from_slice(&l.rho.to_le_bytes());
            bytes.extend_from_slice(&l.theta.to_le_bytes());
            bytes.extend_from_slice(&l.votes.to_le_bytes());
        }
    }
    digest(&bytes)
}

/// The CPU's model name (from /proc/cpuinfo where there is one).
pub fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|v| v.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

struct Inputs {
    frame: Rgba8,
    gray: Gray8,
    blurred: Gray8,
    edges: Gray8,
    kernel: BlurConfig,
    bev: WarpConfig,
    fused: WarpConfig,
    canny: CannyConfig,
    hough: HoughConfig,
    segments: SegmentConfig,
}

/// Times every stage and the pipeline on each backend, checking that their outputs agree.
pub fn run(config: &BenchConfig, backends: &[Backend]) -> Result<BenchReport> {
    config.check()?;
    let (w, h) = (config.frame.width, config.frame.height);
    let bev = WarpConfig {
        homography: config.homography,
        out_width: w,
        out_height: h,
        border: Border::Constant([0, 0, 0, 255]),
        lens: None,
    };
    bev.uniform(w, h, true)?;
    let gray_frame = gray::cpu::gray(&config.frame);
    let kernel = BlurConfig::gaussian(5, 0.0)?;
    let blurred = blur::cpu::blur_with_kernel(&gray_frame, &kernel);
    let canny_params = CannyConfig::default();
    let hough_params = HoughConfig {
        max_lines: hough::gpu::GPU_MAX_LINES,
        ..HoughConfig::default()
    };
    let inputs = Inputs {
        frame: config.frame.clone(),
        edges: canny::cpu::canny(&blurred, &canny_params)?,
        gray: gray_frame,
        blurred,
        kernel,
        fused: WarpConfig {
            lens: Some(config.lens),
            ..bev.clone()
        },
        bev,
        canny: canny_params,
        hough: hough_params,
        segments: SegmentConfig {
            hough: HoughConfig {
                threshold: 50,
                ..HoughConfig::default()
            },
            min_length: 50.0,
            max_gap: 10.0,
        },
    };
    let mut stages = Vec::new();
    let mut pipeline = Vec::new();
    for backend in backends {
        match backend {
            Backend::Cpu => {
                for &threads in &config.threads {
                    // Timed from one of the pool's own threads, so that the caller takes bands
                    // itself (as OpenCV's parallel_for_ does) instead of handing the frame to
                    // the pool and sleeping until it is done.
                    stages.extend(threads.run_caller(|| cpu_rows(&inputs, config, threads))?);
                }
            }
            Backend::Gpu(ctx) => stages.extend(gpu_rows(ctx, &inputs, config)?),
        }
        if !config.stages.contains(&Stage::Frame) {
            continue;
        }
        let frames = |row: &FrameRow| {
            config
                .frames
                .unwrap_or(config.runs.max(3 * row.in_flight * row.queues))
        };
        let mut rows: Vec<FrameRow> = Vec::new();
        let mut devices: Vec<crate::gpu::GpuContext> = Vec::new();
        match backend {
            Backend::Cpu => {
                // The CPU path has no frames in flight and no queues.
                rows.push(FrameRow {
                    in_flight: 1,
                    queues: 1,
                    cores: CpuSpread::OneThread,
                });
                if config.threads.contains(&Threads::Pool) {
                    // The CPU path on every core, both ways: one frame at a time in row bands
                    // (the least latency a frame), and whole frames side by side (`run
                    // --threads 0`: the most frames a second).
                    for cores in [CpuSpread::RowBands, CpuSpread::FramesAcrossCores] {
                        rows.push(FrameRow {
                            in_flight: 1,
                            queues: 1,
                            cores,
                        });
                    }
                }
            }
            Backend::Gpu(ctx) => {
                // The further queues' devices, opened once for every row: a device builds its
                // pipelines once, so a row's start is not a shader compile.
                let most = config.queues.iter().copied().max().unwrap_or(1);
                devices = crate::pipeline::gpu_queues::GpuQueues::open_devices(ctx, most)?;
                for &queues in &config.queues {
                    for &in_flight in &config.in_flight {
                        rows.push(FrameRow {
                            in_flight,
                            queues,
                            cores: CpuSpread::OneThread,
                        });
                    }
                }
            }
        }
        // Rounds that take every row in turn, so that the machine's drift over the seconds
        // they take falls on all of them alike; each row reports its median round.
        let mut rounds: Vec<Vec<PipelineRow>> = vec![Vec::new(); rows.len()];
        for _ in 0..WHOLE_FRAME_ROUNDS {
            for (round, row) in rounds.iter_mut().zip(&rows) {
                round.push(pipeline_row(backend, &devices, &inputs, frames(row), row)?);
            }
        }
        pipeline.extend(rounds.into_iter().map(median_round));
    }
    check_digests(&stages, &pipeline)?;
    let workers = crate::gpu::software::workers();
    Ok(BenchReport {
        width: w,
        height: h,
        runs: config.runs,
        warm_up_ms: config.warm_up.as_millis() as u64,
        cpu: cpu_name(),
        backends: backends.iter().map(Backend::describe).collect(),
        software_gpu: backends
            .iter()
            .any(|b| b.gpu().is_some_and(|c| c.adapter.software)),
        software_gpu_threads: workers.count(),
        software_gpu_threads_set_by: workers.set_by(),
        cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
        device_timestamps: backends
            .iter()
            .any(|b| b.gpu().is_some_and(|c| c.timestamps)),
        subgroup_vote: backends
            .iter()
            .any(|b| b.gpu().is_some_and(|c| c.subgroup_vote())),
        shader_int64: backends.iter().any(|b| b.gpu().is_some_and(|c| c.int64())),
        mapped_frame_upload: backends
            .iter()
            .any(|b| b.gpu().is_some_and(|c| c.maps_storage)),
        stages,
        pipeline,
    })
}

/// Every stage (and the pipeline) must give the same digest on every backend.
fn check_digests(stages: &[StageRow], pipeline: &[PipelineRow]) -> Result<()> {
    for row in stages {
        if let Some(other) = stages
            .iter()
            .find(|o| o.stage == row.stage && o.digest != row.digest)
        {
            return Err(Error::param(
                "bench",
                format!(
                    "stage {:?} gives different outputs on {} ({}) and {} ({})",
                    row.stage, row.backend, row.digest, other.backend, other.digest
                ),
            ));
        }
    }
    if let Some(first) = pipeline.first() {
        if let Some(other) = pipeline.iter().find(|p| p.digest != first.digest) {
            return Err(Error::param(
                "bench",
                format!(
                    "the frame pipeline gives different outputs on {} and {} (in flight {})",
                    first.backend, other.backend, other.in_flight
                ),
            ));
        }
    }
    Ok(())
}

fn cpu_row(
    stage: &str,
    threads: usize,
    total: Timing,
    digest: String,
    bytes: StageBytes,
) -> StageRow {
    StageRow {
        stage: stage.into(),
        backend: "cpu".into(),
        threads,
        total,
        upload: None,
        kernel: None,
        download: None,
        device: None,
        digest,
        bytes,
    }
}

/// CPU rows on one thread or in row bands on rayon's pool; outputs go into buffers made once
/// (as in the frame pipeline), so the times hold no allocation. HoughLinesP has no bands: it
/// runs on the calling thread either way.
fn cpu_rows(i: &Inputs, config: &BenchConfig, threads: Threads) -> Result<Vec<StageRow>> {
    let (sampling, want) = (Sampling::of(config), |s: Stage| config.stages.contains(&s));
    let n = match threads {
        Threads::One => 1,
        Threads::Pool => rayon::current_num_threads(),
    };
    let (w, h) = (i.frame.width, i.frame.height);
    let image = |stage: &str| StageBytes::of(stage, w, h, 0);
    let mut rows = Vec::new();
    let mut out = Gray8::new(w, h)?;
    if want(Stage::Gray) {
        let t = measure(sampling, || {
            gray::cpu::gray_into(&i.frame, &mut out, threads)
        })?;
        rows.push(cpu_row("gray", n, t, digest(&out.data), image("gray")));
    }
    if want(Stage::Blur) {
        let t = measure(sampling, || {
            blur::cpu::blur_into(&i.gray, &i.kernel, &mut out, threads)
        })?;
        rows.push(cpu_row(
            "blur 5x5",
            n,
            t,
            digest(&out.data),
            image("blur 5x5"),
        ));
    }
    if want(Stage::WarpGray) {
        let bev = i.bev.uniform(w, h, false)?;
        let t = measure(sampling, || {
            warp::cpu::warp_gray_into(&i.gray, &bev, &mut out, threads)
        })?;
        rows.push(cpu_row(
            "warp gray",
            n,
            t,
            digest(&out.data),
            image("warp gray"),
        ));
    }
    if want(Stage::WarpRgba) {
        let bev_rgba = i.bev.uniform(w, h, true)?;
        let mut rgba = i.frame.clone();
        let t = measure(sampling, || {
            warp::cpu::warp_rgba_into(&i.frame, &bev_rgba, &mut rgba, threads)
        })?;
        rows.push(cpu_row(
            "warp rgba",
            n,
            t,
            digest(&rgba.data),
            image("warp rgba"),
        ));
    }
    let fused = i.fused.uniform(w, h, false)?;
    let mut computed = None;
    if want(Stage::Undistort) {
        let t = measure(sampling, || {
            warp::cpu::warp_gray_into(&i.gray, &fused, &mut out, threads)
        })?;
        computed = Some(digest(&out.data));
        rows.push(cpu_row(
            "undistort + warp gray",
            n,
            t,
            digest(&out.data),
            image("undistort + warp gray"),
        ));
    }
    // A fixed camera: the positions computed once (as OpenCV's remap maps are), the same bytes.
    let map = warp::cpu::WarpMap::new(&fused);
    if want(Stage::UndistortMap) {
        let t = measure(sampling, || {
            warp::cpu::warp_gray_mapped_into(&i.gray, &map, &mut out, threads)
        })?;
        let mapped = digest(&out.data);
        if computed.is_some_and(|c| c != mapped) {
            return Err(Error::param(
                "bench",
                "the mapped warp's output differs from the computed one's",
            ));
        }
        rows.push(cpu_row(MAPPED, n, t, mapped, image(MAPPED)));
    }
    let mut scratch = canny::cpu::CannyScratch::default();
    if want(Stage::Canny) {
        let t = measure(sampling, || {
            canny::cpu::canny_into(&i.blurred, &i.canny, &mut out, &mut scratch, threads)
        })?;
        rows.push(cpu_row(
            "canny 50/150",
            n,
            t,
            digest(&out.data),
            image("canny 50/150"),
        ));
    }
    let mut lines = Vec::new();
    let mut hough_scratch = hough::cpu::HoughScratch::default();
    if want(Stage::Hough) {
        let t = measure(sampling, || {
            lines = hough::cpu::hough_lines_with(&i.edges, &i.hough, &mut hough_scratch, threads)?;
            Ok(())
        })?;
        let bytes = StageBytes::of("hough lines", w, h, lines_bytes(&lines));
        rows.push(cpu_row("hough lines", n, t, lines_digest(&lines), bytes));
    }
    if want(Stage::HoughSegments) {
        let mut segs = Vec::new();
        let t = measure(sampling, || {
            segs = segments::cpu::segments(&i.edges, &i.segments)?;
            Ok(())
        })?;
        let bytes = StageBytes::of("hough segments", w, h, segments_bytes(&segs));
        rows.push(cpu_row(
            "hough segments",
            n,
            t,
            segments_digest(&segs),
            bytes,
        ));
    }
    if want(Stage::Chain) {
        // The chain OpenCV's `chain_gray_undistort_warp_blur_canny_hough` times, buffers reused.
        let (mut gray_buf, mut bev_buf, mut blur_buf) =
            (Gray8::new(w, h)?, Gray8::new(w, h)?, Gray8::new(w, h)?);
        let chain_hough = HoughConfig::default();
        let t = measure(sampling, || {
            gray::cpu::gray_into(&i.frame, &mut gray_buf, threads)?;
            warp::cpu::warp_gray_mapped_into(&gray_buf, &map, &mut bev_buf, threads)?;
            blur::cpu::blur_into(&bev_buf, &i.kernel, &mut blur_buf, threads)?;
            canny::cpu::canny_into(&blur_buf, &i.canny, &mut out, &mut scratch, threads)?;
            lines = hough::cpu::hough_lines_with(&out, &chain_hough, &mut hough_scratch, threads)?;
            Ok(())
        })?;
        let bytes = StageBytes::of(CHAIN, w, h, lines_bytes(&lines));
        rows.push(cpu_row(CHAIN, n, t, lines_digest(&lines), bytes));
    }
    Ok(rows)
}

fn lines_digest(lines: &[hough::HoughLine]) -> String {
    let bytes: Vec<u8> = lines
        .iter()
        .flat_map(|l| {
            [
                l.rho.to_le_bytes(),
                l.theta.to_le_bytes(),
                l.votes.to_le_bytes(),
            ]
            .concat()
        })
        .collect();
    digest(&bytes)
}

fn segments_digest(segs: &[segments::Segment]) -> String {
    let bytes: Vec<u8> = segs
        .iter()
        .flat_map(|s| [s.x1, s.y1, s.x2, s.y2].map(f32::to_le_bytes).concat())
        .collect();
    digest(&bytes)
}

/// Kernel time on the device: one compute pass bracketed by two timestamp queries, resolved
/// and read back after the pass (the host's submit and wait are outside the interval).
struct DeviceTimer {
    queries: wgpu::QuerySet,
    resolved: wgpu::Buffer,
    readback: Readback,
    ns_per_tick: f64,
}

impl DeviceTimer {
    /// `None` where the adapter has no TIMESTAMP_QUERY.
    fn new(ctx: &GpuContext) -> Option<Self> {
        if !ctx.timestamps {
            return None;
        }
        let queries = ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("bench timestamps"),
            ty: wgpu::QueryType::Timestamp,
            count: 2,
        });
        let resolved = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("bench timestamps resolved"),
            size: 16,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        Some(Self {
            queries,
            resolved,
            readback: Readback::new(ctx, "bench timestamps", 16),
            ns_per_tick: ctx.queue.get_timestamp_period() as f64,
        })
    }

    /// Milliseconds between the start and the end of one pass recorded by `record`.
    fn time(
        &mut self,
        ctx: &GpuContext,
        record: &dyn Fn(&mut wgpu::ComputePass<'_>),
    ) -> Result<f64> {
        let mut encoder = ctx.encoder("bench timed pass");
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("bench timed pass"),
                timestamp_writes: Some(wgpu::ComputePassTimestampWrites {
                    query_set: &self.queries,
                    beginning_of_pass_write_index: Some(0),
                    end_of_pass_write_index: Some(1),
                }),
            });
            record(&mut pass);
        }
        encoder.resolve_query_set(&self.queries, 0..2, &self.resolved, 0);
        self.readback.copy(&mut encoder, &self.resolved, 0, 0, 16);
        self.readback.request(ctx.queue.submit([encoder.finish()]));
        let ticks = self.readback.read(ctx, |b| {
            let at = |i: usize| {
                let mut word = [0u8; 8];
                word.copy_from_slice(&b[8 * i..8 * i + 8]);
                u64::from_le_bytes(word)
            };
            at(1).saturating_sub(at(0))
        })?;
        Ok(ticks as f64 * self.ns_per_tick / 1e6)
    }

    fn measure(
        &mut self,
        ctx: &GpuContext,
        sampling: Sampling,
        record: &dyn Fn(&mut wgpu::ComputePass<'_>),
    ) -> Result<Timing> {
        sampling.collect(|| self.time(ctx, record))
    }
}

/// GPU rows: the one-shot total, and apart the upload, the kernel (recorded on resident
/// buffers, submitted and waited for) and the download.
fn gpu_rows(ctx: &GpuContext, i: &Inputs, config: &BenchConfig) -> Result<Vec<StageRow>> {
    let (sampling, want) = (Sampling::of(config), |s: Stage| config.stages.contains(&s));
    let backend = format!("gpu: {}", ctx.adapter.name);
    let (w, h) = (i.frame.width, i.frame.height);
    let rgba = GpuImage::upload_rgba(ctx, "bench rgba", &i.frame)?;
    let g = GpuImage::upload_gray(ctx, "bench gray", &i.gray)?;
    let out = GpuImage::new(ctx, "bench out", PixelFormat::Gray8, w, h)?;
    let rgba_out = GpuImage::new(ctx, "bench rgba out", PixelFormat::Rgba8, w, h)?;
    let upload_rgba = measure(sampling, || {
        rgba.write_rgba(ctx, &i.frame)?;
        ctx.queue.submit([]);
        Ok(ctx.wait()?)
    })?;
    let upload_gray = measure(sampling, || {
        g.write_gray(ctx, &i.gray)?;
        ctx.queue.submit([]);
        Ok(ctx.wait()?)
    })?;
    let download_gray = measure(sampling, || out.download_gray(ctx).map(drop))?;
    let download_rgba = measure(sampling, || rgba_out.download_rgba(ctx).map(drop))?;
    let mut timer = DeviceTimer::new(ctx);
    let mut device_time = |record: &dyn Fn(&mut wgpu::ComputePass<'_>)| -> Result<Option<Timing>> {
        timer
            .as_mut()
            .map(|t| t.measure(ctx, sampling, record))
            .transpose()
    };
    let kernel = |record: &dyn Fn(&mut wgpu::ComputePass<'_>)| {
        measure(sampling, || {
            let s = ctx.run_pass("bench", record);
            Ok(ctx.wait_for(Some(s))?)
        })
    };
    // The image stages; the Hough rows give the bytes of their lines.
    let row = |stage: &str, total, up, k, down, device, digest| StageRow {
        stage: stage.into(),
        backend: backend.clone(),
        threads: 1,
        total,
        upload: Some(up),
        kernel: Some(k),
        download: Some(down),
        device,
        digest,
        bytes: StageBytes::of(stage, w, h, 0),
    };
    let mut rows = Vec::new();

    let mut res = Gray8::new(1, 1)?;
    if want(Stage::Gray) {
        let stage = gray::gpu::GrayStage::new(ctx);
        let b = stage.bind(ctx, &rgba, &out)?;
        let k = kernel(&|p| stage.record(p, &b))?;
        let d = device_time(&|p| stage.record(p, &b))?;
        let total = measure(sampling, || {
            res = gray::gpu::gray(ctx, &i.frame)?;
            Ok(())
        })?;
        rows.push(row(
            "gray",
            total,
            upload_rgba,
            k,
            download_gray,
            d,
            digest(&res.data),
        ));
    }

    if want(Stage::Blur) {
        let stage = blur::gpu::BlurStage::new(ctx);
        let b = stage.bind(ctx, &g, &out, &i.kernel)?;
        let k = kernel(&|p| stage.record(p, &b))?;
        let d = device_time(&|p| stage.record(p, &b))?;
        let total = measure(sampling, || {
            res = blur::gpu::gaussian_blur(ctx, &i.gray, 5, 0.0)?;
            Ok(())
        })?;
        rows.push(row(
            "blur 5x5",
            total,
            upload_gray,
            k,
            download_gray,
            d,
            digest(&res.data),
        ));
    }

    let stage = warp::gpu::WarpStage::new(ctx);
    for (name, spec, wanted) in [
        ("warp gray", &i.bev, want(Stage::WarpGray)),
        ("undistort + warp gray", &i.fused, want(Stage::Undistort)),
    ] {
        if !wanted {
            continue;
        }
        let b = stage.bind(ctx, &g, &out, spec)?;
        let k = kernel(&|p| stage.record(p, &b))?;
        let d = device_time(&|p| stage.record(p, &b))?;
        let total = measure(sampling, || {
            res = warp::gpu::warp_gray(ctx, &i.gray, spec)?;
            Ok(())
        })?;
        rows.push(row(
            name,
            total,
            upload_gray,
            k,
            download_gray,
            d,
            digest(&res.data),
        ));
    }
    if want(Stage::WarpRgba) {
        let b = stage.bind(ctx, &rgba, &rgba_out, &i.bev)?;
        let k = kernel(&|p| stage.record(p, &b))?;
        let d = device_time(&|p| stage.record(p, &b))?;
        let mut res_rgba = i.frame.clone();
        let total = measure(sampling, || {
            res_rgba = warp::gpu::warp_rgba(ctx, &i.frame, &i.bev)?;
            Ok(())
        })?;
        rows.push(row(
            "warp rgba",
            total,
            upload_rgba,
            k,
            download_rgba,
            d,
            digest(&res_rgba.data),
        ));
    }

    if want(Stage::Canny) {
        let blurred = GpuImage::upload_gray(ctx, "bench blurred", &i.blurred)?;
        let stage = canny::gpu::CannyStage::new(ctx);
        let b = stage.bind(ctx, &blurred, &out, &i.canny)?;
        let k = measure(sampling, || stage.run(ctx, &b).map(drop))?;
        // One pass of the whole stage: Sobel, NMS, the recorded hysteresis dispatches, the map.
        let d = device_time(&|p| stage.record(p, &b))?;
        let total = measure(sampling, || {
            res = canny::gpu::canny(ctx, &i.blurred, &i.canny)?;
            Ok(())
        })?;
        rows.push(row(
            "canny 50/150",
            total,
            upload_gray,
            k,
            download_gray,
            d,
            digest(&res.data),
        ));
    }

    if want(Stage::Hough) {
        let edges = GpuImage::upload_gray(ctx, "bench edges", &i.edges)?;
        let list_stage = edge_list::gpu::EdgeListStage::new(ctx);
        let list = list_stage.bind(ctx, &edges, None)?;
        let stage = hough::gpu::HoughStage::new(ctx);
        let b = stage.bind(ctx, &list, w, h, &i.hough)?;
        let k = measure(sampling, || {
            list_stage.run(ctx, &list);
            let s = ctx.run_pass("bench hough", |p| stage.record(p, &b));
            Ok(ctx.wait_for(Some(s))?)
        })?;
        let peaks = measure(sampling, || b.read_lines(ctx).map(drop))?;
        // The edge list's counter is cleared outside a pass, so the timed pass holds the voting
        // and peak kernels on the list left by the runs above.
        let d = device_time(&|p| stage.record(p, &b))?;
        let mut lines = Vec::new();
        let total = measure(sampling, || {
            lines = hough::gpu::hough_lines(ctx, &i.edges, &i.hough)?;
            Ok(())
        })?;
        rows.push(StageRow {
            bytes: StageBytes::of("hough lines", w, h, lines_bytes(&lines)),
            ..row(
                "hough lines",
                total,
                upload_gray,
                k,
                peaks,
                d,
                lines_digest(&lines),
            )
        });
    }

    if want(Stage::HoughSegments) {
        let mut segs = Vec::new();
        let total = measure(sampling, || {
            segs = segments::gpu::segments(ctx, &i.edges, &i.segments)?;
            Ok(())
        })?;
        rows.push(StageRow {
            stage: "hough segments".into(),
            backend: backend.clone(),
            threads: 1,
            total,
            upload: None,
            kernel: None,
            download: None,
            device: None,
            digest: segments_digest(&segs),
            bytes: StageBytes::of("hough segments", w, h, segments_bytes(&segs)),
        });
    }

    Ok(rows)
}

/// The lane finder of the bench's bird's-eye view: a lane 640 columns (3.7 m) wide and 30 m
/// deep, the car at the view of the frame's bottom centre (as `benches/lanes.rs`).
fn lane_finder(i: &Inputs) -> Result<crate::lanes::LaneFinder> {
    let (w, h) = (i.frame.width as f64, i.frame.height as f64);
    let car = crate::calib::homography::apply(&i.bev.homography, [w / 2.0, h - 0.5])
        .ok_or_else(|| Error::param("homography", "sends the frame's bottom centre to infinity"))?;
    let geometry = crate::lanes::BevGeometry::new(
        i.frame.width,
        i.frame.height,
        3.7 / 640.0,
        30.0 / h,
        car[0],
        h - 0.5,
    )?;
    crate::lanes::LaneFinder::new(crate::lanes::LaneFinderConfig::default(), geometry)
}

/// The whole frame (gray, undistort + bird's-eye warp, blur, Canny, Hough, histogram, lane
/// features) and, on the host as each frame comes back, the lane fit and its measures (the
/// sliding windows or the search around the previous fit, sanity checks, width, curvature,
/// offset), over `frames` frames, wall time from the first submit to the last lane result. With frames in flight, a frame's lane fit overlaps the device's work on the next.
/// One whole-pipeline row: how its frames are spread.
struct FrameRow {
    /// Frames in flight on each device queue.
    in_flight: usize,
    queues: usize,
    /// How the CPU path uses the cores (the GPU rows: `OneThread`, the host thread a queue).
    cores: CpuSpread,
}

/// How a CPU whole-frame row uses the cores.
#[derive(Clone, Copy, PartialEq, Eq)]
enum CpuSpread {
    /// One frame at a time on the calling thread.
    OneThread,
    /// One frame at a time, its banded stages in row bands on rayon's pool.
    RowBands,
    /// Whole frames side by side, one a core (`drive_threads::CpuFrameWindow`).
    FramesAcrossCores,
}

/// `devices`: the GPU's contexts, the backend's first (a row on `row.queues` queues takes the
/// first that many).
fn pipeline_row(
    backend: &Backend,
    devices: &[crate::gpu::GpuContext],
    i: &Inputs,
    frames: usize,
    row: &FrameRow,
) -> Result<PipelineRow> {
    let (w, h) = (i.frame.width, i.frame.height);
    let config = FrameConfig {
        src_width: w,
        src_height: h,
        warp: i.fused.clone(),
        blur_ksize: 5,
        blur_sigma: 0.0,
        read_back_bev: false,
        edges: Some(EdgeConfig::lanes(h)),
        lanes: Some(crate::stages::lane_features::LaneFeatureConfig::default()),
        read_back_bev_rgba: false,
    };
    let mut pipeline = if row.cores == CpuSpread::FramesAcrossCores {
        FramePipeline::CpuFrames(crate::pipeline::drive_threads::CpuFrameWindow::new(
            config, 0,
        )?)
    } else if row.cores == CpuSpread::RowBands {
        FramePipeline::Cpu(
            crate::pipeline::CpuFramePipeline::new(config)?.with_threads(Threads::Pool),
        )
    } else if row.queues > 1 {
        FramePipeline::GpuQueues(Box::new(
            crate::pipeline::gpu_queues::GpuQueues::on_devices(
                &devices[..row.queues],
                config,
                row.in_flight,
            )?,
        ))
    } else {
        FramePipeline::new(backend, config, row.in_flight)?
    };
    let label = match &pipeline {
        FramePipeline::CpuFrames(w) => format!("cpu, frames across {} cores", w.threads()),
        FramePipeline::Cpu(p) if p.threads() == Threads::Pool => {
            format!("cpu, row bands on {} cores", rayon::current_num_threads())
        }
        _ => backend.describe(),
    };
    // Warm-up: shaders compiled, buffers touched (a frame on every queue).
    for n in 0..row.queues {
        pipeline.submit(n as u64, &i.frame, None)?;
    }
    pipeline.finish()?;
    let stats_before = pipeline.gpu_stats();
    let device_before = pipeline.device_times();
    let mut finder = lane_finder(i)?;
    let mut lanes_found = 0usize;
    let mut fit = |outputs: &[FrameOutput]| -> Result<()> {
        for out in outputs {
            let lanes = finder.process(&out.lane_points)?;
            lanes_found += lanes.left.is_some() as usize + lanes.right.is_some() as usize;
        }
        Ok(())
    };
    let mut outputs = Vec::with_capacity(frames);
    let cpu_before = process_cpu_time();
    let start = Instant::now();
    for n in 0..frames {
        let done = pipeline.submit(n as u64 + 1, &i.frame, None)?;
        fit(&done)?;
        outputs.extend(done);
    }
    let done = pipeline.finish()?;
    fit(&done)?;
    outputs.extend(done);
    let seconds = start.elapsed().as_secs_f64();
    let cpu_seconds = process_cpu_time()
        .zip(cpu_before)
        .map(|(after, before)| after.saturating_sub(before).as_secs_f64());
    if lanes_found == 0 {
        return Err(Error::param(
            "bench",
            "the lane fit found no line on the frame: the whole-frame row would time nothing",
        ));
    }
    if outputs.len() != frames {
        return Err(Error::param(
            "bench",
            format!("{} of {frames} frames came back", outputs.len()),
        ));
    }
    let stats = pipeline.gpu_stats().zip(stats_before);
    let waits = stats
        .map(|(after, before)| (after.device_waits - before.device_waits) as f64 / frames as f64);
    let mapped = stats.map(|(after, before)| after.mapped_warps - before.mapped_warps);
    // The warm-up frames' times are left out: the difference of the totals after and before.
    let device_stages: Vec<DeviceStageRow> = match (pipeline.device_times(), &device_before) {
        (Some(after), Some(before)) => after
            .total_ms
            .iter()
            .zip(before.total_ms)
            .zip(crate::pipeline::DEVICE_STAGES)
            .filter_map(|((a, b), stage)| {
                Some(DeviceStageRow {
                    stage: stage.to_string(),
                    ms: (a.as_ref()? - b.unwrap_or(0.0))
                        / (after.frames - before.frames).max(1) as f64,
                })
            })
            .collect(),
        _ => Vec::new(),
    };
    Ok(PipelineRow {
        backend: label,
        in_flight: row.in_flight,
        queues: row.queues,
        frames,
        ms_per_frame: seconds * 1e3 / frames as f64,
        frames_per_second: frames as f64 / seconds.max(1e-9),
        rounds_ms_per_frame: Vec::new(),
        device_waits_per_frame: waits,
        device_ms_per_frame: (!device_stages.is_empty())
            .then(|| device_stages.iter().map(|s| s.ms).sum()),
        device_stages,
        process_cpu_ms_per_frame: cpu_seconds.map(|s| s * 1e3 / frames as f64),
        cores_busy: cpu_seconds.map(|s| s / seconds.max(1e-9)),
        upload_bytes: i.frame.data.len() as u64,
        readback_bytes: pipeline.readback_bytes(),
        warped_by_run_map: mapped,
        // Every frame is the same: one output stands for all.
        digest: output_digest(&outputs[..1]),
    })
}

/// Rounds of the whole-frame rows (each row once a round, the rows in turn).
pub const WHOLE_FRAME_ROUNDS: usize = 3;

/// A row's median round (by ms per frame), with every round's ms per frame in round order.
fn median_round(mut rounds: Vec<PipelineRow>) -> PipelineRow {
    let ms: Vec<f64> = rounds.iter().map(|r| r.ms_per_frame).collect();
    rounds.sort_by(|a, b| a.ms_per_frame.total_cmp(&b.ms_per_frame));
    let mut row = rounds.swap_remove(rounds.len() / 2);
    row.rounds_ms_per_frame = ms;
    row
}

/// CPU time this process has used so far, all its threads together (a software adapter's
/// workers among them); `None` where there is no such clock.
fn process_cpu_time() -> Option<Duration> {
    #[cfg(unix)]
    {
        let mut t = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `t` is a valid, writable timespec that outlives the call, and the call
        // writes nothing else; CLOCK_PROCESS_CPUTIME_ID is a POSIX clock (an error, not
        // undefined behaviour, where a system lacks it).
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) };
        (rc == 0).then(|| Duration::new(t.tv_sec as u64, t.tv_nsec as u32))
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// One bar series of the chart: a backend at a thread count, or the GPU's kernel alone.
fn plot_series(report: &BenchReport) -> Vec<(String, Vec<Option<f64>>)> {
    let mut stages: Vec<&str> = Vec::new();
    for row in &report.stages {
        if !stages.contains(&row.stage.as_str()) {
            stages.push(&row.stage);
        }
    }
    let mut series: Vec<(String, Vec<Option<f64>>)> = Vec::new();
    let mut put = |name: String, stage: &str, ms: f64| {
        let at = stages.iter().position(|s| *s == stage).unwrap_or(0);
        if let Some((_, v)) = series.iter_mut().find(|(n, _)| *n == name) {
            v[at] = Some(ms);
        } else {
            let mut v = vec![None; stages.len()];
            v[at] = Some(ms);
            series.push((name, v));
        }
    };
    for row in &report.stages {
        if row.backend == "cpu" {
            put(
                format!("cpu, {} thread(s)", row.threads),
                &row.stage,
                row.total.median_ms,
            );
        } else {
            put("gpu total".into(), &row.stage, row.total.median_ms);
            if let Some(k) = row.device.or(row.kernel) {
                put("gpu kernel".into(), &row.stage, k.median_ms);
            }
        }
    }
    series
}

/// Writes a PNG bar chart of every stage's median per backend (log scale: a software GPU's
/// times are orders of magnitude above the CPU's).
pub fn plot(report: &BenchReport, path: &std::path::Path) -> Result<()> {
    use plotters::prelude::*;
    static FONT: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let font = *FONT.get_or_init(|| {
        plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            epaint_default_fonts::HACK_REGULAR,
        )
        .is_ok()
    });
    let fail = |source: Box<dyn std::error::Error + Send + Sync>| Error::Plot {
        path: path.to_path_buf(),
        source,
    };
    if !font {
        return Err(fail("the embedded font does not parse".into()));
    }
    let mut stages: Vec<&str> = Vec::new();
    for row in &report.stages {
        if !stages.contains(&row.stage.as_str()) {
            stages.push(&row.stage);
        }
    }
    let series = plot_series(report);
    if stages.is_empty() || series.is_empty() {
        return Err(fail("the report has no stage rows".into()));
    }
    let values = series.iter().flat_map(|(_, v)| v.iter().flatten().copied());
    let max = values.clone().fold(1e-3f64, f64::max) * 2.0;
    let min = values.fold(f64::INFINITY, f64::min).clamp(1e-4, max / 4.0) / 2.0;
    let (width, height) = (1200u32, 140 + 70 * stages.len() as u32);
    let mut pixels = vec![255u8; width as usize * height as usize * 3];
    let colors = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
    ];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (width, height)).into_drawing_area();
        let draw = |e: DrawingAreaErrorKind<_>| fail(Box::new(e));
        root.fill(&WHITE).map_err(draw)?;
        let title = format!(
            "birdseye bench {}x{}, median ms (log scale){}",
            report.width,
            report.height,
            if report.software_gpu {
                "; gpu = software emulation (lavapipe)"
            } else {
                ""
            }
        );
        let n = stages.len() as f64;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(200)
            .build_cartesian_2d((min..max).log_scale(), 0.0..n)
            .map_err(draw)?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .y_labels(stages.len() * 2 + 1)
            .y_label_formatter(&|y: &f64| {
                let i = y.floor() as usize;
                if (y - y.floor() - 0.5).abs() < 0.26 && i < stages.len() {
                    stages[stages.len() - 1 - i].to_string()
                } else {
                    String::new()
                }
            })
            .x_desc("milliseconds")
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(draw)?;
        let slot = 0.8 / series.len() as f64;
        for (k, (name, v)) in series.iter().enumerate() {
            let color = colors[k % colors.len()];
            let bars = v.iter().enumerate().filter_map(|(i, ms)| {
                let ms = (*ms)?;
                let top = (stages.len() - i) as f64 - 0.1 - slot * k as f64;
                Some(Rectangle::new(
                    [(min, top - slot * 0.9), (ms.max(min), top)],
                    color.filled(),
                ))
            });
            chart
                .draw_series(bars)
                .map_err(draw)?
                .label(name.as_str())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 14, y + 6)], color.filled())
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(draw)?;
        root.present().map_err(draw)?;
    }
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(&pixels, width, height, image::ExtendedColorType::Rgb8)
        .map_err(|e| fail(Box::new(e)))?;
    crate::json::write_atomic(path, &png)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_warm_up_repeats_the_work_until_its_time_has_passed_and_none_runs_it_once() {
        let mut calls = 0;
        let none = Sampling {
            runs: 1,
            warm_up: Duration::ZERO,
        };
        none.warm(|| {
            calls += 1;
            Ok(())
        })
        .unwrap();
        assert_eq!(calls, 1);

        let (mut calls, start) = (0, Instant::now());
        let some = Sampling {
            runs: 1,
            warm_up: Duration::from_millis(30),
        };
        some.warm(|| {
            calls += 1;
            std::thread::sleep(Duration::from_millis(4));
            Ok(())
        })
        .unwrap();
        assert!(start.elapsed() >= Duration::from_millis(30));
        // Each call takes at least 4 ms, so the eighth ends past 30 ms at the latest.
        assert!((2..=8).contains(&calls), "{calls}");
    }

    #[test]
    fn a_warm_up_stops_at_the_first_error() {
        let mut calls = 0;
        let sampling = Sampling {
            runs: 1,
            warm_up: Duration::from_secs(5),
        };
        let r = sampling.warm(|| {
            calls += 1;
            if calls == 3 {
                Err(Error::param("stage", "failed"))
            } else {
                Ok(())
            }
        });
        assert!(r.is_err());
        assert_eq!(calls, 3);
    }
}

//! One drive, end to end: frames (images, folders, videos, or the built-in drive) through a
//! [`FramePipeline`](crate::pipeline::FramePipeline) and a [`LaneJob`], one JSON line per frame, overlays and a summary.
//!
//! This is the job behind `birdseye run` and, per drive, behind `birdseye batch`: the CLI only
//! turns flags into [`DriveOptions`]. A bad frame gets an error record and the drive goes on;
//! the `stop` flag (SIGINT/SIGTERM in the CLI) finishes the frames in flight, writes the summary
//! and reports the drive as interrupted. Every results line is written and flushed whole, so an
//! interrupted drive leaves no half record.

use std::collections::VecDeque;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::camera::{CameraFile, Lens};
use crate::departure::{DepartureOptions, DepartureRecord, Warning};
use crate::error::{Error, Result};
use crate::frame::Rgba8;
use crate::imu::{ImuOptions, ImuTimeline};
use crate::lanes::{overlay, BevGeometry, LaneFinderConfig};
use crate::pipeline::drive_video::VideoWriter;
use crate::pipeline::fallback::{DeviceSwitch, FallbackPipeline};
use crate::pipeline::job::{failed_record, FrameRecord, LaneJob, LaneJobConfig};
use crate::pipeline::view::{birds_eye_homography, posed_camera};
use crate::pipeline::{Backend, EdgeConfig, FrameConfig, FrameOutput, FramePipeline};
use crate::scene::drive::{Drive, DriveScore};
use crate::scene::pose::{to_rows, RoadCamera, RoadRect};
use crate::source::{FrameFailure, FrameSource, SourceFrame};
use crate::stages::lane_features::LaneFeatureConfig;
use crate::stages::warp::{Border, WarpConfig};
use crate::vehicles::VehicleBoxes;

/// Bird's-eye resolution of a metric view when no size is given, metres a pixel.
const METRIC_VIEW_M_PER_PX: f64 = 0.025;
/// Widest paint stripe the lane features look for, metres.
const PAINT_MAX_M: f64 = 0.3;
/// Metres a bird's-eye pixel across and ahead with a plain homography and no scale given: the
/// Udacity trapezoid's (3.7 m over 640 px across, 30 m over 720 px ahead).
pub const DEFAULT_METRES_PER_PIXEL: [f64; 2] = [3.7 / 640.0, 30.0 / 720.0];
/// The road rectangle of a metric view when none is given (the built-in drive looks further).
pub const DEFAULT_ROAD: RoadRect = RoadRect {
    x0: -6.0,
    x1: 6.0,
    y0: 5.0,
    y1: 35.0,
};
const BUILTIN_ROAD: RoadRect = RoadRect {
    x0: -6.0,
    x1: 6.0,
    y0: 5.0,
    y1: 41.0,
};
/// Most frames on the GPU at once.
pub const MAX_IN_FLIGHT: usize = 64;

/// Where a drive's frames come from.
#[derive(Clone, Debug, PartialEq)]
pub enum DriveInput {
    /// The rendered built-in drive (a curve, a drift over a line, a vehicle ahead, its IMU),
    /// scored against its truth.
    Builtin,
    /// Images, folders of images, or videos (decoded with ffmpeg), in order.
    Files(Vec<PathBuf>),
}

/// Everything one drive needs; `birdseye run`'s flags, as data.
#[derive(Clone, Debug)]
pub struct DriveOptions {
    pub input: DriveInput,
    /// Source pixel to bird's-eye pixel, when given directly.
    pub homography: Option<[[f64; 3]; 3]>,
    /// camera.json or .yml: undistortion, and with a pose the metric view.
    pub camera: Option<PathBuf>,
    /// Road rectangle of the metric view.
    pub road: Option<RoadRect>,
    /// Bird's-eye size.
    pub size: Option<[u32; 2]>,
    /// Metres a bird's-eye pixel across and ahead, with a plain homography.
    pub metres_per_pixel: Option<[f64; 2]>,
    /// Gaussian blur size before Canny (odd; 1 disables).
    pub blur: u32,
    pub imu: Option<PathBuf>,
    pub imu_to_camera_deg: Option<[f64; 3]>,
    /// Frame rate for frame times.
    pub fps: Option<f64>,
    /// Frame times, one per line.
    pub timestamps: Option<PathBuf>,
    pub vehicles: Option<PathBuf>,
    pub half_width_m: f64,
    pub front_offset_m: f64,
    /// Frames skipped at the start, the most frames run, and the step.
    pub start: u64,
    pub frames: Option<u64>,
    pub every: u64,
    /// Overlays as PNG per frame.
    pub overlays: Option<PathBuf>,
    /// The overlays as one video (camera frame and bird's-eye view side by side), encoded by
    /// ffmpeg.
    pub video_out: Option<PathBuf>,
    /// Ignore the IMU (the built-in drive's, or `imu`): the calibrated pose on every frame.
    pub ignore_imu: bool,
    /// CPU backend: frames processed at once on this many threads (0: one per core; 1: one
    /// frame at a time). The results are the same bytes whatever the count.
    pub threads: usize,
    /// One JSON line per frame.
    pub results: Option<PathBuf>,
    /// The drive's summary as JSON.
    pub summary: Option<PathBuf>,
    /// Frames on the GPU at once, on each device queue.
    pub in_flight: usize,
    /// GPU device queues the frames go to in turn (`pipeline::gpu_queues`); the results are
    /// the same bytes whatever the count.
    pub queues: usize,
    /// Canny and Hough of the gray bird's-eye frame (the lanes use the colour features).
    pub edges: bool,
    /// IMU gaps are errors instead of held attitudes.
    pub strict: bool,
    /// Per-frame stage times in each record (`timings_ms`); off by default, so that the same
    /// input gives the same results file byte for byte.
    pub timings: bool,
}

impl Default for DriveOptions {
    fn default() -> Self {
        Self {
            input: DriveInput::Builtin,
            homography: None,
            camera: None,
            road: None,
            size: None,
            metres_per_pixel: None,
            blur: 5,
            imu: None,
            imu_to_camera_deg: None,
            fps: None,
            timestamps: None,
            vehicles: None,
            half_width_m: crate::departure::DEFAULT_HALF_WIDTH_M,
            front_offset_m: 1.5,
            start: 0,
            frames: None,
            every: 1,
            overlays: None,
            video_out: None,
            ignore_imu: false,
            threads: 0,
            results: None,
            summary: None,
            in_flight: 3,
            queues: 1,
            edges: true,
            strict: false,
            timings: false,
        }
    }
}

impl DriveOptions {
    /// The options' own bounds, checked before any file is opened.
    pub fn validate(&self) -> Result<()> {
        if self.every == 0 {
            return Err(Error::param("every", "must be at least 1"));
        }
        if self.in_flight == 0 || self.in_flight > MAX_IN_FLIGHT {
            return Err(Error::param(
                "in-flight",
                format!("{} (must be 1..={MAX_IN_FLIGHT})", self.in_flight),
            ));
        }
        if self.queues == 0 || self.queues > super::gpu_queues::MAX_QUEUES {
            return Err(Error::param(
                "queues",
                format!(
                    "{} (must be 1..={})",
                    self.queues,
                    super::gpu_queues::MAX_QUEUES
                ),
            ));
        }
        if self.queues * self.in_flight > MAX_IN_FLIGHT {
            // Each frame on the device holds its input and readback, and the fallback a copy.
            return Err(Error::param(
                "queues",
                format!(
                    "{} queues with {} frames in flight each: at most {MAX_IN_FLIGHT} frames on the GPU at once",
                    self.queues, self.in_flight
                ),
            ));
        }
        if self.threads > super::drive_threads::MAX_THREADS {
            return Err(Error::param(
                "threads",
                format!(
                    "{} (must be 0..={}; 0 is one per core)",
                    self.threads,
                    super::drive_threads::MAX_THREADS
                ),
            ));
        }
        if matches!(&self.input, DriveInput::Files(f) if f.is_empty()) {
            return Err(Error::param("input", "names no file"));
        }
        for (name, value) in [
            ("half-width", self.half_width_m),
            ("front-offset", self.front_offset_m),
        ] {
            if !value.is_finite() || !(0.0..=100.0).contains(&value) {
                return Err(Error::param(name, format!("{value} (must be 0..=100 m)")));
            }
        }
        Ok(())
    }
}

/// A frame that could not be processed, and why.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FailureRecord {
    pub index: u64,
    pub name: String,
    pub reason: String,
}

/// What a drive did: `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DriveSummary {
    pub backend: String,
    pub frames_ok: u64,
    pub frames_failed: u64,
    pub failures: Vec<FailureRecord>,
    pub departure_warning_frames: u64,
    pub frames_with_both_lines: u64,
    pub interrupted: bool,
    pub seconds: f64,
    pub frames_per_second: f64,
    /// Where the time went, per stage over the frames that finished (see [`StageTimes`]).
    #[serde(default)]
    pub stage_ms: Vec<StageTotal>,
    /// The built-in drive's errors against its truth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub builtin_score: Option<DriveScore>,
    /// One-line notes: assumptions made (a default scale), the input used.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
    /// The GPU was lost mid-batch and the CPU twins finished the drive (same results).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub device_switch: Option<DeviceSwitch>,
}

impl DriveSummary {
    /// The drive as a command's outcome: an error when it was interrupted, processed no frame,
    /// or (with `strict`) lost any frame.
    pub fn outcome(&self, strict: bool) -> Result<()> {
        if self.interrupted {
            return Err(Error::param(
                "run",
                "interrupted (the summary holds the frames done)",
            ));
        }
        if self.frames_ok == 0 {
            return Err(Error::param("input", "no frame could be processed"));
        }
        if strict && self.frames_failed > 0 {
            return Err(Error::param(
                "strict",
                format!("{} frames failed", self.frames_failed),
            ));
        }
        Ok(())
    }
}

/// What a drive tells its caller while it runs.
#[derive(Clone, Copy, Debug)]
pub enum DriveEvent<'a> {
    /// A one-line note (the input or scale assumed, the backend).
    Note(&'a str),
    /// A frame failed; the drive goes on.
    FrameFailed {
        index: u64,
        name: &'a str,
        reason: &'a str,
    },
    /// A frame's record is written.
    FrameDone { frames_ok: u64, elapsed_s: f64 },
}

type Frames = Box<dyn Iterator<Item = std::result::Result<SourceFrame, FrameFailure>>>;

/// The view of a drive: its warp, the lane geometry, and the posed camera if any.
struct View {
    warp: WarpConfig,
    geometry: BevGeometry,
    camera: Option<(RoadCamera, RoadRect)>,
    features: LaneFeatureConfig,
}

/// Runs one drive on `backend`. Setup errors (a camera file that does not load, an input that
/// does not exist) are returned; a frame's error is recorded and the drive goes on.
pub fn run_drive(
    options: &DriveOptions,
    backend: &Backend,
    stop: &AtomicBool,
    events: &mut dyn FnMut(DriveEvent),
) -> Result<DriveSummary> {
    options.validate()?;
    let mut notes = Vec::new();
    let mut note = |text: String, events: &mut dyn FnMut(DriveEvent)| {
        events(DriveEvent::Note(&text));
        notes.push(text);
    };
    let drive = match &options.input {
        DriveInput::Builtin => {
            note(
                "input: the built-in drive (give --input for your own footage)".into(),
                events,
            );
            Some(Drive::builtin()?)
        }
        DriveInput::Files(_) => None,
    };
    let inputs = match &options.input {
        DriveInput::Files(f) => f.as_slice(),
        DriveInput::Builtin => &[],
    };
    let camera_file = options
        .camera
        .as_deref()
        .map(CameraFile::load)
        .transpose()?;
    let lens = match (&camera_file, &options.camera, &drive) {
        (Some(file), Some(path), _) => Some(file.checked_lens(path)?),
        (None, _, Some(d)) => Some(d.camera.lens),
        _ => None,
    };
    let posed = match (&camera_file, &drive) {
        (Some(file), _) => posed_camera(file)?,
        (None, Some(d)) => Some(d.camera),
        _ => None,
    };
    let metric = options.homography.is_none() && posed.is_some();
    if !metric && options.metres_per_pixel.is_none() {
        let [mx, my] = DEFAULT_METRES_PER_PIXEL;
        note(
            format!("note: no --metres-per-pixel: assuming {mx:.5},{my:.5} (3.7 m over 640 px across, 30 m over 720 px ahead)"),
            events,
        );
    }

    let mut source: Frames = match &drive {
        Some(d) => builtin_frames(d.clone()),
        None => Box::new(FrameSource::open(inputs)?),
    };
    source = Box::new(selected(source, options));
    let times = frame_times(options, drive.as_ref(), inputs)?;
    let frame_time = |index: u64| -> Option<f64> {
        match (&times, options.fps) {
            (Some(t), _) => t.get(index as usize).copied(),
            (None, Some(fps)) => Some(index as f64 / fps),
            _ => None,
        }
    };
    if options.ignore_imu {
        note(
            "IMU ignored: the calibrated pose on every frame".into(),
            events,
        );
    }
    let imu_path = match (&options.imu, &drive) {
        _ if options.ignore_imu => None,
        (Some(p), _) => Some(p.clone()),
        (None, Some(d)) => {
            let dir = std::env::temp_dir().join(format!("birdseye-drive-{}", std::process::id()));
            std::fs::create_dir_all(&dir).map_err(|e| Error::write(&dir, e))?;
            let p = dir.join("imu.csv");
            d.write_imu_csv(&p)?;
            Some(p)
        }
        _ => None,
    };
    let vehicles = match (&options.vehicles, &drive) {
        (Some(p), _) => Some(VehicleBoxes::load(p)?),
        (None, Some(d)) => Some(builtin_vehicles(d)?),
        _ => None,
    };
    if let Some(dir) = &options.overlays {
        std::fs::create_dir_all(dir).map_err(|e| Error::write(dir, e))?;
    }
    let mut sink = RecordSink::create(options.results.as_deref())?;
    let mut video = VideoOut::new(options, drive.as_ref(), times.as_deref());
    let backend_name = backend.describe();
    note(format!("backend: {backend_name}"), events);

    // A lost GPU hands its frames in flight and the rest of the drive to the CPU twins.
    let mut state: Option<(FallbackPipeline, LaneJob, View)> = None;
    let mut tally = Tally::default();
    let mut in_flight_frames: VecDeque<Rgba8> = VecDeque::new();
    let started = Instant::now();
    let mut interrupted = false;

    let mut clock = StageClock::default();
    loop {
        let asked = Instant::now();
        let Some(item) = source.next() else {
            break;
        };
        let source_ms = ms_since(asked);
        if stop.load(Ordering::SeqCst) {
            interrupted = true;
            break;
        }
        let frame = match item {
            Ok(f) => f,
            Err(f) => {
                sink.failure(f.index, &f.name, &f.error, events)?;
                continue;
            }
        };
        if state.is_none() {
            let view = make_view(
                options,
                lens,
                posed,
                camera_file.as_ref(),
                drive.is_some(),
                [frame.image.width, frame.image.height],
            )?;
            let imu = match &imu_path {
                Some(p) => Some(ImuTimeline::open(
                    p,
                    ImuOptions {
                        strict: options.strict,
                        imu_to_camera_deg: options.imu_to_camera_deg.unwrap_or([0.0; 3]),
                        ..Default::default()
                    },
                )?),
                None => None,
            };
            let job = LaneJob::new(
                job_config(options, &view, &frame.image),
                imu,
                vehicles.clone(),
            )?;
            let config = frame_config(options, &view, &frame.image);
            let pipeline = match backend {
                // Frames across cores: no device to lose.
                Backend::Cpu if options.threads != 1 => FallbackPipeline::on_cpu(
                    FramePipeline::CpuFrames(super::drive_threads::CpuFrameWindow::new(
                        config.clone(),
                        options.threads,
                    )?),
                    config,
                ),
                _ => FallbackPipeline::new(backend, config, options.queues, options.in_flight)?,
            };
            state = Some((pipeline, job, view));
        }
        let Some((pipeline, job, view)) = state.as_mut() else {
            continue;
        };
        let warp = match job.prepare(frame.index, &frame.name, frame_time(frame.index)) {
            Ok(w) => w,
            Err(e) => {
                sink.failure(frame.index, &frame.name, &e, events)?;
                continue;
            }
        };
        let submitted = Instant::now();
        let submit = pipeline.submit(frame.index, &frame.image, Some(&warp));
        clock.submitted(frame.index, source_ms, ms_since(submitted));
        let outputs = match submit {
            Ok(o) => o,
            Err(e) => {
                job.forget(frame.index);
                sink.failure(frame.index, &frame.name, &e, events)?;
                continue;
            }
        };
        if draws_overlays(options) {
            in_flight_frames.push_back(frame.image);
        }
        for out in outputs {
            let image = in_flight_frames.pop_front();
            let switch_note = pipeline.take_switch_note(out.index);
            let frame = FinishedFrame {
                out: &out,
                image,
                switch_note,
                clock: &mut clock,
            };
            save_frame(options, job, view, frame, &mut sink, &mut tally, &mut video)?;
            events(DriveEvent::FrameDone {
                frames_ok: tally.ok,
                elapsed_s: started.elapsed().as_secs_f64(),
            });
        }
    }
    if let Some((pipeline, job, view)) = state.as_mut() {
        for out in pipeline.finish()? {
            let image = in_flight_frames.pop_front();
            let switch_note = pipeline.take_switch_note(out.index);
            let frame = FinishedFrame {
                out: &out,
                image,
                switch_note,
                clock: &mut clock,
            };
            save_frame(options, job, view, frame, &mut sink, &mut tally, &mut video)?;
        }
    }
    sink.finish()?;
    let device_switch = state.as_ref().and_then(|s| s.0.switch().cloned());
    if let Some(s) = &device_switch {
        note(
            format!(
                "the GPU ({}) was lost at frame {} ({}): the CPU twins finished the drive",
                s.from, s.first_cpu_frame, s.reason
            ),
            events,
        );
    }
    if let Some(frames) = video.finish()? {
        note(
            format!(
                "video: {frames} frames in {}",
                options
                    .video_out
                    .as_deref()
                    .unwrap_or(Path::new(""))
                    .display()
            ),
            events,
        );
    }
    let seconds = started.elapsed().as_secs_f64();
    let mut failures = sink.failures;
    failures.sort_by_key(|f| f.index);
    let summary = DriveSummary {
        backend: backend_name,
        frames_ok: tally.ok,
        frames_failed: failures.len() as u64,
        departure_warning_frames: tally.warning_frames,
        frames_with_both_lines: tally.both_lines,
        interrupted,
        seconds,
        frames_per_second: tally.ok as f64 / seconds.max(1e-9),
        stage_ms: clock.totals(),
        failures,
        builtin_score: drive.as_ref().map(|d| {
            let covered: Vec<usize> = selected(0..d.frame_count(), options).collect();
            d.score_frames(&tally.departures, &covered)
        }),
        notes,
        device_switch,
    };
    if let Some(path) = &options.summary {
        crate::json::write_json(path, &summary)?;
    }
    Ok(summary)
}

/// The items a run covers (`--start`, `--every`, `--frames`): its frames, or their indices.
fn selected<T>(items: impl Iterator<Item = T>, options: &DriveOptions) -> impl Iterator<Item = T> {
    items
        .skip(options.start as usize)
        .step_by(options.every as usize)
        .take(options.frames.map_or(usize::MAX, |n| n as usize))
}

// A failed frame carries its whole error to the frame's record; it is rare, and boxing it would
// only move the size into every other caller of `FrameSource`.
#[allow(clippy::result_large_err)]
fn builtin_frames(drive: Drive) -> Frames {
    Box::new((0..drive.frame_count()).map(move |k| {
        let name = format!("built-in#{k}");
        match drive.render_frame(k) {
            Ok(image) => Ok(SourceFrame {
                index: k as u64,
                name,
                image,
            }),
            Err(error) => Err(FrameFailure {
                index: k as u64,
                name,
                error,
            }),
        }
    }))
}

fn builtin_vehicles(drive: &Drive) -> Result<VehicleBoxes> {
    let mut text = Vec::new();
    for (frame, boxes) in drive.vehicle_boxes() {
        writeln!(
            text,
            "{}",
            serde_json::json!({"frame": frame, "boxes": boxes})
        )
        .map_err(|e| Error::write("vehicles", e))?;
    }
    VehicleBoxes::parse(&text[..], Path::new("built-in vehicles"))
}

/// Frame times: the built-in drive's clock, a timestamps file, `fps` (computed per frame), or
/// the video's own timestamps when an IMU needs them.
fn frame_times(
    options: &DriveOptions,
    drive: Option<&Drive>,
    inputs: &[PathBuf],
) -> Result<Option<Vec<f64>>> {
    if let Some(d) = drive {
        return Ok(Some((0..d.frame_count()).map(|k| d.time(k)).collect()));
    }
    if let Some(path) = &options.timestamps {
        return crate::imu::timestamps::read_file(path).map(Some);
    }
    if let Some(fps) = options.fps {
        crate::imu::timestamps::fps_time(fps, 0)?;
        return Ok(None);
    }
    if options.imu.is_some() && inputs.len() == 1 {
        return crate::imu::timestamps::from_video(&inputs[0]).map(Some);
    }
    Ok(None)
}

/// The drive's view, known once the first frame gives the frame size.
fn make_view(
    options: &DriveOptions,
    lens: Option<Lens>,
    posed: Option<RoadCamera>,
    camera_file: Option<&CameraFile>,
    builtin: bool,
    [frame_w, frame_h]: [u32; 2],
) -> Result<View> {
    if let (None, Some(camera)) = (options.homography, posed) {
        let road = options
            .road
            .unwrap_or(if builtin { BUILTIN_ROAD } else { DEFAULT_ROAD });
        road.validate()?;
        let [w, h] = options.size.unwrap_or([
            ((road.x1 - road.x0) / METRIC_VIEW_M_PER_PX).round() as u32,
            ((road.y1 - road.y0) / METRIC_VIEW_M_PER_PX).round() as u32,
        ]);
        let geometry = BevGeometry::from_road_rect(&road, w, h)?;
        let stripe = (PAINT_MAX_M / geometry.metres_per_px_x)
            .ceil()
            .clamp(4.0, 64.0) as u32;
        let homography = to_rows(&camera.birds_eye_homography(road, w, h)?);
        return Ok(View {
            warp: warp_config(homography, w, h, lens),
            geometry,
            camera: Some((camera, road)),
            features: LaneFeatureConfig::for_stripe_width(stripe)?,
        });
    }
    let homography =
        birds_eye_homography(options.homography, camera_file, DEFAULT_ROAD, options.size)?;
    let [w, h] = options.size.unwrap_or([frame_w, frame_h]);
    let [mx, my] = options.metres_per_pixel.unwrap_or(DEFAULT_METRES_PER_PIXEL);
    // The car's centre line: where the frame's bottom-centre pixel lands.
    let car_column = apply(&homography, frame_w as f64 / 2.0, frame_h as f64 - 1.0)
        .map_or(w as f64 / 2.0, |p| p[0]);
    Ok(View {
        warp: warp_config(homography, w, h, lens),
        geometry: BevGeometry::new(w, h, mx, my, car_column, h as f64 - 0.5)?,
        camera: None,
        features: LaneFeatureConfig::default(),
    })
}

fn frame_config(options: &DriveOptions, view: &View, frame: &Rgba8) -> FrameConfig {
    FrameConfig {
        src_width: frame.width,
        src_height: frame.height,
        warp: view.warp.clone(),
        blur_ksize: options.blur,
        blur_sigma: 0.0,
        read_back_bev: false,
        edges: options
            .edges
            .then(|| EdgeConfig::lanes(view.warp.out_height)),
        lanes: Some(view.features),
        read_back_bev_rgba: draws_overlays(options),
    }
}

fn job_config(options: &DriveOptions, view: &View, frame: &Rgba8) -> LaneJobConfig {
    LaneJobConfig {
        finder: LaneFinderConfig::default(),
        geometry: view.geometry,
        departure: DepartureOptions {
            half_width_m: options.half_width_m,
            ..Default::default()
        },
        camera: view.camera,
        warp: view.warp.clone(),
        frame_size: (frame.width, frame.height),
        front_offset_m: options.front_offset_m,
    }
}

fn warp_config(homography: [[f64; 3]; 3], w: u32, h: u32, lens: Option<Lens>) -> WarpConfig {
    WarpConfig {
        homography,
        out_width: w,
        out_height: h,
        border: Border::Constant([0, 0, 0, 255]),
        lens,
    }
}

fn apply(h: &[[f64; 3]; 3], x: f64, y: f64) -> Option<[f64; 2]> {
    let w = h[2][0] * x + h[2][1] * y + h[2][2];
    (w.abs() > 1e-12).then(|| {
        [
            (h[0][0] * x + h[0][1] * y + h[0][2]) / w,
            (h[1][0] * x + h[1][1] * y + h[1][2]) / w,
        ]
    })
}

/// Counts over the drive's frames, and the departure records the built-in score reads.
#[derive(Default)]
struct Tally {
    ok: u64,
    warning_frames: u64,
    both_lines: u64,
    departures: Vec<Option<DepartureRecord>>,
}

impl Tally {
    fn add(&mut self, index: u64, record: &FrameRecord) {
        self.ok += 1;
        if record.departure.warning != Warning::None {
            self.warning_frames += 1;
        }
        if record.lanes.left.is_some() && record.lanes.right.is_some() {
            self.both_lines += 1;
        }
        let index = index as usize;
        if self.departures.len() <= index {
            self.departures.resize(index + 1, None);
        }
        self.departures[index] = Some(departure_of(record));
    }
}

/// The departure measures a frame's record holds.
fn departure_of(record: &FrameRecord) -> DepartureRecord {
    DepartureRecord {
        t: record.t.unwrap_or(0.0),
        lane_width_held: false,
        lateral_speed_mps: None,
        curvature_per_m: None,
        lane_width_m: record.lane_width_m,
        lateral_offset_m: record.lateral_offset_m,
        left_m: record.departure.left_m,
        right_m: record.departure.right_m,
        time_to_crossing_s: record.departure.time_to_crossing_s,
        curvature_radius_m: record.curvature_radius_m,
        warning: record.departure.warning,
    }
}

/// The results file (one whole, flushed line a frame) and the failures seen.
struct RecordSink {
    results: Option<(PathBuf, std::io::BufWriter<std::fs::File>)>,
    failures: Vec<FailureRecord>,
}

impl RecordSink {
    fn create(path: Option<&Path>) -> Result<Self> {
        let results = match path {
            Some(path) => Some((
                path.to_path_buf(),
                std::io::BufWriter::new(
                    std::fs::File::create(path).map_err(|e| Error::write(path, e))?,
                ),
            )),
            None => None,
        };
        Ok(Self {
            results,
            failures: Vec::new(),
        })
    }

    fn line(&mut self, value: &impl Serialize) -> Result<()> {
        if let Some((path, file)) = &mut self.results {
            let line = serde_json::to_string(value).map_err(|e| Error::json(path.as_path(), e))?;
            // One whole line a frame, flushed: an interrupted drive leaves no half record.
            writeln!(file, "{line}")
                .and_then(|_| file.flush())
                .map_err(|e| Error::write(path.as_path(), e))?;
        }
        Ok(())
    }

    fn failure(
        &mut self,
        index: u64,
        name: &str,
        error: &Error,
        events: &mut dyn FnMut(DriveEvent),
    ) -> Result<()> {
        let reason = error.to_string();
        events(DriveEvent::FrameFailed {
            index,
            name,
            reason: &reason,
        });
        self.failures.push(FailureRecord {
            index,
            name: name.to_string(),
            reason,
        });
        self.line(&failed_record(index, name, error))
    }

    fn finish(&mut self) -> Result<()> {
        if let Some((path, file)) = &mut self.results {
            file.flush().map_err(|e| Error::write(path.as_path(), e))?;
        }
        Ok(())
    }
}

/// Whether frames are drawn on (PNG overlays or the video).
fn draws_overlays(options: &DriveOptions) -> bool {
    options.overlays.is_some() || options.video_out.is_some()
}

/// The `video_out` encoder, started at the first frame (when the overlay's size is known).
struct VideoOut {
    path: Option<PathBuf>,
    fps: f64,
    writer: Option<VideoWriter>,
}

impl VideoOut {
    /// The video's frame rate: `fps`, the built-in drive's, the frame times' mean step, or 25.
    fn new(options: &DriveOptions, drive: Option<&Drive>, times: Option<&[f64]>) -> Self {
        let from_times = times.and_then(|t| {
            let (first, last) = (t.first()?, t.last()?);
            let step = (last - first) / (t.len().saturating_sub(1).max(1)) as f64;
            (step > 0.0).then(|| 1.0 / step)
        });
        let fps = options
            .fps
            .or(drive.map(|d| d.spec.fps))
            .or(from_times)
            .filter(|f| f.is_finite() && *f > 0.0 && *f <= 1000.0)
            .unwrap_or(25.0);
        Self {
            path: options.video_out.clone(),
            fps,
            writer: None,
        }
    }

    fn write(&mut self, frame: &Rgba8) -> Result<()> {
        let Some(path) = &self.path else {
            return Ok(());
        };
        if self.writer.is_none() {
            self.writer = Some(VideoWriter::create(
                path,
                frame.width,
                frame.height,
                self.fps,
            )?);
        }
        match self.writer.as_mut() {
            Some(w) => w.write(frame),
            None => Ok(()),
        }
    }

    /// The frame count of a finished video (`None` without one).
    fn finish(&mut self) -> Result<Option<u64>> {
        self.writer.take().map(VideoWriter::finish).transpose()
    }
}

/// A frame whose output came back: the output, its camera image (when drawn on) and the note
/// of a device switch that this frame is the first of.
struct FinishedFrame<'a> {
    out: &'a FrameOutput,
    image: Option<Rgba8>,
    switch_note: Option<String>,
    clock: &'a mut StageClock,
}

/// One frame's stage times in milliseconds (`--timings`). `source`: reading (or rendering)
/// the frame; `pipeline`: the frame pipeline's submit call that took the frame in (on the CPU
/// the frame's pixel stages; on the GPU the upload and submission, plus the wait for the oldest
/// frame when all slots are busy); `lanes`: the lane fit, tracking and measures.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct StageTimes {
    pub source: f64,
    pub pipeline: f64,
    pub lanes: f64,
}

/// A stage's time over the frames that finished: median and total (milliseconds).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StageTotal {
    pub stage: String,
    pub frames: usize,
    pub median_ms: f64,
    pub total_ms: f64,
}

fn ms_since(start: Instant) -> f64 {
    start.elapsed().as_secs_f64() * 1e3
}

/// The stage times of the frames in flight (by index, in submission order) and of the
/// finished ones.
#[derive(Debug, Default)]
struct StageClock {
    in_flight: VecDeque<(u64, f64, f64)>,
    source: Vec<f64>,
    pipeline: Vec<f64>,
    lanes: Vec<f64>,
    overlays: Vec<f64>,
}

impl StageClock {
    fn submitted(&mut self, index: u64, source_ms: f64, pipeline_ms: f64) {
        self.in_flight.push_back((index, source_ms, pipeline_ms));
    }

    /// The source and pipeline times of frame `index` (frames come back in order; a frame
    /// whose submission failed never does).
    fn came_back(&mut self, index: u64) -> (f64, f64) {
        while let Some((i, source, pipeline)) = self.in_flight.pop_front() {
            if i == index {
                self.source.push(source);
                self.pipeline.push(pipeline);
                return (source, pipeline);
            }
        }
        (0.0, 0.0)
    }

    fn totals(&self) -> Vec<StageTotal> {
        [
            ("source", &self.source),
            ("pipeline", &self.pipeline),
            ("lanes", &self.lanes),
            ("overlays", &self.overlays),
        ]
        .into_iter()
        .filter(|(_, times)| !times.is_empty())
        .map(|(stage, times)| {
            let mut sorted = times.clone();
            sorted.sort_by(f64::total_cmp);
            StageTotal {
                stage: stage.to_string(),
                frames: sorted.len(),
                median_ms: sorted[sorted.len() / 2],
                total_ms: sorted.iter().sum(),
            }
        })
        .collect()
    }
}

/// A finished frame: its record, the tally, and its overlays.
fn save_frame(
    options: &DriveOptions,
    job: &mut LaneJob,
    view: &View,
    finished: FinishedFrame,
    sink: &mut RecordSink,
    tally: &mut Tally,
    video: &mut VideoOut,
) -> Result<()> {
    let FinishedFrame {
        out,
        image,
        switch_note,
        clock,
    } = finished;
    let (source, pipeline) = clock.came_back(out.index);
    let started = Instant::now();
    let (mut record, lanes) = job.record(out)?;
    let lanes_ms = ms_since(started);
    clock.lanes.push(lanes_ms);
    if options.timings {
        record.timings_ms = Some(StageTimes {
            source,
            pipeline,
            lanes: lanes_ms,
        });
    }
    record.warnings.extend(switch_note);
    tally.add(out.index, &record);
    sink.line(&record)?;
    let (Some(mut bev), Some(mut frame)) = (out.bev_rgba.clone(), image) else {
        return Ok(());
    };
    let started = Instant::now();
    overlay::draw_bev(&mut bev, &lanes, &out.lane_points);
    let bev_to_source = crate::stages::warp::invert_homography(&record.homography, "homography")?;
    overlay::draw_on_camera(
        &mut frame,
        &lanes,
        &bev_to_source,
        view.warp.out_height,
        view.warp.lens.as_ref(),
    );
    overlay::draw_measures(&mut frame, &departure_of(&record));
    if let Some(dir) = &options.overlays {
        // The two PNGs encoded side by side (an encode is most of an overlay's time).
        let (bev_saved, frame_saved) = rayon::join(
            || bev.save_rgb(&dir.join(format!("bev_{:06}.png", out.index))),
            || frame.save_rgb(&dir.join(format!("frame_{:06}.png", out.index))),
        );
        bev_saved?;
        frame_saved?;
    }
    if options.video_out.is_some() {
        video.write(&crate::overlay::side_by_side(&frame, &bev))?;
    }
    clock.overlays.push(ms_since(started));
    Ok(())
}

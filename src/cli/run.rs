//! `birdseye run`: the main job. Streams frames (images, folders, videos; the built-in drive
//! without `--input`) through `pipeline::FramePipeline` and `pipeline::job::LaneJob`, and writes
//! one JSON line per frame, overlays and a summary. A bad frame gets an error record and the
//! batch goes on; SIGINT/SIGTERM finish the frame in flight, write the summary and exit
//! non-zero.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use birdseye::camera::CameraFile;
use birdseye::departure::{DepartureOptions, DepartureRecord, Warning};
use birdseye::frame::Rgba8;
use birdseye::imu::{ImuOptions, ImuTimeline};
use birdseye::lanes::{overlay, BevGeometry, LaneFinderConfig};
use birdseye::pipeline::job::{failed_record, FrameRecord, LaneJob, LaneJobConfig};
use birdseye::pipeline::view::{birds_eye_homography, posed_camera};
use birdseye::pipeline::{EdgeConfig, FrameConfig, FrameOutput, FramePipeline};
use birdseye::scene::drive::Drive;
use birdseye::scene::pose::{to_rows, RoadCamera, RoadRect};
use birdseye::source::{FrameFailure, FrameSource, SourceFrame};
use birdseye::stages::lane_features::LaneFeatureConfig;
use birdseye::stages::warp::{Border, WarpConfig};
use birdseye::vehicles::VehicleBoxes;
use birdseye::{Error, Result};

use super::common::{parse_quad, parse_size, BackendArg, HomographyArg};

/// Bird's-eye resolution of a metric view when `--size` is not given, metres a pixel.
const METRIC_VIEW_M_PER_PX: f64 = 0.025;
/// Widest paint stripe the lane features look for, metres.
const PAINT_MAX_M: f64 = 0.3;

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
    /// Road rectangle x0,x1,y0,y1 in metres (x right, y ahead) of the metric bird's-eye view.
    #[arg(long, value_parser = parse_road)]
    pub road: Option<RoadRect>,
    /// Bird's-eye size WxH (default: 2.5 cm a pixel over the road rectangle, or the input
    /// frame's size with a plain homography).
    #[arg(long, value_parser = parse_size)]
    pub size: Option<[u32; 2]>,
    /// With a plain homography: metres a bird's-eye pixel across and ahead (default 3.7/640 and
    /// 30/720, the Udacity trapezoid's, said in one line).
    #[arg(long, value_parser = parse_pair)]
    pub metres_per_pixel: Option<[f64; 2]>,
    /// Gaussian blur of the gray bird's-eye frame before Canny (odd; 1 disables).
    #[arg(long, default_value_t = 5)]
    pub blur: u32,
    /// IMU CSV (`t,roll,pitch,yaw` degrees or `t,qw,qx,qy,qz`, with a header): the bird's-eye
    /// homography follows the attitude at each frame's time.
    #[arg(long)]
    pub imu: Option<PathBuf>,
    /// Fixed IMU-to-camera rotation roll,pitch,yaw in degrees.
    #[arg(long, value_parser = parse_triple)]
    pub imu_to_camera: Option<[f64; 3]>,
    /// Frame rate for frame times (default: the video's timestamps, via ffprobe, with --imu).
    #[arg(long, value_parser = super::common::positive_up_to(1000.0))]
    pub fps: Option<f64>,
    /// Frame times, one per line (seconds), instead of the video's or --fps.
    #[arg(long)]
    pub timestamps: Option<PathBuf>,
    /// Vehicles ahead, JSON Lines: {"frame": N, "boxes": [[x, y, w, h], ...]}.
    #[arg(long)]
    pub vehicles: Option<PathBuf>,
    /// Half the car's width, metres (departure distances are from the car's sides).
    #[arg(long, default_value_t = birdseye::departure::DEFAULT_HALF_WIDTH_M, value_parser = super::common::positive_up_to(10.0))]
    pub half_width: f64,
    /// From the camera to the car's front, metres (vehicle distances).
    #[arg(long, default_value_t = 1.5, value_parser = super::common::number_in(0.0, 1000.0))]
    pub front_offset: f64,
    /// Skip the first N frames.
    #[arg(long, default_value_t = 0)]
    pub start: u64,
    /// Run at most N frames.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub frames: Option<u64>,
    /// Take every Nth frame.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub every: u64,
    /// Overlays as PNG per frame: the lane area on the camera frame, and the colour bird's-eye
    /// view with windows and fits.
    #[arg(long, alias = "out")]
    pub overlays: Option<PathBuf>,
    /// The run summary (frames, failures, warnings, frames per second) as JSON.
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// One JSON line per frame.
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// Frames on the GPU at once (1 to 64).
    #[arg(long, default_value_t = 3, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=64))]
    pub in_flight: usize,
    /// Skip Canny and Hough of the gray bird's-eye frame (the lanes use the colour features).
    #[arg(long)]
    pub no_edges: bool,
    /// Fail (non-zero exit) when any frame failed, and on IMU gaps instead of holding.
    #[arg(long)]
    pub strict: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub backend: BackendArg,
}

#[derive(serde::Serialize)]
struct Summary {
    backend: String,
    frames_ok: u64,
    frames_failed: u64,
    failures: Vec<FailureRecord>,
    departure_warning_frames: u64,
    frames_with_both_lines: u64,
    interrupted: bool,
    seconds: f64,
    frames_per_second: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    builtin_score: Option<serde_json::Value>,
}

#[derive(serde::Serialize)]
struct FailureRecord {
    index: u64,
    name: String,
    reason: String,
}

type Frames = Box<dyn Iterator<Item = std::result::Result<SourceFrame, FrameFailure>>>;

/// The view of a run: its warp, the lane geometry, and the posed camera if any.
struct View {
    warp: WarpConfig,
    geometry: BevGeometry,
    camera: Option<(RoadCamera, RoadRect)>,
    features: LaneFeatureConfig,
}

/// A metric view's homography, lane geometry, lane-feature scale and size.
type MetricView = ([[f64; 3]; 3], BevGeometry, LaneFeatureConfig, [u32; 2]);

fn metric_view(camera: RoadCamera, road: RoadRect, size: Option<[u32; 2]>) -> Result<MetricView> {
    road.validate()?;
    let [w, h] = size.unwrap_or([
        ((road.x1 - road.x0) / METRIC_VIEW_M_PER_PX).round() as u32,
        ((road.y1 - road.y0) / METRIC_VIEW_M_PER_PX).round() as u32,
    ]);
    let geometry = BevGeometry::from_road_rect(&road, w, h)?;
    let stripe = (PAINT_MAX_M / geometry.metres_per_px_x)
        .ceil()
        .clamp(4.0, 64.0) as u32;
    let features = LaneFeatureConfig::for_stripe_width(stripe)?;
    Ok((
        to_rows(&camera.birds_eye_homography(road, w, h)?),
        geometry,
        features,
        [w, h],
    ))
}

#[allow(clippy::result_large_err)]
pub fn run(args: RunArgs) -> Result<()> {
    if args.every == 0 {
        return Err(Error::param("--every", "must be at least 1"));
    }
    if args.in_flight == 0 || args.in_flight > 64 {
        return Err(Error::param("--in-flight", "must be 1..=64"));
    }
    let drive = if args.input.is_empty() {
        eprintln!("input: the built-in drive (give --input for your own footage)");
        Some(Drive::builtin()?)
    } else {
        None
    };
    let camera_file = args.camera.as_deref().map(CameraFile::load).transpose()?;
    let lens = match (&camera_file, &args.camera, &drive) {
        (Some(file), Some(path), _) => Some(file.checked_lens(path)?),
        (None, _, Some(d)) => Some(d.camera.lens),
        _ => None,
    };
    let posed = match (&camera_file, &drive) {
        (Some(file), _) => posed_camera(file)?,
        (None, Some(d)) => Some(d.camera),
        _ => None,
    };
    let given = args.homography.given()?;
    // Known after the first frame: the frame size.
    let make_view = |frame_w: u32, frame_h: u32| -> Result<View> {
        match (given, posed) {
            (None, Some(camera)) => {
                let road = args.road.unwrap_or(if drive.is_some() {
                    RoadRect {
                        x0: -6.0,
                        x1: 6.0,
                        y0: 5.0,
                        y1: 41.0,
                    }
                } else {
                    RoadRect {
                        x0: -6.0,
                        x1: 6.0,
                        y0: 5.0,
                        y1: 35.0,
                    }
                });
                let (homography, geometry, features, [w, h]) =
                    metric_view(camera, road, args.size)?;
                Ok(View {
                    warp: warp_spec(homography, w, h, lens),
                    geometry,
                    camera: Some((camera, road)),
                    features,
                })
            }
            _ => {
                let homography = birds_eye_homography(
                    given,
                    camera_file.as_ref(),
                    RoadRect {
                        x0: -6.0,
                        x1: 6.0,
                        y0: 5.0,
                        y1: 35.0,
                    },
                    args.size,
                )?;
                let [w, h] = args.size.unwrap_or([frame_w, frame_h]);
                let [mx, my] = match args.metres_per_pixel {
                    Some(m) => m,
                    None => {
                        eprintln!("note: no --metres-per-pixel: assuming 0.00578,0.04167 (3.7 m over 640 px across, 30 m over 720 px ahead)");
                        [3.7 / 640.0, 30.0 / 720.0]
                    }
                };
                // The car's centre line: where the frame's bottom-centre pixel lands.
                let car_column = apply(&homography, frame_w as f64 / 2.0, frame_h as f64 - 1.0)
                    .map_or(w as f64 / 2.0, |p| p[0]);
                let geometry = BevGeometry::new(w, h, mx, my, car_column, h as f64 - 0.5)?;
                Ok(View {
                    warp: warp_spec(homography, w, h, lens),
                    geometry,
                    camera: None,
                    features: LaneFeatureConfig::default(),
                })
            }
        }
    };

    let mut source: Frames = match &drive {
        Some(d) => {
            let d = d.clone();
            Box::new((0..d.frame_count()).map(move |k| {
                d.render_frame(k)
                    .map(|image| SourceFrame {
                        index: k as u64,
                        name: format!("built-in#{k}"),
                        image,
                    })
                    .map_err(|error| FrameFailure {
                        index: k as u64,
                        name: format!("built-in#{k}"),
                        error,
                    })
            }))
        }
        None => Box::new(FrameSource::open(&args.input)?),
    };
    let every = args.every;
    let start = args.start;
    source = Box::new(
        source
            .skip(start as usize)
            .step_by(every as usize)
            .take(args.frames.map_or(usize::MAX, |n| n as usize)),
    );

    // Frame times: the drive's clock, a timestamps file, --fps, or the video's (with --imu).
    let times: Option<Vec<f64>> = if let Some(d) = &drive {
        Some((0..d.frame_count()).map(|k| d.time(k)).collect())
    } else if let Some(path) = &args.timestamps {
        Some(birdseye::imu::timestamps::read_file(path)?)
    } else if let Some(fps) = args.fps {
        birdseye::imu::timestamps::fps_time(fps, 0)?;
        None
    } else if args.imu.is_some() && args.input.len() == 1 {
        Some(birdseye::imu::timestamps::from_video(&args.input[0])?)
    } else {
        None
    };
    let frame_time = |index: u64| -> Option<f64> {
        match (&times, args.fps) {
            (Some(t), _) => t.get(index as usize).copied(),
            (None, Some(fps)) => Some(index as f64 / fps),
            _ => None,
        }
    };
    let imu_path = match (&args.imu, &drive) {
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
    let vehicles = match (&args.vehicles, &drive) {
        (Some(p), _) => Some(VehicleBoxes::load(p)?),
        (None, Some(d)) => {
            let mut text = Vec::new();
            for (frame, boxes) in d.vehicle_boxes() {
                writeln!(
                    text,
                    "{}",
                    serde_json::json!({"frame": frame, "boxes": boxes})
                )
                .map_err(|e| Error::write("vehicles", e))?;
            }
            Some(VehicleBoxes::parse(
                &text[..],
                Path::new("built-in vehicles"),
            )?)
        }
        _ => None,
    };

    if let Some(dir) = &args.overlays {
        std::fs::create_dir_all(dir).map_err(|e| Error::write(dir, e))?;
    }
    let mut results = match &args.results {
        Some(path) => Some((
            path.clone(),
            std::io::BufWriter::new(
                std::fs::File::create(path).map_err(|e| Error::write(path, e))?,
            ),
        )),
        None => None,
    };
    let backend = args.backend.backend()?;
    let backend_name = backend.describe();
    eprintln!("backend: {backend_name}");

    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        // A second handler cannot be installed (tests run `run` in one process): then Ctrl-C
        // keeps its default meaning.
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst));
    }

    let mut failures: Vec<FailureRecord> = Vec::new();
    let mut state: Option<(FramePipeline, LaneJob, View)> = None;
    let mut departures: Vec<Option<DepartureRecord>> = Vec::new();
    let mut stats = (0u64, 0u64, 0u64); // ok, warning frames, both lines
    let mut in_flight_frames: std::collections::VecDeque<Rgba8> = Default::default();
    let progress = (!args.quiet && std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .then(indicatif::ProgressBar::new_spinner);
    let started = Instant::now();
    let mut interrupted = false;

    for item in source.by_ref() {
        if stop.load(Ordering::SeqCst) {
            interrupted = true;
            break;
        }
        let frame = match item {
            Ok(f) => f,
            Err(f) => {
                record_failure(f.index, &f.name, &f.error, &mut failures, &mut results)?;
                continue;
            }
        };
        if state.is_none() {
            let view = make_view(frame.image.width, frame.image.height)?;
            let config = FrameConfig {
                src_width: frame.image.width,
                src_height: frame.image.height,
                warp: view.warp.clone(),
                blur_ksize: args.blur,
                blur_sigma: 0.0,
                read_back_bev: false,
                edges: (!args.no_edges).then(|| EdgeConfig::lanes(view.warp.out_height)),
                lanes: Some(view.features),
                read_back_bev_rgba: args.overlays.is_some(),
            };
            let job_config = LaneJobConfig {
                finder: LaneFinderConfig::default(),
                geometry: view.geometry,
                departure: DepartureOptions {
                    half_width_m: args.half_width,
                    ..Default::default()
                },
                camera: view.camera,
                warp: view.warp.clone(),
                frame_size: (frame.image.width, frame.image.height),
                front_offset_m: args.front_offset,
            };
            let imu = match &imu_path {
                Some(p) => Some(ImuTimeline::open(
                    p,
                    ImuOptions {
                        strict: args.strict,
                        imu_to_camera_deg: args.imu_to_camera.unwrap_or([0.0; 3]),
                        ..Default::default()
                    },
                )?),
                None => None,
            };
            let job = LaneJob::new(job_config, imu, vehicles.clone())?;
            let pipeline = FramePipeline::new(&backend, config, args.in_flight)?;
            state = Some((pipeline, job, view));
        }
        let Some((pipeline, job, view)) = state.as_mut() else {
            continue;
        };
        let t = frame_time(frame.index);
        let warp = match job.prepare(frame.index, &frame.name, t) {
            Ok(w) => w,
            Err(e) => {
                record_failure(frame.index, &frame.name, &e, &mut failures, &mut results)?;
                continue;
            }
        };
        let outputs = match pipeline.submit(frame.index, &frame.image, Some(&warp)) {
            Ok(o) => o,
            Err(e) => {
                job.forget(frame.index);
                record_failure(frame.index, &frame.name, &e, &mut failures, &mut results)?;
                continue;
            }
        };
        if args.overlays.is_some() {
            in_flight_frames.push_back(frame.image);
        }
        for out in outputs {
            let image = in_flight_frames.pop_front();
            save(
                &args,
                job,
                view,
                &out,
                image,
                &mut results,
                &mut departures,
                &mut stats,
            )?;
        }
        if let Some(p) = &progress {
            p.set_message(format!(
                "{} frames, {:.1} frames/s",
                stats.0,
                stats.0 as f64 / started.elapsed().as_secs_f64()
            ));
            p.tick();
        }
    }
    if let Some((pipeline, job, view)) = state.as_mut() {
        for out in pipeline.finish()? {
            let image = in_flight_frames.pop_front();
            save(
                &args,
                job,
                view,
                &out,
                image,
                &mut results,
                &mut departures,
                &mut stats,
            )?;
        }
    }
    if let Some(p) = progress {
        p.finish_and_clear();
    }
    if let Some((path, file)) = results.as_mut() {
        file.flush().map_err(|e| Error::write(path.as_path(), e))?;
    }
    let seconds = started.elapsed().as_secs_f64();
    failures.sort_by_key(|f| f.index);
    let builtin_score = drive.as_ref().map(|d| {
        let score = d.score(&departures);
        println!(
            "built-in drive against its truth: lateral offset error max {:.3} m (mean {:.3}), departure distance error max {:.3} m, curvature radius error max {:.1} % on {} curved frames, warnings {:?} against true crossings {:?} ({} frames off): {}",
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
        serde_json::to_value(&score).unwrap_or(serde_json::Value::Null)
    });
    let summary = Summary {
        backend: backend_name,
        frames_ok: stats.0,
        frames_failed: failures.len() as u64,
        departure_warning_frames: stats.1,
        frames_with_both_lines: stats.2,
        interrupted,
        seconds,
        frames_per_second: stats.0 as f64 / seconds.max(1e-9),
        failures,
        builtin_score,
    };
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
    if let Some(path) = &args.summary {
        birdseye::json::write_json(path, &summary)?;
    }
    if interrupted {
        return Err(Error::param(
            "run",
            "interrupted (the summary holds the frames done)",
        ));
    }
    if summary.frames_ok == 0 {
        return Err(Error::param("--input", "no frame could be processed"));
    }
    if args.strict && summary.frames_failed > 0 {
        return Err(Error::param(
            "--strict",
            format!("{} frames failed", summary.frames_failed),
        ));
    }
    Ok(())
}

fn warp_spec(
    homography: [[f64; 3]; 3],
    w: u32,
    h: u32,
    lens: Option<birdseye::camera::Lens>,
) -> WarpConfig {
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

type ResultsFile = Option<(PathBuf, std::io::BufWriter<std::fs::File>)>;

fn write_line(results: &mut ResultsFile, value: &impl serde::Serialize) -> Result<()> {
    if let Some((path, file)) = results {
        let line = serde_json::to_string(value).map_err(|e| Error::Json {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        // One whole line a frame, flushed: an interrupted run leaves no half record.
        writeln!(file, "{line}")
            .and_then(|_| file.flush())
            .map_err(|e| Error::write(path.as_path(), e))?;
    }
    Ok(())
}

fn record_failure(
    index: u64,
    name: &str,
    error: &Error,
    failures: &mut Vec<FailureRecord>,
    results: &mut ResultsFile,
) -> Result<()> {
    eprintln!("frame {index} ({name}): {error}");
    failures.push(FailureRecord {
        index,
        name: name.to_string(),
        reason: error.to_string(),
    });
    write_line(results, &failed_record(index, name, error))
}

#[allow(clippy::too_many_arguments)]
fn save(
    args: &RunArgs,
    job: &mut LaneJob,
    view: &View,
    out: &FrameOutput,
    image: Option<Rgba8>,
    results: &mut ResultsFile,
    departures: &mut Vec<Option<DepartureRecord>>,
    stats: &mut (u64, u64, u64),
) -> Result<()> {
    let (record, lanes): (FrameRecord, _) = job.record(out)?;
    stats.0 += 1;
    if record.departure.warning != Warning::None {
        stats.1 += 1;
    }
    if record.lanes.left.is_some() && record.lanes.right.is_some() {
        stats.2 += 1;
    }
    let index = out.index as usize;
    if departures.len() <= index {
        departures.resize(index + 1, None);
    }
    departures[index] = Some(DepartureRecord {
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
    });
    write_line(results, &record)?;
    if let (Some(dir), Some(mut bev)) = (&args.overlays, out.bev_rgba.clone()) {
        overlay::draw_bev(&mut bev, &lanes, &out.lane_points);
        bev.save_rgb(&dir.join(format!("bev_{:06}.png", out.index)))?;
        if let Some(mut frame) = image {
            let bev_to_source =
                birdseye::stages::warp::invert_homography(&record.homography, "homography")?;
            overlay::draw_on_source(&mut frame, &lanes, &bev_to_source, view.warp.out_height);
            frame.save_rgb(&dir.join(format!("frame_{:06}.png", out.index)))?;
        }
    }
    Ok(())
}

fn parse_road(s: &str) -> std::result::Result<RoadRect, String> {
    let [x0, x1, y0, y1] = parse_quad(s)?;
    Ok(RoadRect { x0, x1, y0, y1 })
}

fn parse_numbers<const N: usize>(s: &str) -> std::result::Result<[f64; N], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .map_err(|_| format!("bad number in {s:?}"))
        })
        .collect::<std::result::Result<_, _>>()?;
    let arr: [f64; N] = v
        .try_into()
        .map_err(|_| format!("expected {N} comma-separated numbers, got {s:?}"))?;
    if arr.iter().any(|x| !x.is_finite()) {
        return Err(format!("non-finite value in {s:?}"));
    }
    Ok(arr)
}

fn parse_pair(s: &str) -> std::result::Result<[f64; 2], String> {
    parse_numbers::<2>(s)
}

fn parse_triple(s: &str) -> std::result::Result<[f64; 3], String> {
    parse_numbers::<3>(s)
}

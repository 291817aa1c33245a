//! `birdseye run`: the batch job. Streams frames (images, folders, videos) through the
//! frame pipeline on the GPU (or its CPU twin), writes bird's-eye frames if asked, and ends
//! with a summary that names every frame that failed and why.

use std::path::{Path, PathBuf};
use std::time::Instant;

use birdseye::camera::CameraFile;
use birdseye::pipeline::view::birds_eye_homography;
use birdseye::pipeline::{EdgeConfig, FrameConfig, FrameOutput, FramePipeline};
use birdseye::scene::builtin;
use birdseye::scene::pose::RoadRect;
use birdseye::source::{FrameFailure, FrameSource, SourceFrame};
use birdseye::stages::warp::{Border, WarpSpec};
use birdseye::{Error, Result};

use super::common::{parse_quad, parse_size, BackendArg, HomographyArg};

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Images, folders of images, or videos (decoded with ffmpeg), in order. Without it: the
    /// built-in frame (a rendered road scene with a known camera), with its lens and
    /// bird's-eye homography unless given.
    #[arg(long, num_args = 1..)]
    pub input: Vec<PathBuf>,
    /// How many frames of the built-in input to run.
    #[arg(long, default_value_t = 30)]
    pub builtin_frames: u64,
    /// Source pixel to bird's-eye pixel.
    #[command(flatten)]
    pub homography: HomographyArg,
    /// camera.json: undistort in the same pass as the warp.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Road rectangle x0,x1,y0,y1 in metres (x right, y ahead) for a metric bird's-eye view
    /// from a camera file with a pose (roll_deg, tilt_deg, pan_deg, height_m), when no
    /// homography is given.
    #[arg(long, value_parser = parse_road, default_value = "-6,6,5,35", allow_hyphen_values = true)]
    pub road: RoadRect,
    /// Bird's-eye size WxH (default: the input frame's).
    #[arg(long, value_parser = parse_size)]
    pub size: Option<[u32; 2]>,
    /// Gaussian blur of the bird's-eye frame (odd; 1 disables).
    #[arg(long, default_value_t = 5)]
    pub blur: u32,
    /// Write each bird's-eye frame as DIR/bev_NNNNNN.png.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the run summary (frames, failures, timing) as JSON.
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// Frames on the GPU at once.
    #[arg(long, default_value_t = 3)]
    pub in_flight: usize,
    /// Skip the edges, lines and lane-base histogram of the bird's-eye frames.
    #[arg(long)]
    pub no_edges: bool,
    /// Write one JSON line per frame (edge count, lane bases, strongest lines) to this file.
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// Fail (non-zero exit) when any frame failed.
    #[arg(long)]
    pub strict: bool,
    #[command(flatten)]
    pub backend: BackendArg,
}

#[derive(serde::Serialize)]
struct Summary {
    backend: String,
    frames_ok: u64,
    frames_failed: u64,
    failures: Vec<FailureRecord>,
    seconds: f64,
    frames_per_second: f64,
}

#[derive(serde::Serialize)]
struct FailureRecord {
    index: u64,
    name: String,
    reason: String,
}

// The frame source yields `Result<SourceFrame, FrameFailure>` by value: a failure carries the
// frame's error to the summary, once per bad frame, so its size does not matter.
#[allow(clippy::result_large_err)]
pub fn run(args: RunArgs) -> Result<()> {
    let builtin = args.input.is_empty();
    let mut source: Box<dyn Iterator<Item = std::result::Result<SourceFrame, FrameFailure>>> =
        if builtin {
            eprintln!(
                "input: the built-in road frame, {} times (give --input for your own footage)",
                args.builtin_frames
            );
            let image = builtin::frame()?;
            Box::new((0..args.builtin_frames).map(move |index| {
                Ok(SourceFrame {
                    index,
                    name: "built-in".into(),
                    image: image.clone(),
                })
            }))
        } else {
            Box::new(FrameSource::open(&args.input)?)
        };
    let given = args.homography.given()?;
    let camera_file = args.camera.as_deref().map(CameraFile::load).transpose()?;
    let homography = if builtin && given.is_none() && camera_file.is_none() {
        let [w, h] = args.size.unwrap_or([builtin::WIDTH, builtin::HEIGHT]);
        builtin::bev_homography(w, h)?
    } else {
        birds_eye_homography(given, camera_file.as_ref(), args.road, args.size)?
    };
    let lens = match &camera_file {
        Some(file) => Some(file.lens()?),
        None if builtin => Some(builtin::lens()?),
        None => None,
    };
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let mut results = match &args.results {
        Some(path) => Some((
            path.clone(),
            std::io::BufWriter::new(std::fs::File::create(path).map_err(|e| Error::io(path, e))?),
        )),
        None => None,
    };
    let backend = args.backend.backend()?;
    let backend_name = backend.describe();
    eprintln!("backend: {backend_name}");

    let mut failures: Vec<FailureRecord> = Vec::new();
    let mut frames_ok = 0u64;
    let mut engine: Option<FramePipeline> = None;
    let started = Instant::now();
    let record_failure = |f: FrameFailure, failures: &mut Vec<FailureRecord>| {
        eprintln!("frame {} ({}): {}", f.index, f.name, f.error);
        failures.push(FailureRecord {
            index: f.index,
            name: f.name,
            reason: f.error.to_string(),
        });
    };

    for item in source.by_ref() {
        let frame = match item {
            Ok(f) => f,
            Err(f) => {
                record_failure(f, &mut failures);
                continue;
            }
        };
        if engine.is_none() {
            let [w, h] = args.size.unwrap_or([frame.image.width, frame.image.height]);
            let config = FrameConfig {
                src_width: frame.image.width,
                src_height: frame.image.height,
                warp: WarpSpec {
                    homography,
                    out_width: w,
                    out_height: h,
                    border: Border::Constant([0, 0, 0, 255]),
                    lens,
                },
                blur_ksize: args.blur,
                blur_sigma: 0.0,
                read_back_bev: args.out.is_some(),
                edges: (!args.no_edges).then(|| EdgeConfig::lanes(h)),
                lanes: None,
                read_back_bev_rgba: false,
            };
            engine = Some(FramePipeline::new(&backend, config, args.in_flight)?);
        }
        let Some(engine) = engine.as_mut() else {
            continue;
        };
        let outputs = match engine.submit(frame.index, &frame.image, None) {
            Ok(o) => o,
            Err(error) => {
                record_failure(
                    FrameFailure {
                        index: frame.index,
                        name: frame.name,
                        error,
                    },
                    &mut failures,
                );
                continue;
            }
        };
        for out in outputs {
            frames_ok += 1;
            save_output(args.out.as_deref(), &mut results, &out)?;
        }
    }
    if let Some(engine) = engine.as_mut() {
        for out in engine.finish()? {
            frames_ok += 1;
            save_output(args.out.as_deref(), &mut results, &out)?;
        }
    }
    if let Some((path, file)) = results.as_mut() {
        use std::io::Write;
        file.flush().map_err(|e| Error::io(path.as_path(), e))?;
    }
    let seconds = started.elapsed().as_secs_f64();
    failures.sort_by_key(|f| f.index);
    let summary = Summary {
        backend: backend_name,
        frames_ok,
        frames_failed: failures.len() as u64,
        seconds,
        frames_per_second: frames_ok as f64 / seconds.max(1e-9),
        failures,
    };
    println!(
        "processed {} frames in {:.2} s ({:.1} frames/s); {} failed",
        summary.frames_ok, summary.seconds, summary.frames_per_second, summary.frames_failed
    );
    for f in &summary.failures {
        println!("  failed frame {} ({}): {}", f.index, f.name, f.reason);
    }
    if let Some(path) = &args.summary {
        birdseye::json::write_json(path, &summary)?;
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

type ResultsFile = Option<(PathBuf, std::io::BufWriter<std::fs::File>)>;

/// One line of `--results`: the frame's small outputs.
#[derive(serde::Serialize)]
struct FrameRecord<'a> {
    index: u64,
    edge_count: u32,
    /// Bird's-eye columns of the histogram's strongest left and right peaks (lane bases).
    lane_bases: [Option<usize>; 2],
    lines: &'a [birdseye::stages::hough::HoughLine],
}

fn save_output(dir: Option<&Path>, results: &mut ResultsFile, out: &FrameOutput) -> Result<()> {
    if let (Some(dir), Some(bev)) = (dir, &out.bev) {
        bev.save(&dir.join(format!("bev_{:06}.png", out.index)))?;
    }
    if let Some((path, file)) = results {
        use std::io::Write;
        let record = FrameRecord {
            index: out.index,
            edge_count: out.edge_count,
            lane_bases: out.lane_bases(),
            lines: &out.lines[..out.lines.len().min(8)],
        };
        let line = serde_json::to_string(&record).map_err(|e| Error::Json {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        writeln!(file, "{line}").map_err(|e| Error::io(path.as_path(), e))?;
    }
    Ok(())
}

fn parse_road(s: &str) -> std::result::Result<RoadRect, String> {
    let [x0, x1, y0, y1] = parse_quad(s)?;
    Ok(RoadRect { x0, x1, y0, y1 })
}

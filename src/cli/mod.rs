//! The `birdseye` command line. Each command's arguments and handler live in the module of its
//! area (image stages, lines, calibration, scene); this file only dispatches.

mod batch;
mod bench;
mod calibrate;
mod common;
mod image_ops;
mod lines;
mod run;
mod scene;

use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "birdseye",
    version,
    about = "Calibrated bird's-eye views and lane measurements from road camera footage, on the GPU with CPU twins"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
#[allow(clippy::large_enum_variant)] // parsed once per process
pub enum Command {
    /// The batch job: frames -> gray -> undistort + bird's-eye warp -> blur -> edges, lines and
    /// lane-base histogram, on the GPU.
    Run(run::RunArgs),
    /// A shard of a manifest of drives (Slurm, Kubernetes, AWS Batch arrays), resumable:
    /// each drive into OUT/<id>/ like `run`, complete drives skipped.
    Batch(batch::BatchArgs),
    /// The fleet summary of a batch's output folder against its manifest.
    Merge(batch::MergeArgs),
    /// Time every stage on the CPU twin and the GPU side by side (medians).
    Bench(bench::BenchArgs),
    /// List every GPU adapter found and the one birdseye would use.
    Info(image_ops::InfoArgs),
    /// RGB(A) to 8-bit gray with OpenCV's weights.
    Gray(image_ops::GrayArgs),
    /// Metric measurements on the road: lane departure, distance to the vehicle ahead.
    Measure(scene::MeasureArgs),
    /// Render a synthetic road scene (or sequence with IMU CSV) with its ground truth.
    Synth(scene::SynthArgs),
    /// Gaussian blur like cv2.GaussianBlur.
    Blur(image_ops::BlurArgs),
    /// Perspective (bird's-eye) warp, optionally undistorting in the same pass.
    Warp(image_ops::WarpArgs),
    /// Canny edge map like cv2.Canny (after a Gaussian blur unless --blur 0).
    Edges(lines::EdgesArgs),
    /// Hough lines (cv2.HoughLines) and segments (cv2.HoughLinesP) to JSON, with an overlay.
    Lines(lines::LinesArgs),
    /// Camera calibration: chessboard intrinsics, stereo, vanishing points of the scene.
    Calibrate(calibrate::CalibrateArgs),
    /// Homography from point pairs or from two photos of one chessboard.
    Homography(calibrate::HomographyArgs),
}

pub fn run(cli: Cli) -> birdseye::Result<()> {
    match cli.command {
        Command::Run(a) => run::run(a),
        Command::Batch(a) => batch::batch(a),
        Command::Merge(a) => batch::merge(a),
        Command::Bench(a) => bench::bench(a),
        Command::Info(a) => image_ops::info(a),
        Command::Gray(a) => image_ops::gray(a),
        Command::Measure(a) => scene::measure(a),
        Command::Synth(a) => scene::synth(a),
        Command::Blur(a) => image_ops::blur(a),
        Command::Warp(a) => image_ops::warp(a),
        Command::Edges(a) => lines::edges(a),
        Command::Lines(a) => lines::lines(a),
        Command::Calibrate(a) => calibrate::calibrate(a),
        Command::Homography(a) => calibrate::homography(a),
    }
}

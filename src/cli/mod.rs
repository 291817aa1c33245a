//! The `birdseye` command line. Each command's arguments and handler live in the module of its
//! area (image stages, lines, calibration, scene); this file only dispatches.

mod calibrate;
mod common;
mod image_ops;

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
pub enum Command {
    /// List every GPU adapter found and the one birdseye would use.
    Info(image_ops::InfoArgs),
    /// RGB(A) to 8-bit gray with OpenCV's weights.
    Gray(image_ops::GrayArgs),
    /// Camera calibration: chessboard intrinsics, stereo.
    Calibrate(calibrate::CalibrateArgs),
    /// Homography from point pairs or from two photos of one chessboard.
    Homography(calibrate::HomographyArgs),
}

pub fn run(cli: Cli) -> birdseye::Result<()> {
    match cli.command {
        Command::Info(a) => image_ops::info(a),
        Command::Gray(a) => image_ops::gray(a),
        Command::Calibrate(a) => calibrate::calibrate(a),
        Command::Homography(a) => calibrate::homography(a),
    }
}

//! The `birdseye` command line. Each command's arguments and handler live in the module of its
//! area (image stages, lines, calibration, scene); this file only dispatches.

mod batch;
mod bench;
mod calibrate;
mod common;
mod drive_flags;
mod image_ops;
mod lines;
mod run;
mod scene;

use std::any::TypeId;
use std::ffi::OsString;

use clap::{Arg, CommandFactory, FromArgMatches, Parser, Subcommand};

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

/// Parses the process's arguments (see [`parse_from`]).
pub fn parse() -> Cli {
    parse_from(std::env::args_os())
}

/// Parses `args` (program name first) with two things clap does not do by itself:
/// - every flag that takes numbers takes a plain negative one (`--roll-deg -2`); without
///   `allow_negative_numbers` clap reads `-2` as a short flag. Set here on every argument whose
///   value type is a number or a tuple of numbers, so a new flag cannot forget it. Unlike
///   `allow_hyphen_values` it never takes the next flag (`--roll-deg --frames 3` is "a value
///   is required", not "invalid number '--frames'").
/// - a comma list whose first number is negative (`--src -5,3`, `--road -6,6,5,35`) is a
///   value: clap would read it as the short flags `-5,3`, and its hint (`-- -5,3`) does not
///   work for an option. Such a token cannot be a flag (no flag is a digit), so it is passed
///   with a leading space, which the list parsers trim.
pub fn parse_from<I, T>(args: I) -> Cli
where
    I: IntoIterator<Item = T>,
    T: Into<OsString>,
{
    let mut command = command();
    let args = args.into_iter().map(|a| negative_list_as_value(a.into()));
    let result = command
        .try_get_matches_from_mut(args)
        .and_then(|matches| Cli::from_arg_matches(&matches));
    match result {
        Ok(cli) => cli,
        Err(e) => e.format(&mut command).exit(),
    }
}

/// The command tree with negative numbers allowed on every number flag.
pub fn command() -> clap::Command {
    numbers_may_be_negative(Cli::command())
}

fn numbers_may_be_negative(command: clap::Command) -> clap::Command {
    command
        .mut_args(|arg| {
            if takes_numbers(&arg) {
                arg.allow_negative_numbers(true)
            } else {
                arg
            }
        })
        .mut_subcommands(numbers_may_be_negative)
}

/// Whether the argument's values are numbers or comma lists of numbers.
pub fn takes_numbers(arg: &Arg) -> bool {
    if !arg.get_action().takes_values() {
        return false;
    }
    let value = arg.get_value_parser().type_id();
    [
        TypeId::of::<f64>(),
        TypeId::of::<f32>(),
        TypeId::of::<u8>(),
        TypeId::of::<u16>(),
        TypeId::of::<u32>(),
        TypeId::of::<u64>(),
        TypeId::of::<usize>(),
        TypeId::of::<i32>(),
        TypeId::of::<i64>(),
        TypeId::of::<[f64; 2]>(),
        TypeId::of::<[f64; 3]>(),
        TypeId::of::<[f64; 4]>(),
        TypeId::of::<[u32; 2]>(),
        TypeId::of::<birdseye::scene::pose::RoadRect>(),
    ]
    .iter()
    .any(|t| value == *t)
}

/// `-5,3` -> ` -5,3` (see [`parse_from`]); anything else unchanged.
fn negative_list_as_value(arg: OsString) -> OsString {
    match arg.to_str() {
        Some(s) if is_negative_number_list(s) => OsString::from(format!(" {s}")),
        _ => arg,
    }
}

fn is_negative_number_list(s: &str) -> bool {
    s.contains(',')
        && s.strip_prefix('-')
            .is_some_and(|rest| rest.starts_with(|c: char| c.is_ascii_digit() || c == '.'))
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

#[cfg(test)]
mod tests {
    use super::*;

    fn number_flags_without_negatives(command: &clap::Command, out: &mut Vec<String>) {
        for arg in command.get_arguments() {
            if takes_numbers(arg) && !arg.is_allow_negative_numbers_set() {
                out.push(format!("{} --{}", command.get_name(), arg.get_id()));
            }
        }
        for sub in command.get_subcommands() {
            number_flags_without_negatives(sub, out);
        }
    }

    #[test]
    fn every_number_flag_takes_a_negative_number() {
        let mut command = command();
        command.build();
        let mut missing = Vec::new();
        number_flags_without_negatives(&command, &mut missing);
        assert!(missing.is_empty(), "{missing:?}");
        // And the check sees them: synth alone has more than ten number flags.
        let synth = command.find_subcommand("synth").unwrap();
        assert!(synth.get_arguments().filter(|a| takes_numbers(a)).count() > 10);
    }

    #[test]
    fn negative_lists_are_values_and_flags_stay_flags() {
        for s in ["-5,3", "-0.5,2", "-.5,-2", "-1e3,4,5,6", "-5,x"] {
            assert!(is_negative_number_list(s), "{s}");
        }
        for s in ["-o", "--src", "-5", "5,3", "-x,3", "--5,3", "-"] {
            assert!(!is_negative_number_list(s), "{s}");
        }
    }
}

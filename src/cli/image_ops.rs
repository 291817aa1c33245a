//! `info`, `gray`, `blur`, `warp`: the image stages one at a time.

use std::path::PathBuf;

use birdseye::camera::CameraFile;
use birdseye::frame::{Gray8, Rgba8};
use birdseye::gpu;
use birdseye::pipeline::Backend;
use birdseye::stages::warp::{Border, WarpConfig};
use birdseye::{Error, Result};

use super::common::{parse_size, BackendArg, HomographyArg};

#[derive(clap::Args, Debug)]
pub struct InfoArgs {
    #[command(flatten)]
    pub backend: BackendArg,
}

pub fn info(args: InfoArgs) -> Result<()> {
    let adapters = gpu::list_adapters();
    if adapters.is_empty() {
        println!("adapters: none found");
    } else {
        println!("adapters:");
        for a in &adapters {
            println!("  {a}");
        }
    }
    match args.backend.backend()? {
        Backend::Gpu(ctx) => println!("using: {}", ctx.adapter),
        Backend::Cpu => println!("using: CPU twins"),
    }
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct GrayArgs {
    #[arg(long)]
    pub input: PathBuf,
    #[arg(long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub backend: BackendArg,
}

pub fn gray(args: GrayArgs) -> Result<()> {
    let img = Rgba8::load(&args.input)?;
    args.backend.backend()?.gray(&img)?.save(&args.output)
}

#[derive(clap::Args, Debug)]
pub struct BlurArgs {
    #[arg(long)]
    pub input: PathBuf,
    #[arg(long)]
    pub output: PathBuf,
    /// Kernel size (odd, 1..=15).
    #[arg(long, default_value_t = 5)]
    pub ksize: u32,
    /// Gaussian sigma; 0 derives it from ksize as OpenCV does.
    #[arg(long, default_value_t = 0.0, value_parser = super::common::number_in(0.0, 1000.0))]
    pub sigma: f64,
    #[command(flatten)]
    pub backend: BackendArg,
}

pub fn blur(args: BlurArgs) -> Result<()> {
    // Validate before touching the GPU, so a bad kernel is reported the same on both paths.
    birdseye::stages::blur::BlurConfig::gaussian(args.ksize, args.sigma)?;
    let img = Gray8::load(&args.input)?;
    args.backend
        .backend()?
        .blur(&img, args.ksize, args.sigma)?
        .save(&args.output)
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BorderArg {
    Constant,
    Replicate,
}

#[derive(clap::Args, Debug)]
pub struct WarpArgs {
    #[arg(long)]
    pub input: PathBuf,
    #[arg(long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub homography: HomographyArg,
    /// Output size WxH (default: the input's).
    #[arg(long, value_parser = parse_size)]
    pub size: Option<[u32; 2]>,
    /// camera.json of the source: undistort in the same pass.
    #[arg(long)]
    pub camera: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = BorderArg::Constant)]
    pub border: BorderArg,
    /// Border value for --border constant (gray level, or R,G,B).
    #[arg(long, default_value = "0")]
    pub border_value: String,
    /// Warp as gray (8-bit) instead of colour.
    #[arg(long)]
    pub gray: bool,
    #[command(flatten)]
    pub backend: BackendArg,
}

fn parse_border(arg: BorderArg, value: &str) -> Result<Border> {
    if arg == BorderArg::Replicate {
        return Ok(Border::Replicate);
    }
    let parts: std::result::Result<Vec<u8>, _> =
        value.split(',').map(|p| p.trim().parse::<u8>()).collect();
    match parts.as_deref() {
        Ok([v]) => Ok(Border::Constant([*v, *v, *v, 255])),
        Ok([r, g, b]) => Ok(Border::Constant([*r, *g, *b, 255])),
        _ => Err(Error::param(
            "--border-value",
            format!("{value:?} (expected a level 0..255 or R,G,B)"),
        )),
    }
}

pub fn warp(args: WarpArgs) -> Result<()> {
    // With only a camera file, the warp is the pure undistortion (identity homography).
    let homography = match (args.homography.given()?, &args.camera) {
        (Some(h), _) => h,
        (None, Some(_)) => [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        (None, None) => args.homography.resolve()?,
    };
    let lens = match &args.camera {
        Some(path) => Some(CameraFile::load(path)?.checked_lens(path)?),
        None => None,
    };
    let border = parse_border(args.border, &args.border_value)?;
    let img = Rgba8::load(&args.input)?;
    let [out_width, out_height] = args.size.unwrap_or([img.width, img.height]);
    let spec = WarpConfig {
        homography,
        out_width,
        out_height,
        border,
        lens,
    };
    // Validate on the host first: the same error whatever the backend.
    spec.uniform(img.width, img.height, !args.gray)?;
    let backend = args.backend.backend()?;
    if args.gray {
        let gray = Backend::Cpu.gray(&img)?;
        backend.warp_gray(&gray, &spec)?.save(&args.output)
    } else {
        backend.warp_rgba(&img, &spec)?.save_rgb(&args.output)
    }
}

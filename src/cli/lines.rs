//! `edges` and `lines`: Canny edge maps, Hough lines and segments, with a JSON report and an
//! optional overlay.

use std::path::PathBuf;

use birdseye::frame::{Gray8, Rgba8};
use birdseye::pipeline::LinesConfig;
use birdseye::stages::canny::CannyConfig;
use birdseye::stages::edge_list::Roi;
use birdseye::stages::hough::{HoughConfig, HoughLine, GPU_MAX_LINES};
use birdseye::stages::segments::{Segment, SegmentConfig};
use birdseye::Result;

use super::common::{parse_point, BackendArg};
#[derive(clap::Args, Debug, Clone)]
pub struct EdgeArgs {
    /// Lower hysteresis threshold.
    #[arg(long, default_value_t = 50.0)]
    pub low: f32,
    /// Upper hysteresis threshold.
    #[arg(long, default_value_t = 150.0)]
    pub high: f32,
    /// Gaussian kernel size applied before Canny (odd; 0 for none).
    #[arg(long, default_value_t = 5)]
    pub blur: u32,
    /// L2 gradient magnitude instead of OpenCV's default L1.
    #[arg(long)]
    pub l2: bool,
}

impl EdgeArgs {
    fn params(&self) -> Result<CannyConfig> {
        let p = CannyConfig {
            low: self.low,
            high: self.high,
            l2: self.l2,
        };
        p.integer_thresholds()?;
        if self.blur > 0 {
            birdseye::stages::blur::BlurConfig::gaussian(self.blur, 0.0)?;
        }
        Ok(p)
    }
}

#[derive(clap::Args, Debug)]
pub struct EdgesArgs {
    #[arg(long)]
    pub input: PathBuf,
    #[arg(long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub edge: EdgeArgs,
    #[command(flatten)]
    pub backend: BackendArg,
}

pub fn edges(args: EdgesArgs) -> Result<()> {
    let params = args.edge.params()?;
    let img = Gray8::load(&args.input)?;
    args.backend
        .backend()?
        .edges(&img, args.edge.blur, &params)?
        .save(&args.output)
}

#[derive(clap::Args, Debug)]
pub struct LinesArgs {
    #[arg(long)]
    pub input: PathBuf,
    /// The input is already an edge map (any non-zero pixel is an edge).
    #[arg(long)]
    pub edges_input: bool,
    #[command(flatten)]
    pub edge: EdgeArgs,
    /// Distance resolution (pixels).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub rho: f32,
    /// Angle resolution (degrees).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub theta_deg: f32,
    /// A line needs more votes than this.
    #[arg(long, default_value_t = 100)]
    pub threshold: u32,
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub min_theta_deg: f32,
    #[arg(long, default_value_t = 180.0, allow_negative_numbers = true)]
    pub max_theta_deg: f32,
    /// Most lines reported (strongest first).
    #[arg(long, default_value_t = GPU_MAX_LINES)]
    pub max_lines: usize,
    /// Also find segments like cv2.HoughLinesP (with the same rho, theta and threshold).
    #[arg(long)]
    pub segments: bool,
    #[arg(long, default_value_t = 50.0, allow_negative_numbers = true)]
    pub min_length: f32,
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    pub max_gap: f32,
    /// Region of interest: polygon vertices `x,y x,y x,y ...` (votes only inside).
    #[arg(long, num_args = 3.., value_parser = parse_point)]
    pub roi: Option<Vec<[f64; 2]>>,
    #[arg(long)]
    pub json: PathBuf,
    /// Image with the lines (red) and segments (green) drawn on the input.
    #[arg(long)]
    pub overlay: Option<PathBuf>,
    #[command(flatten)]
    pub backend: BackendArg,
}

#[derive(serde::Serialize)]
struct LinesReport {
    lines: Vec<HoughLine>,
    segments: Vec<Segment>,
}

pub fn lines(args: LinesArgs) -> Result<()> {
    let deg = std::f32::consts::PI / 180.0;
    let hough_params = HoughConfig {
        rho: args.rho,
        theta: args.theta_deg * deg,
        threshold: args.threshold,
        min_theta: args.min_theta_deg * deg,
        max_theta: args.max_theta_deg * deg,
        max_lines: args.max_lines,
    };
    let seg_params = SegmentConfig {
        hough: hough_params,
        min_length: args.min_length,
        max_gap: args.max_gap,
    };
    seg_params.check()?;
    let canny_params = args.edge.params()?;
    let img = Gray8::load(&args.input)?;
    let roi = match &args.roi {
        Some(v) => Some(Roi::polygon(img.width, img.height, v)?),
        None => None,
    };
    let config = LinesConfig {
        edges_input: args.edges_input,
        blur_ksize: args.edge.blur,
        canny: canny_params,
        hough: hough_params,
        segments: args.segments.then_some(seg_params),
        roi,
    };
    let (lines, segs) = args.backend.backend()?.lines(&img, &config)?;
    println!("{} lines, {} segments", lines.len(), segs.len());
    if let Some(path) = &args.overlay {
        let mut base = if args.edges_input {
            Rgba8::from_gray(&img)
        } else {
            Rgba8::load(&args.input)?
        };
        birdseye::overlay::draw_lines(&mut base, &lines, &segs);
        base.save_rgb(path)?;
    }
    birdseye::json::write_json(
        &args.json,
        &LinesReport {
            lines,
            segments: segs,
        },
    )
}

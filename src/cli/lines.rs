//! `edges` and `lines`: Canny edge maps, Hough lines and segments, with a JSON report and an
//! optional overlay.

use std::path::PathBuf;

use birdseye::frame::{Gray8, Rgba8};
use birdseye::gpu::{GpuContext, GpuImage, PixelFormat};
use birdseye::stages::canny::CannyParams;
use birdseye::stages::edge_list::Roi;
use birdseye::stages::hough::{HoughLine, HoughParams};
use birdseye::stages::segments::{Segment, SegmentParams};
use birdseye::stages::{blur, canny, edge_list, hough, segments};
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
    fn params(&self) -> Result<CannyParams> {
        let p = CannyParams {
            low: self.low,
            high: self.high,
            l2: self.l2,
        };
        p.integer_thresholds()?;
        if self.blur > 0 {
            blur::Kernel::gaussian(self.blur, 0.0)?;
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
    let out = match args.backend.context()? {
        Some(ctx) => {
            let edges = gpu_edges(&ctx, &img, args.edge.blur, &params)?;
            edges.download_gray(&ctx)?
        }
        None => cpu_edges(&img, args.edge.blur, &params)?,
    };
    out.save(&args.output)
}

fn cpu_edges(img: &Gray8, ksize: u32, params: &CannyParams) -> Result<Gray8> {
    if ksize > 1 {
        canny::cpu::canny(&blur::cpu::gaussian_blur(img, ksize, 0.0)?, params)
    } else {
        canny::cpu::canny(img, params)
    }
}

/// Blur and Canny with every intermediate on the device; the edge map stays there too.
fn gpu_edges(ctx: &GpuContext, img: &Gray8, ksize: u32, params: &CannyParams) -> Result<GpuImage> {
    let src = GpuImage::upload_gray(ctx, "edges input", img)?;
    let edges = GpuImage::new(ctx, "edges", PixelFormat::Gray8, img.width, img.height)?;
    let stage = canny::gpu::CannyStage::new(ctx);
    if ksize > 1 {
        let kernel = blur::Kernel::gaussian(ksize, 0.0)?;
        let blurred = GpuImage::new(ctx, "blurred", PixelFormat::Gray8, img.width, img.height)?;
        let blur_stage = blur::gpu::BlurStage::new(ctx);
        let b = blur_stage.bind(ctx, &src, &blurred, &kernel)?;
        ctx.run_pass("blur", |pass| blur_stage.record(pass, &b));
        let binding = stage.bind(ctx, &blurred, &edges, params)?;
        stage.run(ctx, &binding)?;
    } else {
        let binding = stage.bind(ctx, &src, &edges, params)?;
        stage.run(ctx, &binding)?;
    }
    Ok(edges)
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
    #[arg(long, default_value_t = hough::gpu::GPU_MAX_LINES)]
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
    let hough_params = HoughParams {
        rho: args.rho,
        theta: args.theta_deg * deg,
        threshold: args.threshold,
        min_theta: args.min_theta_deg * deg,
        max_theta: args.max_theta_deg * deg,
        max_lines: args.max_lines,
    };
    let seg_params = SegmentParams {
        hough: hough_params,
        min_length: args.min_length,
        max_gap: args.max_gap,
    };
    seg_params.check()?;
    let canny_params = args.edge.params()?;
    let img = Gray8::load(&args.input)?;
    hough::HoughGrid::new(img.width, img.height, &hough_params)?;
    let roi = match &args.roi {
        Some(v) => Some(Roi::polygon(img.width, img.height, v)?),
        None => None,
    };
    let (lines, segs) = match args.backend.context()? {
        Some(ctx) => {
            let edges = if args.edges_input {
                GpuImage::upload_gray(&ctx, "edges", &img)?
            } else {
                gpu_edges(&ctx, &img, args.edge.blur, &canny_params)?
            };
            let list_stage = edge_list::gpu::EdgeListStage::new(&ctx);
            let list = list_stage.bind(&ctx, &edges, roi.as_ref())?;
            list_stage.run(&ctx, &list);
            let stage = hough::gpu::HoughStage::new(&ctx);
            let binding = stage.bind(&ctx, &list, img.width, img.height, &hough_params)?;
            ctx.run_pass("hough", |pass| stage.record(pass, &binding));
            let lines = binding.read_lines(&ctx)?;
            let segs = if args.segments {
                segments::gpu::segments_from_list(&ctx, &list, img.width, img.height, &seg_params)?
            } else {
                Vec::new()
            };
            (lines, segs)
        }
        None => {
            let edges = if args.edges_input {
                img.clone()
            } else {
                cpu_edges(&img, args.edge.blur, &canny_params)?
            };
            let points = edge_list::cpu::edge_points(&edges, roi.as_ref())?;
            let grid = hough::HoughGrid::new(img.width, img.height, &hough_params)?;
            let accum = hough::cpu::accumulate(&grid, &points);
            let lines = hough::cpu::lines(&grid, &accum, hough_params.threshold, args.max_lines);
            let segs = if args.segments {
                segments::cpu::segments_from_points(img.width, img.height, &points, &seg_params)?
            } else {
                Vec::new()
            };
            (lines, segs)
        }
    };
    println!("{} lines, {} segments", lines.len(), segs.len());
    if let Some(path) = &args.overlay {
        let base = if args.edges_input {
            Rgba8::from_gray(&img)
        } else {
            Rgba8::load(&args.input)?
        };
        overlay(base, &lines, &segs).save_rgb(path)?;
    }
    birdseye::json::write_json(
        &args.json,
        &LinesReport {
            lines,
            segments: segs,
        },
    )
}

fn overlay(mut img: Rgba8, lines: &[HoughLine], segs: &[Segment]) -> Rgba8 {
    let reach = (img.width + img.height) as f32;
    for l in lines {
        let (s, c) = l.theta.sin_cos();
        let (x0, y0) = (l.rho * c, l.rho * s);
        let a = (x0 - reach * s, y0 + reach * c);
        let b = (x0 + reach * s, y0 - reach * c);
        draw(&mut img, a, b, [255, 0, 0]);
    }
    for s in segs {
        draw(&mut img, (s.x1, s.y1), (s.x2, s.y2), [0, 255, 0]);
    }
    img
}

/// A one-pixel line, clipped to the image.
fn draw(img: &mut Rgba8, a: (f32, f32), b: (f32, f32), rgb: [u8; 3]) {
    let steps = (b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil().max(1.0) as usize;
    let (w, h) = (img.width as i64, img.height as i64);
    for i in 0..=steps {
        let t = i as f32 / steps as f32;
        let x = (a.0 + t * (b.0 - a.0)).round() as i64;
        let y = (a.1 + t * (b.1 - a.1)).round() as i64;
        if x >= 0 && y >= 0 && x < w && y < h {
            let o = 4 * (y * w + x) as usize;
            img.data[o..o + 3].copy_from_slice(&rgb);
        }
    }
}

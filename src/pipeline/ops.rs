//! One-shot operations on a [`Backend`]: one image in, one result out, the backend chosen by the
//! caller once. Each validates its parameters on the host first, so a bad parameter gives the
//! same error on both backends; on the GPU the intermediates stay on the device.

use super::Backend;
use crate::error::Result;
use crate::frame::{Gray8, Rgba8};
use crate::gpu::{GpuContext, GpuImage, PixelFormat};
use crate::stages::blur::BlurConfig;
use crate::stages::canny::CannyConfig;
use crate::stages::edge_list::Roi;
use crate::stages::hough::{HoughConfig, HoughGrid, HoughLine};
use crate::stages::segments::{Segment, SegmentConfig};
use crate::stages::warp::WarpConfig;
use crate::stages::{blur, canny, edge_list, gray, hough, segments, warp};

/// What [`Backend::lines`] runs: edges (unless the input is an edge map), Hough lines, and
/// optionally segments, inside an optional region of interest.
#[derive(Clone, Debug)]
pub struct LinesConfig {
    /// The input is already an edge map (any non-zero pixel is an edge).
    pub edges_input: bool,
    /// Gaussian kernel size before Canny (0 or 1: none).
    pub blur_ksize: u32,
    pub canny: CannyConfig,
    pub hough: HoughConfig,
    /// Also find segments like `cv2.HoughLinesP` (with `hough`'s rho, theta and threshold).
    pub segments: Option<SegmentConfig>,
    pub roi: Option<Roi>,
}

/// The blur before Canny: none for ksize 0 or 1.
fn pre_blur(ksize: u32) -> Result<Option<BlurConfig>> {
    (ksize > 1)
        .then(|| BlurConfig::gaussian(ksize, 0.0))
        .transpose()
}

impl Backend {
    /// RGBA to gray with OpenCV's weights.
    pub fn gray(&self, img: &Rgba8) -> Result<Gray8> {
        img.check()?;
        match self {
            Backend::Cpu => Ok(gray::cpu::gray(img)),
            Backend::Gpu(ctx) => gray::gpu::gray(ctx, img),
        }
    }

    /// Gaussian blur like `cv2.GaussianBlur`.
    pub fn blur(&self, img: &Gray8, ksize: u32, sigma: f64) -> Result<Gray8> {
        img.check()?;
        let kernel = BlurConfig::gaussian(ksize, sigma)?;
        match self {
            Backend::Cpu => Ok(blur::cpu::blur_with_kernel(img, &kernel)),
            Backend::Gpu(ctx) => blur::gpu::gaussian_blur(ctx, img, ksize, sigma),
        }
    }

    /// Perspective warp (and undistortion, with a lens) of a gray image.
    pub fn warp_gray(&self, img: &Gray8, spec: &WarpConfig) -> Result<Gray8> {
        img.check()?;
        spec.uniform(img.width, img.height, false)?;
        match self {
            Backend::Cpu => warp::cpu::warp_gray(img, spec),
            Backend::Gpu(ctx) => warp::gpu::warp_gray(ctx, img, spec),
        }
    }

    /// Perspective warp (and undistortion, with a lens) of an RGBA image.
    pub fn warp_rgba(&self, img: &Rgba8, spec: &WarpConfig) -> Result<Rgba8> {
        img.check()?;
        spec.uniform(img.width, img.height, true)?;
        match self {
            Backend::Cpu => warp::cpu::warp_rgba(img, spec),
            Backend::Gpu(ctx) => warp::gpu::warp_rgba(ctx, img, spec),
        }
    }

    /// Canny edge map like `cv2.Canny`, after a Gaussian blur of `blur_ksize` (0 or 1: none).
    pub fn edges(&self, img: &Gray8, blur_ksize: u32, params: &CannyConfig) -> Result<Gray8> {
        img.check()?;
        params.integer_thresholds()?;
        let kernel = pre_blur(blur_ksize)?;
        match self {
            Backend::Cpu => cpu_edges(img, kernel.as_ref(), params),
            Backend::Gpu(ctx) => gpu_edges(ctx, img, kernel.as_ref(), params)?.download_gray(ctx),
        }
    }

    /// Hough lines (strongest first) and, if asked, segments.
    pub fn lines(
        &self,
        img: &Gray8,
        config: &LinesConfig,
    ) -> Result<(Vec<HoughLine>, Vec<Segment>)> {
        img.check()?;
        let grid = HoughGrid::new(img.width, img.height, &config.hough)?;
        if let Some(s) = &config.segments {
            s.check()?;
        }
        if let Some(roi) = &config.roi {
            roi.check(img.width, img.height)?;
        }
        let kernel = pre_blur(config.blur_ksize)?;
        config.canny.integer_thresholds()?;
        match self {
            Backend::Cpu => {
                let edges = if config.edges_input {
                    img.clone()
                } else {
                    cpu_edges(img, kernel.as_ref(), &config.canny)?
                };
                let points = edge_list::cpu::edge_points(&edges, config.roi.as_ref())?;
                let accum = hough::cpu::accumulate(&grid, &points);
                let lines = hough::cpu::lines(
                    &grid,
                    &accum,
                    config.hough.threshold,
                    config.hough.max_lines,
                );
                let segs = match &config.segments {
                    Some(s) => {
                        segments::cpu::segments_from_points(img.width, img.height, &points, s)?
                    }
                    None => Vec::new(),
                };
                Ok((lines, segs))
            }
            Backend::Gpu(ctx) => {
                let edges = if config.edges_input {
                    GpuImage::upload_gray(ctx, "edges", img)?
                } else {
                    gpu_edges(ctx, img, kernel.as_ref(), &config.canny)?
                };
                let list_stage = edge_list::gpu::EdgeListStage::new(ctx);
                let list = list_stage.bind(ctx, &edges, config.roi.as_ref())?;
                list_stage.run(ctx, &list);
                let stage = hough::gpu::HoughStage::new(ctx);
                let binding = stage.bind(ctx, &list, img.width, img.height, &config.hough)?;
                ctx.run_pass("hough", |pass| stage.record(pass, &binding));
                let lines = binding.read_lines(ctx)?;
                let segs = match &config.segments {
                    Some(s) => {
                        segments::gpu::segments_from_list(ctx, &list, img.width, img.height, s)?
                    }
                    None => Vec::new(),
                };
                Ok((lines, segs))
            }
        }
    }
}

fn cpu_edges(img: &Gray8, kernel: Option<&BlurConfig>, params: &CannyConfig) -> Result<Gray8> {
    match kernel {
        Some(k) => canny::cpu::canny(&blur::cpu::blur_with_kernel(img, k), params),
        None => canny::cpu::canny(img, params),
    }
}

/// Blur and Canny with every intermediate on the device; the edge map stays there too.
fn gpu_edges(
    ctx: &GpuContext,
    img: &Gray8,
    kernel: Option<&BlurConfig>,
    params: &CannyConfig,
) -> Result<GpuImage> {
    let src = GpuImage::upload_gray(ctx, "edges input", img)?;
    let edges = GpuImage::new(ctx, "edges", PixelFormat::Gray8, img.width, img.height)?;
    let stage = canny::gpu::CannyStage::new(ctx);
    match kernel {
        Some(kernel) => {
            let blurred = GpuImage::new(ctx, "blurred", PixelFormat::Gray8, img.width, img.height)?;
            let blur_stage = blur::gpu::BlurStage::new(ctx);
            let b = blur_stage.bind(ctx, &src, &blurred, kernel)?;
            ctx.run_pass("blur", |pass| blur_stage.record(pass, &b));
            let binding = stage.bind(ctx, &blurred, &edges, params)?;
            stage.run(ctx, &binding)?;
        }
        None => {
            let binding = stage.bind(ctx, &src, &edges, params)?;
            stage.run(ctx, &binding)?;
        }
    }
    Ok(edges)
}

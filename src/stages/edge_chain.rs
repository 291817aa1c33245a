//! The edges-and-lines chain of one frame size, resident on the GPU: gray frame -> blur ->
//! Canny -> edge list (optional region of interest) -> Hough peaks, plus the column histogram
//! of the edges. Per frame only the peaks, the histogram and a few counters come back
//! ([`ChainOutput::readback_bytes`]), never an image.

use crate::error::Result;
use crate::frame::Gray8;
use crate::gpu::{GpuContext, GpuImage, PixelFormat};
use crate::stages::blur::gpu::{BlurBinding, BlurStage};
use crate::stages::blur::Kernel;
use crate::stages::canny::gpu::{CannyBinding, CannyStage};
use crate::stages::canny::CannyParams;
use crate::stages::edge_list::gpu::{EdgeListBinding, EdgeListStage};
use crate::stages::edge_list::Roi;
use crate::stages::histogram::gpu::{HistogramBinding, HistogramStage};
use crate::stages::histogram::HistogramParams;
use crate::stages::hough::gpu::{HoughBinding, HoughStage};
use crate::stages::hough::{HoughLine, HoughParams};

#[derive(Clone, Debug)]
pub struct ChainParams {
    /// Gaussian kernel size applied first (0 or 1: none).
    pub blur: u32,
    pub canny: CannyParams,
    pub hough: HoughParams,
    pub histogram: HistogramParams,
    pub roi: Option<Roi>,
}

#[derive(Clone, Debug)]
pub struct ChainOutput {
    pub lines: Vec<HoughLine>,
    pub histogram: Vec<u32>,
    /// Edge pixels listed (inside the region of interest).
    pub edge_count: u32,
    pub hysteresis_rounds: u32,
    /// Bytes read back from the device for this frame.
    pub readback_bytes: u64,
}

pub struct EdgeChain {
    width: u32,
    height: u32,
    input: GpuImage,
    blurred: Option<(BlurStage, BlurBinding, GpuImage)>,
    canny: CannyStage,
    canny_binding: CannyBinding,
    pub edges: GpuImage,
    list_stage: EdgeListStage,
    pub list: EdgeListBinding,
    hough: HoughStage,
    hough_binding: HoughBinding,
    histogram: HistogramStage,
    histogram_binding: HistogramBinding,
}

impl EdgeChain {
    pub fn new(ctx: &GpuContext, width: u32, height: u32, p: &ChainParams) -> Result<Self> {
        crate::frame::check_size(width, height)?;
        let input = GpuImage::new(ctx, "chain input", PixelFormat::Gray8, width, height)?;
        let blurred = if p.blur > 1 {
            let kernel = Kernel::gaussian(p.blur, 0.0)?;
            let stage = BlurStage::new(ctx);
            let out = GpuImage::new(ctx, "chain blurred", PixelFormat::Gray8, width, height)?;
            let binding = stage.bind(ctx, &input, &out, &kernel)?;
            Some((stage, binding, out))
        } else {
            None
        };
        let canny = CannyStage::new(ctx);
        let edges = GpuImage::new(ctx, "chain edges", PixelFormat::Gray8, width, height)?;
        let canny_src = blurred.as_ref().map_or(&input, |b| &b.2);
        let canny_binding = canny.bind(ctx, canny_src, &edges, &p.canny)?;
        let list_stage = EdgeListStage::new(ctx);
        let list = list_stage.bind(ctx, &edges, p.roi.as_ref())?;
        let hough = HoughStage::new(ctx);
        let hough_binding = hough.bind(ctx, &list, width, height, &p.hough)?;
        let histogram = HistogramStage::new(ctx);
        let histogram_binding = histogram.bind(ctx, &edges, &p.histogram)?;
        Ok(Self {
            width,
            height,
            input,
            blurred,
            canny,
            canny_binding,
            edges,
            list_stage,
            list,
            hough,
            hough_binding,
            histogram,
            histogram_binding,
        })
    }

    /// Runs one frame through the chain.
    pub fn process(&self, ctx: &GpuContext, frame: &Gray8) -> Result<ChainOutput> {
        self.input.write_gray(ctx, frame)?;
        if let Some((stage, binding, _)) = &self.blurred {
            ctx.run_pass("chain blur", |pass| stage.record(pass, binding));
        }
        let rounds = self.canny.run(ctx, &self.canny_binding)?;
        self.list_stage.run(ctx, &self.list);
        ctx.run_pass("chain hough + histogram", |pass| {
            self.hough.record(pass, &self.hough_binding);
            self.histogram.record(pass, &self.histogram_binding);
        });
        let lines = self.hough_binding.read_lines(ctx)?;
        let histogram = self.histogram_binding.read(ctx)?;
        let edge_count = self.list.read_count(ctx)?;
        Ok(ChainOutput {
            lines,
            histogram,
            edge_count,
            hysteresis_rounds: rounds,
            readback_bytes: 4 * rounds as u64
                + self.hough_binding.readback_bytes()
                + self.histogram_binding.readback_bytes()
                + 4,
        })
    }

    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }
}

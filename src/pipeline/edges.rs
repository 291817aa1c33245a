//! The edges-and-lines stages of a frame on the GPU: Canny -> edge list -> Hough peaks, and the
//! column histogram of the edges. [`EdgeStages`] holds the pipelines, built once per pipeline
//! object; [`EdgeBindings`] ties them to one frame slot's buffers. Everything is recorded into
//! the frame's own pass, and the small results are copied into the slot's [`Readback`] in the
//! frame's own submission: per frame, one wait and one map, never an image.

use super::EdgeConfig;
use crate::error::Result;
use crate::gpu::{GpuContext, GpuImage, PixelFormat, Readback};
use crate::stages::canny::gpu::{CannyBinding, CannyStage, HysteresisStatus, STATUS_BYTES};
use crate::stages::edge_list::gpu::{EdgeListBinding, EdgeListStage};
use crate::stages::histogram::gpu::{HistogramBinding, HistogramStage};
use crate::stages::hough::gpu::{HoughBinding, HoughStage};
use crate::stages::hough::HoughLine;

#[derive(Debug)]
pub struct EdgeStages {
    canny: CannyStage,
    list: EdgeListStage,
    hough: HoughStage,
    histogram: HistogramStage,
}

/// One slot's edge buffers and bindings, reading the gray image `src`.
#[derive(Debug)]
pub struct EdgeBindings {
    canny: CannyBinding,
    pub edges: GpuImage,
    pub list: EdgeListBinding,
    hough: HoughBinding,
    histogram: HistogramBinding,
    /// Where this slot's results start in its readback buffer.
    offset: u64,
}

/// The small results of one frame's edge stages.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeResults {
    pub lines: Vec<HoughLine>,
    pub histogram: Vec<u32>,
    pub edge_count: u32,
    pub hysteresis: HysteresisStatus,
}

impl EdgeStages {
    pub fn new(ctx: &GpuContext) -> Self {
        Self {
            canny: CannyStage::new(ctx),
            list: EdgeListStage::new(ctx),
            hough: HoughStage::new(ctx),
            histogram: HistogramStage::new(ctx),
        }
    }

    /// Buffers and bindings for one slot whose gray input is `src`; the results go to
    /// `offset..offset + readback_bytes` of the slot's readback.
    pub fn bind(
        &self,
        ctx: &GpuContext,
        src: &GpuImage,
        config: &EdgeConfig,
        offset: u64,
    ) -> Result<EdgeBindings> {
        let (width, height) = (src.width, src.height);
        let edges = GpuImage::new(ctx, "edges", PixelFormat::Gray8, width, height)?;
        let mut canny = self.canny.bind(ctx, src, &edges, &config.canny)?;
        let list = self.list.bind(ctx, &edges, config.roi.as_ref())?;
        // Canny's last kernel lists the edges as it writes them: no edge-list pass.
        self.canny.list_edges(ctx, &mut canny, &list);
        let hough = self.hough.bind(ctx, &list, width, height, &config.hough)?;
        let histogram = self.histogram.bind(ctx, &edges, &config.histogram)?;
        Ok(EdgeBindings {
            canny,
            edges,
            list,
            hough,
            histogram,
            offset,
        })
    }

    /// Clears what a frame accumulates; outside any pass, before [`Self::record`].
    pub fn reset(&self, encoder: &mut wgpu::CommandEncoder, b: &EdgeBindings) {
        self.list.reset(encoder, &b.list);
        self.hough.reset(encoder, &b.hough);
    }

    pub fn record(&self, pass: &mut wgpu::ComputePass<'_>, b: &EdgeBindings) {
        self.record_passes(pass, b, 1);
    }

    /// [`Self::record`] with `passes` passes' worth of hysteresis dispatches
    /// (`CannyStage::record_passes`): a frame run again from its start.
    pub fn record_passes(&self, pass: &mut wgpu::ComputePass<'_>, b: &EdgeBindings, passes: u32) {
        self.canny.record_passes(pass, &b.canny, passes);
        self.record_after_canny(pass, b);
    }

    fn record_after_canny(&self, pass: &mut wgpu::ComputePass<'_>, b: &EdgeBindings) {
        self.hough.record_after_reset(pass, &b.hough);
        self.histogram.record(pass, &b.histogram);
    }

    /// Copies the results into `readback` (after the pass, in the same encoder).
    pub fn copy_results(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        b: &EdgeBindings,
        readback: &Readback,
    ) {
        let [status, count, lines, histogram] = b.layout();
        self.canny.copy_status(encoder, &b.canny, readback, status);
        b.list.list.copy_count(encoder, readback, count);
        b.hough.copy_result(encoder, readback, lines);
        b.histogram.copy_counts(encoder, readback, histogram);
    }
}

impl EdgeBindings {
    /// Bytes of results a frame reads back: 12 (hysteresis status) + 4 (edge count) +
    /// 4 + 8 k (k Hough peaks) + 4 w (histogram).
    pub fn readback_bytes(&self) -> u64 {
        STATUS_BYTES + 4 + self.hough.readback_bytes() + self.histogram.readback_bytes()
    }

    fn layout(&self) -> [u64; 4] {
        let status = self.offset;
        let count = status + STATUS_BYTES;
        let lines = count + 4;
        let histogram = lines + self.hough.readback_bytes();
        [status, count, lines, histogram]
    }

    /// Decodes the results from the mapped readback bytes.
    pub fn parse(&self, bytes: &[u8]) -> Result<EdgeResults> {
        let [status, count, lines, histogram] = self.layout().map(|o| o as usize);
        let end = histogram + self.histogram.readback_bytes() as usize;
        let word =
            |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
        Ok(EdgeResults {
            hysteresis: HysteresisStatus::from_bytes(&bytes[status..count]),
            edge_count: word(count),
            lines: self.hough.parse_lines(&bytes[lines..histogram])?,
            histogram: bytes[histogram..end]
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        })
    }
}

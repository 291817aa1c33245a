use super::cpu::check_frame;
use super::{FrameOutput, FrameSetup};
use crate::error::Result;
use crate::frame::Rgba8;
use crate::gpu::buffers::{unpack_gray, GpuImage, PixelFormat};
use crate::gpu::{GpuContext, GpuError};
use crate::stages::blur::gpu::{BlurBinding, BlurStage};
use crate::stages::edge_chain::{ChainParams, EdgeChain};
use crate::stages::gray::gpu::{GrayBinding, GrayStage};
use crate::stages::warp::gpu::{WarpBinding, WarpStage};
use crate::stages::warp::WarpSpec;

/// One frame's worth of device buffers and bindings; the pipeline rotates through several so
/// that frame n+1 is uploaded and encoded while frame n is still running.
struct Slot {
    input: GpuImage,
    _gray: GpuImage,
    _bev: GpuImage,
    blurred: GpuImage,
    gray_binding: GrayBinding,
    warp_binding: WarpBinding,
    blur_binding: BlurBinding,
    staging: Option<wgpu::Buffer>,
    edges: Option<EdgeChain>,
    pending: Option<Pending>,
}

struct Pending {
    index: u64,
    submission: wgpu::SubmissionIndex,
    mapped: Option<std::sync::mpsc::Receiver<std::result::Result<(), wgpu::BufferAsyncError>>>,
}

pub struct GpuFramePipeline {
    ctx: GpuContext,
    setup: FrameSetup,
    gray: GrayStage,
    warp: WarpStage,
    blur: BlurStage,
    slots: Vec<Slot>,
    next: usize,
}

impl GpuFramePipeline {
    /// `in_flight`: how many frames may be on the device at once (1 = fully synchronous).
    pub fn new(ctx: &GpuContext, setup: FrameSetup, in_flight: usize) -> Result<Self> {
        let kernel = setup.validate()?;
        let gray = GrayStage::new(ctx);
        let warp = WarpStage::new(ctx);
        let blur = BlurStage::new(ctx);
        let (w, h) = (setup.src_width, setup.src_height);
        let (bw, bh) = (setup.warp.out_width, setup.warp.out_height);
        let mut slots = Vec::new();
        for _ in 0..in_flight.max(1) {
            let input = GpuImage::new(ctx, "frame", PixelFormat::Rgba8, w, h)?;
            let gray_img = GpuImage::new(ctx, "gray", PixelFormat::Gray8, w, h)?;
            let bev = GpuImage::new(ctx, "bev", PixelFormat::Gray8, bw, bh)?;
            let blurred = GpuImage::new(ctx, "bev blurred", PixelFormat::Gray8, bw, bh)?;
            let gray_binding = gray.bind(ctx, &input, &gray_img)?;
            let warp_binding = warp.bind(ctx, &gray_img, &bev, &setup.warp)?;
            let blur_binding = blur.bind(ctx, &bev, &blurred, &kernel)?;
            let staging = setup.read_back_bev.then(|| {
                ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("bev readback"),
                    size: GpuImage::byte_len(PixelFormat::Gray8, bw, bh),
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                })
            });
            let edges = match &setup.edges {
                Some(e) => Some(EdgeChain::on_image(
                    ctx,
                    &blurred,
                    &ChainParams {
                        blur: 1,
                        canny: e.canny,
                        hough: e.hough,
                        histogram: e.histogram,
                        roi: None,
                    },
                )?),
                None => None,
            };
            slots.push(Slot {
                input,
                _gray: gray_img,
                _bev: bev,
                blurred,
                gray_binding,
                warp_binding,
                blur_binding,
                staging,
                edges,
                pending: None,
            });
        }
        Ok(Self {
            ctx: ctx.clone(),
            setup,
            gray,
            warp,
            blur,
            slots,
            next: 0,
        })
    }

    pub fn in_flight(&self) -> usize {
        self.slots.len()
    }

    /// Uploads frame `index` and queues its stages. Returns the output of the frame that used
    /// this slot before (`in_flight` frames ago), if any; call [`finish`](Self::finish) at the
    /// end for the rest. `warp` replaces the homography for this frame and the ones after it.
    pub fn submit(
        &mut self,
        index: u64,
        frame: &Rgba8,
        warp: Option<&WarpSpec>,
    ) -> Result<Option<FrameOutput>> {
        check_frame(&self.setup, frame)?;
        if let Some(w) = warp {
            self.setup.update_warp(w)?;
        }
        let slot_index = self.next;
        self.next = (self.next + 1) % self.slots.len();
        let previous = self.collect(slot_index)?;

        let slot = &mut self.slots[slot_index];
        slot.input.write_rgba(&self.ctx, frame)?;
        // Every slot holds its own uniform: update it whenever this frame's spec differs from
        // what the slot last ran with (cheap: one 128-byte write).
        slot.warp_binding.update(&self.ctx, &self.setup.warp)?;
        let mut encoder = self
            .ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("frame"),
            });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("frame stages"),
                timestamp_writes: None,
            });
            self.gray.record(&mut pass, &slot.gray_binding);
            self.warp.record(&mut pass, &slot.warp_binding);
            self.blur.record(&mut pass, &slot.blur_binding);
        }
        if let Some(staging) = &slot.staging {
            encoder.copy_buffer_to_buffer(&slot.blurred.buffer, 0, staging, 0, staging.size());
        }
        let submission = self.ctx.queue.submit([encoder.finish()]);
        let mapped = slot.staging.as_ref().map(|staging| {
            let (tx, rx) = std::sync::mpsc::channel();
            staging.slice(..).map_async(wgpu::MapMode::Read, move |r| {
                let _ = tx.send(r);
            });
            rx
        });
        slot.pending = Some(Pending {
            index,
            submission,
            mapped,
        });
        Ok(previous)
    }

    /// Waits for every frame still in flight and returns their outputs in submission order.
    pub fn finish(&mut self) -> Result<Vec<FrameOutput>> {
        let mut out = Vec::new();
        for k in 0..self.slots.len() {
            let slot_index = (self.next + k) % self.slots.len();
            if let Some(o) = self.collect(slot_index)? {
                out.push(o);
            }
        }
        Ok(out)
    }

    /// Processes one frame synchronously.
    pub fn process(
        &mut self,
        index: u64,
        frame: &Rgba8,
        warp: Option<&WarpSpec>,
    ) -> Result<FrameOutput> {
        let mut outputs: Vec<FrameOutput> = self.submit(index, frame, warp)?.into_iter().collect();
        outputs.extend(self.finish()?);
        outputs
            .into_iter()
            .find(|o| o.index == index)
            .ok_or_else(|| GpuError::Readback("frame output missing".into()).into())
    }

    fn collect(&mut self, slot_index: usize) -> Result<Option<FrameOutput>> {
        let slot = &mut self.slots[slot_index];
        let Some(pending) = slot.pending.take() else {
            return Ok(None);
        };
        self.ctx
            .device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(pending.submission),
                timeout: None,
            })
            .map_err(|e| GpuError::Poll(e.to_string()))?;
        let bev = match (&slot.staging, pending.mapped) {
            (Some(staging), Some(rx)) => {
                rx.recv()
                    .map_err(|e| GpuError::Readback(e.to_string()))?
                    .map_err(|e| GpuError::Readback(e.to_string()))?;
                let bytes = staging
                    .slice(..)
                    .get_mapped_range()
                    .map_err(|e| GpuError::Readback(e.to_string()))?
                    .to_vec();
                staging.unmap();
                Some(unpack_gray(
                    &bytes,
                    self.setup.warp.out_width,
                    self.setup.warp.out_height,
                ))
            }
            _ => None,
        };
        let mut out = FrameOutput {
            index: pending.index,
            bev,
            lines: Vec::new(),
            histogram: Vec::new(),
            edge_count: 0,
        };
        // The edge chain iterates hysteresis to a fixed point with small readbacks, so it runs
        // here, once the frame's bird's-eye image is complete.
        if let Some(chain) = &slot.edges {
            let result = chain.run(&self.ctx)?;
            out.lines = result.lines;
            out.histogram = result.histogram;
            out.edge_count = result.edge_count;
        }
        Ok(Some(out))
    }
}

//! The GPU frame pipeline. Every pipeline (compute pipeline object) is built once per
//! [`GpuFramePipeline`]; each of the `in_flight` slots owns what is a frame's own: its input
//! buffer, the warp's uniform and one persistent readback. The views and the edge stages'
//! buffers in between are one set for every slot ([`Intermediates`]): a queue runs its
//! submissions in order, so frame n+1's kernels write them after frame n's have read them and
//! copied its results into its readback, and frames in flight cost an input and a readback
//! each, not a frame's whole working set. A frame is one submission (upload, every stage, the
//! copies of its small results) and one wait, for that submission only, when its slot comes
//! round again or at [`GpuFramePipeline::finish`]: frames n+1.. are encoded and queued while
//! frame n runs.

use super::cpu::check_frame;
use super::edges::{EdgeBindings, EdgeStages};
use super::{FrameConfig, FrameOutput, MAX_FEATURE_POINTS};
use crate::error::Result;
use crate::frame::Rgba8;
use crate::gpu::buffers::unpack_gray;
use crate::gpu::{storage_buffer, GpuContext, GpuImage, PixelFormat, Readback, UploadImage};
use crate::stages::blur::gpu::{BlurBinding, BlurStage};
use crate::stages::edge_list::gpu::{parse_points, PointList};
use crate::stages::gray::gpu::{GrayBinding, GrayStage};
use crate::stages::lane_features::gpu::{LaneFeatureBinding, LaneFeatureStage};
use crate::stages::warp::gpu::{paint_bytes, run_map_bytes, WarpBinding, WarpStage};
use crate::stages::warp::{MapPlan, MapPolicy, WarpConfig};

/// The warp pass of a frame that does not use the run map: its positions computed.
const COMPUTE_POSITIONS: MapPlan = MapPlan {
    build: false,
    by_map: false,
};

/// What a frame in flight holds for its own: its input, the bindings that read it (and the
/// warp's uniform: the homography it was submitted with), and the readback of its results.
struct Slot {
    /// The frame, written by the host each time the slot is used.
    input: UploadImage,
    /// The gray stage's binding from this slot's frame, where the gray view is warped from the
    /// gray image; with a colour branch both views are warped from the frame in one dispatch.
    gray_binding: Option<GrayBinding>,
    /// The gray bird's-eye warp (and the colour one with it, with a colour branch) into the
    /// shared views, with the slot's own uniform.
    warp_binding: WarpBinding,
    readback: Readback,
    /// The frame index this slot is working on.
    pending: Option<u64>,
    /// Timestamps around each stage pass (adapters with TIMESTAMP_QUERY).
    timer: Option<SlotTimer>,
}

/// The buffers every frame's stages work in, one set for all the slots (see the module's
/// note), and where a frame's results lie in its slot's readback.
struct Intermediates {
    /// The frame's gray image, where the gray view is warped from it (no colour branch).
    _gray: Option<GpuImage>,
    _bev: GpuImage,
    blurred: GpuImage,
    blur_binding: BlurBinding,
    edges: Option<EdgeBindings>,
    lanes: Option<LaneSlot>,
    /// Where the bird's-eye image starts in a readback (with `read_back_bev`).
    bev_offset: u64,
}

impl Intermediates {
    /// The lane-feature points of the colour branch, if it lists them.
    fn lane_points(&self) -> Option<&PointList> {
        self.lanes.as_ref()?.features.as_ref()?.points()
    }
}

/// The stage passes of a frame, in order; each is one compute pass, bracketed by two
/// timestamps where the adapter has them. With a colour branch there is no gray pass: the warp
/// pass makes both views from the frame.
pub const DEVICE_STAGES: [&str; 5] = [
    "gray",
    "undistort + warp gray (+ colour or its paint from the frame, with lanes)",
    "blur",
    "edges (Canny, list, Hough, histogram)",
    "lane features + list",
];

struct SlotTimer {
    /// Two queries a pass that runs, in pass order (an unwritten query must not be resolved).
    queries: wgpu::QuerySet,
    resolved: wgpu::Buffer,
    /// Where the resolved timestamps start in the readback.
    offset: u64,
}

const TIMESTAMP_BYTES: u64 = 8 * 2 * DEVICE_STAGES.len() as u64;

/// Device time of each stage pass, summed over the frames that came back (the first
/// submission of a frame: a hysteresis resume is not in it).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DeviceTimes {
    pub frames: u64,
    /// Milliseconds per entry of [`DEVICE_STAGES`]; `None` for a stage the configuration skips.
    pub total_ms: [Option<f64>; DEVICE_STAGES.len()],
}

impl DeviceTimes {
    /// Mean milliseconds a frame of each stage that ran.
    pub fn per_frame(&self) -> Vec<(&'static str, f64)> {
        DEVICE_STAGES
            .iter()
            .zip(self.total_ms)
            .filter_map(|(name, t)| Some((*name, t? / self.frames.max(1) as f64)))
            .collect()
    }
}

/// The colour bird's-eye view a slot keeps: the RGBA image where the frame reads it back, else
/// only its lane-marking paint, which is all the lane features read of it (the warp then stores
/// three words a run of four pixels instead of five, and the lane features load two a paint
/// word instead of four).
#[derive(Debug)]
enum ColourView {
    Rgba(GpuImage),
    Paint(wgpu::Buffer),
}

/// The colour branch: the colour bird's-eye view (warped with the gray one) and the
/// lane-feature pixels its dispatch lists (no mask: the frame reads only the list).
#[derive(Debug)]
struct LaneSlot {
    colour: ColourView,
    features: Option<LaneFeatureBinding>,
    /// Where the points (count first) start in the readback.
    points_offset: u64,
    /// Where the colour bird's-eye image starts in the readback (with `read_back_bev_rgba`).
    rgba_offset: u64,
}

/// Counters a caller (or a bench) can read: how often the host waited for the device.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GpuPipelineStats {
    pub frames: u64,
    pub device_waits: u64,
    /// Frames whose hysteresis needed more than one pass (each further pass adds a wait:
    /// `device_waits`).
    pub resumed_frames: u64,
    /// Frames warped by the run map (the colour warps, while the homography and lens stay).
    pub mapped_warps: u64,
    /// Times the run map was built (the second frame of each homography that stays).
    pub run_map_builds: u64,
}

/// The colour warps' run map (shaders/warp.wgsl), shared by the slots, built and used as the
/// CPU twin's `WarpMap` is (`MapPolicy`). Frames run in submission order, so a frame still in
/// flight that reads the map is done before a later frame rebuilds it.
#[derive(Debug)]
struct RunMap {
    buffer: wgpu::Buffer,
    policy: MapPolicy,
}

pub struct GpuFramePipeline {
    ctx: GpuContext,
    config: FrameConfig,
    /// `None` with a colour branch (no gray pass).
    gray: Option<GrayStage>,
    warp: WarpStage,
    blur: BlurStage,
    edges: Option<EdgeStages>,
    lane_stages: Option<LaneFeatureStage>,
    shared: Intermediates,
    slots: Vec<Slot>,
    /// With a colour branch.
    run_map: Option<RunMap>,
    next: usize,
    stats: GpuPipelineStats,
    device_times: Option<DeviceTimes>,
}

impl std::fmt::Debug for GpuFramePipeline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuFramePipeline")
            .field("adapter", &self.ctx.adapter.name)
            .field("in_flight", &self.slots.len())
            .field("stats", &self.stats)
            .finish()
    }
}

impl GpuFramePipeline {
    /// `in_flight`: how many frames may be on the device at once (1 = fully synchronous).
    pub fn new(ctx: &GpuContext, config: FrameConfig, in_flight: usize) -> Result<Self> {
        let kernel = config.validate()?;
        if in_flight == 0 {
            return Err(crate::Error::param("in-flight", "must be at least 1"));
        }
        // Only without a colour branch: with one, the warp takes the gray view from the RGBA
        // frame, and there is no gray pipeline to build.
        let gray = (!config.warps_rgba()).then(|| GrayStage::new(ctx));
        let warp = WarpStage::new(ctx);
        let blur = BlurStage::new(ctx);
        let edges = config.edges.as_ref().map(|_| EdgeStages::new(ctx));
        let lane_stages = config.lanes.as_ref().map(|_| LaneFeatureStage::new(ctx));
        let (w, h) = (config.src_width, config.src_height);
        let (bw, bh) = (config.warp.out_width, config.warp.out_height);
        let run_map = if config.warps_rgba() {
            let bytes = run_map_bytes(bw, bh);
            ctx.check_buffer_size("bird's-eye run map", bytes)?;
            Some(RunMap {
                buffer: storage_buffer(ctx, "bev run map", bytes),
                policy: MapPolicy::default(),
            })
        } else {
            None
        };
        // The views and the edge stages' buffers, one set for every slot.
        let bev = GpuImage::new(ctx, "bev", PixelFormat::Gray8, bw, bh)?;
        let blurred = GpuImage::new(ctx, "bev blurred", PixelFormat::Gray8, bw, bh)?;
        let colour = if !config.warps_rgba() {
            None
        } else if config.read_back_bev_rgba || config.lanes.is_none() {
            let rgba = GpuImage::new(ctx, "bev rgba", PixelFormat::Rgba8, bw, bh)?;
            Some(ColourView::Rgba(rgba))
        } else {
            let bytes = paint_bytes(bw, bh);
            ctx.check_buffer_size("bird's-eye paint", bytes)?;
            Some(ColourView::Paint(storage_buffer(ctx, "bev paint", bytes)))
        };
        // With a colour branch one dispatch warps both views from the frame (one set of source
        // positions and loads, the gray taps their luma); else gray, then its warp.
        let gray_image = match gray {
            Some(_) => Some(GpuImage::new(ctx, "gray", PixelFormat::Gray8, w, h)?),
            None => None,
        };
        let blur_binding = blur.bind(ctx, &bev, &blurred, &kernel)?;
        let edge_bindings = match (&edges, &config.edges) {
            (Some(stages), Some(e)) => Some(stages.bind(ctx, &blurred, e, 0)?),
            _ => None,
        };
        // The readback's layout, the same for every slot: the edge results, the blurred view
        // (with `read_back_bev`), the lane points, the colour view (with `read_back_bev_rgba`),
        // the timestamps.
        let edge_bytes = edge_bindings.as_ref().map_or(0, |e| e.readback_bytes());
        let bev_offset = edge_bytes.next_multiple_of(4);
        let mut end = bev_offset
            + if config.read_back_bev {
                blurred.byte_size()
            } else {
                0
            };
        let lanes = if let Some(colour) = colour {
            let capacity = MAX_FEATURE_POINTS as u32;
            let features = match (&lane_stages, &config.lanes, &colour) {
                (Some(stage), Some(features), ColourView::Rgba(bev_rgba)) => {
                    Some(stage.bind_list_only(ctx, bev_rgba, features, capacity)?)
                }
                (Some(stage), Some(features), ColourView::Paint(paint)) => {
                    Some(stage.bind_paint_list(ctx, paint, (bw, bh), features, capacity)?)
                }
                _ => None,
            };
            let points_offset = end;
            end += features
                .as_ref()
                .and_then(|f| f.points())
                .map_or(0, |list| list.points_bytes());
            let rgba_offset = end;
            if config.read_back_bev_rgba {
                end += GpuImage::byte_len(PixelFormat::Rgba8, bw, bh);
            }
            Some(LaneSlot {
                colour,
                features,
                points_offset,
                rgba_offset,
            })
        } else {
            None
        };
        let timer_offset = end.next_multiple_of(8);
        if ctx.timestamps {
            end = timer_offset + TIMESTAMP_BYTES;
        }
        let mut slots = Vec::with_capacity(in_flight);
        for _ in 0..in_flight {
            let upload = UploadImage::new(ctx, "frame", PixelFormat::Rgba8, w, h)?;
            let input = upload.image();
            let (gray_binding, mut warp_binding) = match (&lanes, &gray_image, &gray) {
                (Some(l), _, _) => match &l.colour {
                    ColourView::Rgba(bev_rgba) => (
                        None,
                        warp.bind_both(ctx, input, (&bev, bev_rgba), &config.warp)?,
                    ),
                    ColourView::Paint(paint) => (
                        None,
                        warp.bind_paint(ctx, input, &bev, paint, &config.warp)?,
                    ),
                },
                (None, Some(gray_img), Some(gray)) => (
                    Some(gray.bind(ctx, input, gray_img)?),
                    warp.bind(ctx, gray_img, &bev, &config.warp)?,
                ),
                (None, _, _) => {
                    unreachable!("a gray image and stage are made without a colour branch")
                }
            };
            if let Some(map) = &run_map {
                warp.attach_run_map(ctx, &mut warp_binding, &map.buffer)?;
            }
            let timer = ctx.timestamps.then(|| SlotTimer {
                queries: ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
                    label: Some("frame stage timestamps"),
                    ty: wgpu::QueryType::Timestamp,
                    count: 2 * DEVICE_STAGES.len() as u32,
                }),
                resolved: ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("frame stage timestamps resolved"),
                    size: TIMESTAMP_BYTES,
                    usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                    mapped_at_creation: false,
                }),
                offset: timer_offset,
            });
            slots.push(Slot {
                input: upload,
                gray_binding,
                warp_binding,
                readback: Readback::new(ctx, "frame results", end),
                pending: None,
                timer,
            });
        }
        let shared = Intermediates {
            _gray: gray_image,
            _bev: bev,
            blurred,
            blur_binding,
            edges: edge_bindings,
            lanes,
            bev_offset,
        };
        Ok(Self {
            ctx: ctx.clone(),
            config,
            gray,
            warp,
            blur,
            edges,
            lane_stages,
            shared,
            slots,
            run_map,
            next: 0,
            stats: GpuPipelineStats::default(),
            device_times: ctx.timestamps.then(DeviceTimes::default),
        })
    }

    pub fn in_flight(&self) -> usize {
        self.slots.len()
    }

    pub fn stats(&self) -> GpuPipelineStats {
        self.stats
    }

    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// Device time of each stage pass over the frames collected so far; `None` where the
    /// adapter has no timestamp queries.
    pub fn device_times(&self) -> Option<&DeviceTimes> {
        self.device_times.as_ref()
    }

    /// Bytes one frame reads back (its small results, plus the bird's-eye image if asked).
    pub fn readback_bytes(&self) -> u64 {
        self.slots.first().map_or(0, |s| s.readback.size())
    }

    /// Uploads frame `index` and queues its stages. Returns the output of the frame that used
    /// this slot before (`in_flight` frames ago), if any; call [`finish`](Self::finish) at the
    /// end for the rest. `warp` replaces the homography for this frame and the ones after it.
    pub fn submit(
        &mut self,
        index: u64,
        frame: &Rgba8,
        warp: Option<&WarpConfig>,
    ) -> Result<Option<FrameOutput>> {
        check_frame(&self.config, frame)?;
        if let Some(w) = warp {
            self.config.update_warp(w)?;
        }
        let slot_index = self.next;
        self.next = (self.next + 1) % self.slots.len();
        let previous = self.collect(slot_index)?;

        let slot = &self.slots[slot_index];
        slot.input.write(&self.ctx, &frame.data)?;
        // Every slot holds its own uniform; one 128-byte write when the homography moves.
        let uniform = slot.warp_binding.update(&self.ctx, &self.config.warp)?;
        let plan = self
            .run_map
            .as_mut()
            .map_or(COMPUTE_POSITIONS, |m| m.policy.plan(uniform));
        self.stats.run_map_builds += plan.build as u64;
        self.stats.mapped_warps += plan.by_map as u64;
        let encoder = self.record_frame(slot_index, plan, 1);
        let submission = self.ctx.queue.submit([encoder.finish()]);
        let slot = &mut self.slots[slot_index];
        slot.readback.request(submission);
        slot.pending = Some(index);
        self.stats.frames += 1;
        Ok(previous)
    }

    /// Records the stages of the frame in slot `slot_index` on the shared buffers and the
    /// copies of its results into the slot's readback. `passes`: hysteresis passes of
    /// `DISPATCHES_PER_FRAME` dispatches; more than one for a frame run again because its first
    /// pass did not settle (see `collect`), which leaves out the lane features and the
    /// timestamps: their results came back with the first.
    fn record_frame(&self, slot_index: usize, plan: MapPlan, passes: u32) -> wgpu::CommandEncoder {
        let (slot, shared) = (&self.slots[slot_index], &self.shared);
        let first = passes == 1;
        let mut encoder = self
            .ctx
            .encoder(if first { "frame" } else { "frame re-run" });
        if let (Some(stages), Some(b)) = (&self.edges, &shared.edges) {
            stages.reset(&mut encoder, b);
        }
        let lane_list = shared.lane_points().filter(|_| first);
        if let Some(list) = lane_list {
            list.reset(&mut encoder);
        }
        // One compute pass a stage, so that each can carry its own timestamps; passes run in
        // order, as dispatches within one pass would.
        let timer = slot.timer.as_ref().filter(|_| first);
        let mut recorded = 0u32;
        let mut stage_pass =
            |encoder: &mut wgpu::CommandEncoder,
             stage: usize,
             record: &mut dyn FnMut(&mut wgpu::ComputePass<'_>)| {
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some(DEVICE_STAGES[stage]),
                    timestamp_writes: timer.map(|t| wgpu::ComputePassTimestampWrites {
                        query_set: &t.queries,
                        beginning_of_pass_write_index: Some(2 * recorded),
                        end_of_pass_write_index: Some(2 * recorded + 1),
                    }),
                });
                recorded += 1;
                record(&mut pass);
            };
        if let (Some(binding), Some(gray)) = (&slot.gray_binding, &self.gray) {
            stage_pass(&mut encoder, 0, &mut |pass| gray.record(pass, binding));
        }
        stage_pass(&mut encoder, 1, &mut |pass| {
            if plan.build {
                self.warp.record_run_map(pass, &slot.warp_binding);
            }
            if plan.by_map {
                self.warp.record_mapped(pass, &slot.warp_binding);
            } else {
                self.warp.record(pass, &slot.warp_binding);
            }
        });
        stage_pass(&mut encoder, 2, &mut |pass| {
            self.blur.record(pass, &shared.blur_binding)
        });
        if let (Some(stages), Some(b)) = (&self.edges, &shared.edges) {
            stage_pass(&mut encoder, 3, &mut |pass| {
                stages.record_passes(pass, b, passes)
            });
        }
        if let (Some(feature_stage), Some(l)) = (&self.lane_stages, &shared.lanes) {
            if let Some(f) = l.features.as_ref().filter(|_| first) {
                stage_pass(&mut encoder, 4, &mut |pass| feature_stage.record(pass, f));
            }
        }
        if let Some(t) = timer {
            encoder.resolve_query_set(&t.queries, 0..2 * recorded, &t.resolved, 0);
            slot.readback
                .copy(&mut encoder, &t.resolved, 0, t.offset, TIMESTAMP_BYTES);
        }
        if let (Some(l), true) = (&shared.lanes, first) {
            if let Some(list) = lane_list {
                list.copy_points(&mut encoder, &slot.readback, l.points_offset);
            }
            if let (true, ColourView::Rgba(bev_rgba)) = (self.config.read_back_bev_rgba, &l.colour)
            {
                slot.readback.copy(
                    &mut encoder,
                    &bev_rgba.buffer,
                    0,
                    l.rgba_offset,
                    bev_rgba.byte_size(),
                );
            }
        }
        if let (Some(stages), Some(b)) = (&self.edges, &shared.edges) {
            stages.copy_results(&mut encoder, b, &slot.readback);
        }
        if self.config.read_back_bev {
            slot.readback.copy(
                &mut encoder,
                &shared.blurred.buffer,
                0,
                shared.bev_offset,
                shared.blurred.byte_size(),
            );
        }
        encoder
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
        warp: Option<&WarpConfig>,
    ) -> Result<FrameOutput> {
        let mut outputs: Vec<FrameOutput> = self.submit(index, frame, warp)?.into_iter().collect();
        outputs.extend(self.finish()?);
        outputs
            .into_iter()
            .find(|o| o.index == index)
            .ok_or_else(|| crate::Error::param("frame", "its output did not come back"))
    }

    /// Waits for the slot's frame (its own submission only) and decodes its results.
    fn collect(&mut self, slot_index: usize) -> Result<Option<FrameOutput>> {
        let (width, height) = (self.config.warp.out_width, self.config.warp.out_height);
        let read_bev = self.config.read_back_bev;
        let read_rgba = self.config.read_back_bev_rgba;
        let Some(index) = self.slots[slot_index].pending.take() else {
            return Ok(None);
        };
        let shared = &self.shared;
        // The stage passes a frame records, in order (as `record_frame` records them).
        let ran = [
            self.slots[slot_index].gray_binding.is_some(),
            true,
            true,
            shared.edges.is_some() && self.edges.is_some(),
            shared.lanes.as_ref().is_some_and(|l| l.features.is_some())
                && self.lane_stages.is_some(),
        ];
        let ns_per_tick = self.ctx.queue.get_timestamp_period() as f64;
        let mut first_read = true;
        let mut passes = 1u32;
        loop {
            let slot = &mut self.slots[slot_index];
            let shared = &self.shared;
            let edges = shared.edges.as_ref();
            let bev_offset = shared.bev_offset as usize;
            self.stats.device_waits += 1;
            let lanes = shared.lanes.as_ref();
            let timer_offset = slot.timer.as_ref().map(|t| t.offset as usize);
            let (edge_results, bev, lane_points, bev_rgba) =
                slot.readback.read(&self.ctx, |bytes| {
                    if let (Some(at), Some(times), true) =
                        (timer_offset, self.device_times.as_mut(), first_read)
                    {
                        let tick = |q: usize| {
                            let mut word = [0u8; 8];
                            word.copy_from_slice(&bytes[at + 8 * q..at + 8 * q + 8]);
                            u64::from_le_bytes(word)
                        };
                        let stages = ran.iter().enumerate().filter(|(_, r)| **r);
                        for (pass, (stage, _)) in stages.enumerate() {
                            let ticks = tick(2 * pass + 1).saturating_sub(tick(2 * pass));
                            let ms = ticks as f64 * ns_per_tick / 1e6;
                            *times.total_ms[stage].get_or_insert(0.0) += ms;
                        }
                        times.frames += 1;
                    }
                    first_read = false;
                    let edges = edges.map(|e| e.parse(bytes)).transpose();
                    let bev = read_bev.then(|| unpack_gray(&bytes[bev_offset..], width, height));
                    // A re-run copies neither: these bytes are the first submission's.
                    let points = lanes.and_then(|l| {
                        let list = l.features.as_ref()?.points()?;
                        let start = l.points_offset as usize;
                        let end = start + list.points_bytes() as usize;
                        Some(parse_points(&bytes[start..end], list.capacity))
                    });
                    let rgba = lanes.filter(|_| read_rgba).and_then(|l| match &l.colour {
                        ColourView::Rgba(bev_rgba) => {
                            let start = l.rgba_offset as usize;
                            Some(Rgba8 {
                                width,
                                height,
                                data: bytes[start..start + bev_rgba.byte_size() as usize].to_vec(),
                            })
                        }
                        ColourView::Paint(_) => None,
                    });
                    (edges, bev, points, rgba)
                })?;
            match edge_results? {
                // The rare frame whose hysteresis needs more dispatches than one pass holds.
                // Later frames in flight have since used the shared buffers, so the frame runs
                // again from its own input (kept in its slot until it is collected), with twice
                // the hysteresis passes of the last run: a frame that needs n passes runs at
                // most about 4n in all. Its warp computes its positions (the run map may hold a
                // later homography's).
                Some(r) if !r.hysteresis.settled => {
                    if r.hysteresis.dispatches >= crate::stages::canny::gpu::MAX_DISPATCHES {
                        return Err(crate::gpu::GpuError::HysteresisDiverged {
                            rounds: r.hysteresis.dispatches,
                        }
                        .into());
                    }
                    // A frame counts once, however many runs it takes.
                    self.stats.resumed_frames += u64::from(passes == 1);
                    passes *= 2;
                    let encoder = self.record_frame(slot_index, COMPUTE_POSITIONS, passes);
                    let submission = self.ctx.queue.submit([encoder.finish()]);
                    self.slots[slot_index].readback.request(submission);
                }
                edge_results => {
                    let mut out = FrameOutput::empty(index);
                    out.bev = bev;
                    out.bev_rgba = bev_rgba;
                    if let Some((total, points)) = lane_points {
                        out.lane_point_count = total;
                        if total as usize <= MAX_FEATURE_POINTS {
                            out.lane_points = points;
                        }
                    }
                    if let Some(r) = edge_results {
                        out.lines = r.lines;
                        out.histogram = r.histogram;
                        out.edge_count = r.edge_count;
                    }
                    return Ok(Some(out));
                }
            }
        }
    }
}

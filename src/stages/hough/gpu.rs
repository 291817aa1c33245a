//! GPU driver of the Hough stage: voting from a device-resident edge list (indirect dispatch
//! sized by the edge count), peaks and their order on the device; only the first `k` peaks
//! (8 bytes each, plus a 4-byte count) come back.

use super::{HoughConfig, HoughGrid, HoughLine};
use crate::error::{Error, Result};
use crate::frame::Gray8;
use crate::gpu::buffers::read_buffer;
use crate::gpu::{
    bind_group, entry, groups, storage_buffer, uniform_buffer, GpuContext, GpuError, GpuImage,
    Readback,
};
use crate::stages::edge_list::gpu::{EdgeListBinding, EdgeListStage};
use crate::stages::words::u32s;
use wgpu::util::DeviceExt;

/// Most peaks a GPU run returns (the read-back is `4 + 8 k` bytes).
pub const GPU_MAX_LINES: usize = 4096;
/// Local maxima the device can hold before ranking; more is an error (raise the threshold).
pub const CANDIDATE_CAPACITY: u32 = 16384;
/// Cells past the threshold the vote kernels list for the peak test (`HOT_CAPACITY` in the
/// shader); beyond, the peak kernel scans the whole accumulator.
const HOT_CAPACITY: u64 = 65536;
/// Angles whose (cos, sin) fit the vote kernel's uniform buffer (16 KiB, within WebGPU's
/// default 64 KiB uniform binding); `TRIG_ANGLES` in the shader.
const TRIG_ANGLES: u32 = 2048;
/// `vote_rows`'s workgroup width (`ROW_GROUP` in the shader): one SIMD step of lavapipe's,
/// so that 180 angles make 23 workgroups to spread over its threads.
const ROW_GROUP: u32 = 8;

/// Bytes of the edge list `vote_rows_head` reads from a uniform binding (`HEAD_POINTS` points).
const HEAD_POINT_BYTES: u64 = 16384 * 4;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Params {
    width: u32,
    height: u32,
    numangle: u32,
    numrho: u32,
    stride: u32,
    offset: i32,
    threshold: u32,
    capacity: u32,
    k: u32,
    inf_bits: u32,
    magic_bits: u32,
    _pad: u32,
}

/// How the vote kernel spreads the votes over invocations. All three give the same
/// accumulator, and list the same cells for the peak test.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HoughVote {
    /// An invocation a point, atomics on the accumulator, (cos, sin) from a uniform buffer
    /// (`vote_trig`): a GPU's choice, with thousands of lanes and atomics in its caches.
    Points,
    /// An invocation a point, the products read from a table (`vote`): for more angles than
    /// the uniform buffer holds (`TRIG_ANGLES`).
    PointsTable,
    /// An invocation an angle, walking the whole edge list and alone writing its accumulator
    /// row, so with plain loads and stores (`vote_rows`): a software adapter's choice
    /// (lavapipe, where an atomic is a locked instruction a SIMD lane).
    Rows,
}

impl HoughVote {
    /// The vote kernel [`HoughStage::bind`] picks for this adapter and grid.
    pub fn for_adapter(ctx: &GpuContext, numangle: u32) -> Self {
        if numangle > TRIG_ANGLES {
            Self::PointsTable
        } else if ctx.adapter.software {
            Self::Rows
        } else {
            Self::Points
        }
    }
}

#[derive(Debug)]
pub struct HoughStage {
    clear: wgpu::ComputePipeline,
    prepare: wgpu::ComputePipeline,
    vote: wgpu::ComputePipeline,
    vote_trig: wgpu::ComputePipeline,
    vote_rows: wgpu::ComputePipeline,
    /// `vote_rows` with the list's first points from a uniform binding of its buffer.
    vote_rows_head: wgpu::ComputePipeline,
    prepare_peaks: wgpu::ComputePipeline,
    peaks_hot: wgpu::ComputePipeline,
    peaks: wgpu::ComputePipeline,
    rank: wgpu::ComputePipeline,
}

#[derive(Debug)]
pub struct HoughBinding {
    pub grid: HoughGrid,
    pub vote: HoughVote,
    groups: BindGroups,
    clear_groups: [u32; 2],
    rank_groups: u32,
    /// `vote_rows`'s workgroups (an invocation an angle).
    row_groups: u32,
    /// Whether `Rows` reads the list's first points from a uniform binding (`vote_rows_head`).
    rows_head: bool,
    indirect: wgpu::Buffer,
    pub accum: wgpu::Buffer,
    pub result: wgpu::Buffer,
    /// The cells past the threshold; word 0 counts them.
    hot: wgpu::Buffer,
    k: u32,
    max_lines: usize,
    _buffers: [wgpu::Buffer; 3],
}

#[derive(Debug)]
struct BindGroups {
    clear: wgpu::BindGroup,
    prepare: wgpu::BindGroup,
    vote: wgpu::BindGroup,
    prepare_peaks: wgpu::BindGroup,
    peaks_hot: wgpu::BindGroup,
    peaks: wgpu::BindGroup,
    rank: wgpu::BindGroup,
}

impl HoughBinding {
    /// Whether the vote reads the edge list's first points through a uniform binding
    /// (`vote_rows_head`: the angle kernel, on a list buffer of at least 16384 points).
    pub fn reads_head_from_uniform(&self) -> bool {
        self.rows_head
    }
}

impl HoughStage {
    pub fn new(ctx: &GpuContext) -> Self {
        let module = ctx.shader("hough", super::SHADER);
        Self {
            clear: ctx.compute_pipeline("hough clear", &module, "clear"),
            prepare: ctx.compute_pipeline("hough prepare", &module, "prepare"),
            vote: ctx.compute_pipeline("hough vote", &module, "vote"),
            vote_trig: ctx.compute_pipeline("hough vote trig", &module, "vote_trig"),
            vote_rows: ctx.compute_pipeline("hough vote rows", &module, "vote_rows"),
            vote_rows_head: ctx.compute_pipeline("hough vote rows head", &module, "vote_rows_head"),
            prepare_peaks: ctx.compute_pipeline("hough prepare peaks", &module, "prepare_peaks"),
            peaks_hot: ctx.compute_pipeline("hough peaks hot", &module, "peaks_hot"),
            peaks: ctx.compute_pipeline("hough peaks", &module, "peaks"),
            rank: ctx.compute_pipeline("hough rank", &module, "rank"),
        }
    }

    /// Binds an edge list (from [`EdgeListStage`]) to an accumulator for `params`, with the
    /// vote kernel for this adapter ([`HoughVote::for_adapter`]).
    pub fn bind(
        &self,
        ctx: &GpuContext,
        list: &EdgeListBinding,
        width: u32,
        height: u32,
        params: &HoughConfig,
    ) -> Result<HoughBinding> {
        let grid = HoughGrid::new(width, height, params)?;
        let vote = HoughVote::for_adapter(ctx, grid.numangle);
        self.bind_grid(ctx, list, (width, height), params, grid, vote)
    }

    /// [`Self::bind`] with a chosen vote kernel (parity tests run each on one adapter).
    /// `Points` and `Rows` need at most `TRIG_ANGLES` angles.
    pub fn bind_with_vote(
        &self,
        ctx: &GpuContext,
        list: &EdgeListBinding,
        width: u32,
        height: u32,
        params: &HoughConfig,
        vote: HoughVote,
    ) -> Result<HoughBinding> {
        let grid = HoughGrid::new(width, height, params)?;
        self.bind_grid(ctx, list, (width, height), params, grid, vote)
    }

    fn bind_grid(
        &self,
        ctx: &GpuContext,
        list: &EdgeListBinding,
        (width, height): (u32, u32),
        params: &HoughConfig,
        grid: HoughGrid,
        vote: HoughVote,
    ) -> Result<HoughBinding> {
        // Whole 16-byte words: the clear stores vec4s.
        let accum_bytes = (grid.cells() as u64 * 4).next_multiple_of(16);
        ctx.check_buffer_size("hough accumulator", accum_bytes)?;
        let trig = vote != HoughVote::PointsTable;
        // The list's first points from a uniform binding where its buffer holds them all and
        // the device allows a binding that large (lavapipe does; WebGPU's default is 64 KiB).
        let rows_head = vote == HoughVote::Rows
            && list.list.points.size() >= HEAD_POINT_BYTES
            && ctx.limits.max_uniform_buffer_binding_size >= HEAD_POINT_BYTES;
        if trig && grid.numangle > TRIG_ANGLES {
            return Err(GpuError::TooLarge {
                what: "hough angles for the uniform (cos, sin) buffer",
                needed: grid.numangle as u64,
                limit: TRIG_ANGLES as u64,
            }
            .into());
        }
        let table = if trig {
            Vec::new()
        } else {
            grid.product_table()
        };
        ctx.check_buffer_size("hough product table", table.len() as u64 * 4)?;
        let max_groups = ctx.limits.max_compute_workgroups_per_dimension;
        if grid.numangle + 2 > max_groups || groups(grid.stride() as u32, 64) > max_groups {
            return Err(GpuError::TooLarge {
                what: "hough accumulator side (workgroups)",
                needed: (grid.numangle as u64 + 2).max(grid.stride() as u64 / 64),
                limit: max_groups as u64,
            }
            .into());
        }
        let k = params.max_lines.min(GPU_MAX_LINES) as u32;
        let p = Params {
            width,
            height,
            numangle: grid.numangle,
            numrho: grid.numrho,
            stride: grid.stride() as u32,
            offset: grid.rho_offset(),
            threshold: params.threshold,
            capacity: CANDIDATE_CAPACITY,
            k,
            inf_bits: f32::INFINITY.to_bits(),
            magic_bits: super::super::ROUNDING_MAGIC.to_bits(),
            _pad: 0,
        };
        let uniform = uniform_buffer(ctx, "hough params", &p);
        // Up to TRIG_ANGLES angles, the vote kernel takes (cos, sin) from a uniform buffer;
        // beyond, the products from a table.
        let table = if trig {
            let mut pairs = vec![0f32; 4 * TRIG_ANGLES as usize / 2];
            for (n, (&c, &s)) in grid.tab_cos.iter().zip(&grid.tab_sin).enumerate() {
                pairs[2 * n] = c;
                pairs[2 * n + 1] = s;
            }
            ctx.device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("hough cos sin"),
                    contents: bytemuck::cast_slice(&pairs),
                    usage: wgpu::BufferUsages::UNIFORM,
                })
        } else {
            ctx.device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("hough products"),
                    contents: bytemuck::cast_slice(&table),
                    usage: wgpu::BufferUsages::STORAGE,
                })
        };
        let accum = storage_buffer(ctx, "hough accumulator", accum_bytes);
        // The vote's dispatch, then the two peak kernels' (the listed cells, the scan).
        let indirect = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("hough indirect"),
            size: 36,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::INDIRECT,
            mapped_at_creation: false,
        });
        let cand = storage_buffer(ctx, "hough candidates", CANDIDATE_CAPACITY as u64 * 4);
        let result = storage_buffer(ctx, "hough result", 4 + 8 * k as u64);
        let hot = storage_buffer(ctx, "hough cells past the threshold", 4 + 4 * HOT_CAPACITY);
        let group = |pipeline: &wgpu::ComputePipeline, entries: &[wgpu::BindGroupEntry]| {
            bind_group(ctx, "hough", pipeline, entries)
        };
        let groups_ = BindGroups {
            clear: group(
                &self.clear,
                &[entry(7, &result), entry(9, &hot), entry(10, &accum)],
            ),
            prepare: group(
                &self.prepare,
                &[entry(3, &list.list.count), entry(5, &indirect)],
            ),
            vote: {
                // The vote kernels' (table, accumulator) bindings: `vote_rows` takes the
                // accumulator as plain words, `vote` the products instead of (cos, sin).
                let (table_at, accum_at) = match vote {
                    HoughVote::Rows => (8, 11),
                    HoughVote::Points => (8, 4),
                    HoughVote::PointsTable => (1, 4),
                };
                let mut entries = vec![
                    entry(0, &uniform),
                    entry(table_at, &table),
                    entry(2, &list.list.points),
                    entry(3, &list.list.count),
                    entry(accum_at, &accum),
                    entry(9, &hot),
                ];
                if rows_head {
                    entries.push(wgpu::BindGroupEntry {
                        binding: 12,
                        resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                            buffer: &list.list.points,
                            offset: 0,
                            size: std::num::NonZeroU64::new(HEAD_POINT_BYTES),
                        }),
                    });
                }
                group(self.vote_pipeline(vote, rows_head), &entries)
            },
            prepare_peaks: group(
                &self.prepare_peaks,
                &[entry(0, &uniform), entry(5, &indirect), entry(9, &hot)],
            ),
            peaks_hot: group(
                &self.peaks_hot,
                &[
                    entry(0, &uniform),
                    entry(4, &accum),
                    entry(6, &cand),
                    entry(7, &result),
                    entry(9, &hot),
                ],
            ),
            peaks: group(
                &self.peaks,
                &[
                    entry(0, &uniform),
                    entry(4, &accum),
                    entry(6, &cand),
                    entry(7, &result),
                ],
            ),
            rank: group(
                &self.rank,
                &[
                    entry(0, &uniform),
                    entry(4, &accum),
                    entry(6, &cand),
                    entry(7, &result),
                ],
            ),
        };
        Ok(HoughBinding {
            clear_groups: {
                // 16 cells (64 bytes) an invocation, in rows of at most the device's
                // workgroups per dimension.
                let g = groups(accum_bytes.div_ceil(64) as u32, 64);
                [g.min(max_groups), groups(g, max_groups)]
            },
            rank_groups: groups(CANDIDATE_CAPACITY, 64),
            row_groups: groups(grid.numangle, ROW_GROUP),
            rows_head,
            grid,
            vote,
            groups: groups_,
            indirect,
            accum,
            result,
            hot,
            k,
            max_lines: params.max_lines,
            _buffers: [uniform, table, cand],
        })
    }

    fn vote_pipeline(&self, vote: HoughVote, rows_head: bool) -> &wgpu::ComputePipeline {
        match vote {
            HoughVote::Points => &self.vote_trig,
            HoughVote::PointsTable => &self.vote,
            HoughVote::Rows if rows_head => &self.vote_rows_head,
            HoughVote::Rows => &self.vote_rows,
        }
    }

    /// Clear, vote, peaks and ranking, all on the device.
    pub fn record(&self, pass: &mut wgpu::ComputePass<'_>, b: &HoughBinding) {
        pass.set_pipeline(&self.clear);
        pass.set_bind_group(0, &b.groups.clear, &[]);
        pass.dispatch_workgroups(b.clear_groups[0], b.clear_groups[1], 1);
        self.record_after_reset(pass, b);
    }

    /// What the `clear` kernel zeroes (the accumulator, the peak and hot-cell counts), as
    /// buffer clears: outside any pass, before [`Self::record_after_reset`]. For a frame
    /// pipeline, whose encoder is at hand: on lavapipe a buffer clear is a `memset`, while the
    /// kernel stores lane by lane (6 million instructions a 1280x720 frame's accumulator).
    pub fn reset(&self, encoder: &mut wgpu::CommandEncoder, b: &HoughBinding) {
        encoder.clear_buffer(&b.accum, 0, None);
        encoder.clear_buffer(&b.result, 0, Some(4));
        encoder.clear_buffer(&b.hot, 0, Some(4));
    }

    /// [`Self::record`] without its clear: after [`Self::reset`] in the same encoder.
    pub fn record_after_reset(&self, pass: &mut wgpu::ComputePass<'_>, b: &HoughBinding) {
        let g = &b.groups;
        // An invocation an angle needs no dispatch size from the edge count.
        let by_angle = b.vote == HoughVote::Rows;
        if !by_angle {
            pass.set_pipeline(&self.prepare);
            pass.set_bind_group(0, &g.prepare, &[]);
            pass.dispatch_workgroups(1, 1, 1);
        }
        pass.set_pipeline(self.vote_pipeline(b.vote, b.rows_head));
        pass.set_bind_group(0, &g.vote, &[]);
        if by_angle {
            pass.dispatch_workgroups(b.row_groups, 1, 1);
        } else {
            pass.dispatch_workgroups_indirect(&b.indirect, 0);
        }
        pass.set_pipeline(&self.prepare_peaks);
        pass.set_bind_group(0, &g.prepare_peaks, &[]);
        pass.dispatch_workgroups(1, 1, 1);
        // One of the two has no workgroups: the listed cells, or the scan when they overflowed.
        pass.set_pipeline(&self.peaks_hot);
        pass.set_bind_group(0, &g.peaks_hot, &[]);
        pass.dispatch_workgroups_indirect(&b.indirect, 12);
        pass.set_pipeline(&self.peaks);
        pass.set_bind_group(0, &g.peaks, &[]);
        pass.dispatch_workgroups_indirect(&b.indirect, 24);
        pass.set_pipeline(&self.rank);
        pass.set_bind_group(0, &g.rank, &[]);
        pass.dispatch_workgroups(b.rank_groups, 1, 1);
    }
}

impl HoughBinding {
    /// Bytes [`Self::read_peaks`] reads back.
    pub fn readback_bytes(&self) -> u64 {
        4 + 8 * self.k as u64
    }

    /// Copies the peaks into `readback` at `offset` (in the frame's own submission).
    pub fn copy_result(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        readback: &Readback,
        offset: u64,
    ) {
        readback.copy(encoder, &self.result, 0, offset, self.readback_bytes());
    }

    /// The peaks `(accumulator index, votes)`, strongest first (one read-back).
    pub fn read_peaks(&self, ctx: &GpuContext) -> Result<Vec<(usize, u32)>> {
        let bytes = read_buffer(ctx, &self.result, 0, self.readback_bytes())?;
        self.parse_peaks(&bytes)
    }

    /// The lines from the bytes [`Self::copy_result`] copied.
    pub fn parse_lines(&self, bytes: &[u8]) -> Result<Vec<HoughLine>> {
        Ok(self
            .parse_peaks(bytes)?
            .into_iter()
            .map(|(i, v)| self.grid.line(i, v))
            .collect())
    }

    fn parse_peaks(&self, bytes: &[u8]) -> Result<Vec<(usize, u32)>> {
        let words = u32s(bytes);
        let found = words.first().copied().unwrap_or(0);
        if found > CANDIDATE_CAPACITY {
            return Err(Error::param(
                "threshold",
                format!(
                    "{found} local maxima exceed the GPU's {CANDIDATE_CAPACITY}; raise the threshold"
                ),
            ));
        }
        if found as usize > self.k as usize && self.max_lines > self.k as usize {
            return Err(Error::param(
                "max_lines",
                format!(
                    "{found} lines found, the GPU returns at most {GPU_MAX_LINES}; set max_lines or raise the threshold"
                ),
            ));
        }
        let n = (found as usize).min(self.k as usize);
        Ok(words[1..1 + 2 * n]
            .chunks_exact(2)
            .map(|c| (c[1] as usize, c[0]))
            .collect())
    }

    pub fn read_lines(&self, ctx: &GpuContext) -> Result<Vec<HoughLine>> {
        let bytes = read_buffer(ctx, &self.result, 0, self.readback_bytes())?;
        self.parse_lines(&bytes)
    }

    /// The whole accumulator (parity tests only; it is megabytes).
    pub fn download_accumulator(&self, ctx: &GpuContext) -> Result<Vec<u32>> {
        Ok(u32s(&read_buffer(
            ctx,
            &self.accum,
            0,
            self.grid.cells() as u64 * 4,
        )?))
    }
}

/// Edge map to lines on the GPU, keeping the stages for repeated frames.
#[derive(Debug)]
pub struct HoughRun {
    pub list_stage: EdgeListStage,
    pub hough_stage: HoughStage,
    pub image: GpuImage,
    pub list: EdgeListBinding,
    pub hough: HoughBinding,
}

impl HoughRun {
    pub fn new(
        ctx: &GpuContext,
        edges: &Gray8,
        params: &HoughConfig,
        roi: Option<&crate::stages::edge_list::Roi>,
    ) -> Result<Self> {
        let list_stage = EdgeListStage::new(ctx);
        let hough_stage = HoughStage::new(ctx);
        let image = GpuImage::upload_gray(ctx, "hough edges", edges)?;
        let list = list_stage.bind(ctx, &image, roi)?;
        let hough = hough_stage.bind(ctx, &list, edges.width, edges.height, params)?;
        Ok(Self {
            list_stage,
            hough_stage,
            image,
            list,
            hough,
        })
    }

    pub fn run(&self, ctx: &GpuContext) {
        self.list_stage.run(ctx, &self.list);
        ctx.run_pass("hough", |pass| self.hough_stage.record(pass, &self.hough));
    }
}

/// One-shot convenience: upload an edge map, compact, vote, find peaks, read the lines.
pub fn hough_lines(
    ctx: &GpuContext,
    edges: &Gray8,
    params: &HoughConfig,
) -> Result<Vec<HoughLine>> {
    let run = HoughRun::new(ctx, edges, params, None)?;
    run.run(ctx);
    run.hough.read_lines(ctx)
}

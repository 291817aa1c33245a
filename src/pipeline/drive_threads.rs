//! The CPU path across cores: the frames of a drive run through copies of one
//! [`CpuFramePipeline`] in parallel, a bounded window at a time, and come back in submission
//! order. Every frame is processed from its own pixels and the warp in force for it (resolved in
//! submission order before the window runs), so the outputs are the same bytes on any number of
//! threads, one included.

use std::sync::Mutex;

use rayon::prelude::*;

use super::cpu::{check_frame, CpuFramePipeline};
use super::{FrameConfig, FrameOutput};
use crate::error::{Error, Result};
use crate::frame::Rgba8;
use crate::stages::warp::WarpConfig;

/// Frames queued per worker thread before a window runs: enough to keep every core busy when
/// frames differ in cost, few enough that memory stays a handful of frames per core.
const FRAMES_PER_THREAD: usize = 2;

/// Most worker threads (a bound on the window's memory too).
pub const MAX_THREADS: usize = 256;

/// A copy of `frame` in one of `spare`'s buffers where one has its size (a frame copied, not
/// allocated and page-faulted anew), else a new one.
pub(super) fn copy_into_spare(spare: &mut Vec<Rgba8>, frame: &Rgba8) -> Rgba8 {
    match spare.pop() {
        Some(mut buffer) if buffer.data.len() == frame.data.len() => {
            buffer.data.copy_from_slice(&frame.data);
            (buffer.width, buffer.height) = (frame.width, frame.height);
            buffer
        }
        _ => frame.clone(),
    }
}

/// Frames across cores (see the module docs).
#[derive(Debug)]
pub struct CpuFrameWindow {
    pipeline: CpuFramePipeline,
    /// One pipeline per worker thread, kept across windows: its buffers (and its warp map,
    /// for a fixed camera) serve every frame that thread runs. The locks are never contended:
    /// worker i only takes `workers[i]`.
    workers: Vec<Mutex<CpuFramePipeline>>,
    /// The configuration with the warp in force (the latest one submitted).
    config: FrameConfig,
    pool: rayon::ThreadPool,
    window: usize,
    queued: Vec<(u64, Rgba8, WarpConfig)>,
    /// Frame buffers of earlier windows, refilled by later frames: a frame is copied into one,
    /// not allocated (and page-faulted) anew.
    spare: Vec<Rgba8>,
}

impl CpuFrameWindow {
    /// `threads`: worker threads (0: one per core).
    pub fn new(config: FrameConfig, threads: usize) -> Result<Self> {
        if threads > MAX_THREADS {
            return Err(Error::param(
                "threads",
                format!("{threads} (must be 0..={MAX_THREADS}; 0 is one per core)"),
            ));
        }
        let pipeline = CpuFramePipeline::new(config.clone())?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("birdseye-frames-{i}"))
            .build()
            .map_err(|source| Error::Threads { source })?;
        let window = FRAMES_PER_THREAD * pool.current_num_threads().max(1);
        let workers = (0..pool.current_num_threads().max(1))
            .map(|_| Mutex::new(pipeline.clone()))
            .collect();
        Ok(Self {
            pipeline,
            workers,
            config,
            pool,
            window,
            queued: Vec::with_capacity(window),
            spare: Vec::with_capacity(window),
        })
    }

    /// Worker threads.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Queues frame `index` (with a new warp from this frame on, if given; checked now, so a
    /// bad frame or warp is this call's error) and returns the outputs of a full window.
    pub fn submit(
        &mut self,
        index: u64,
        frame: &Rgba8,
        warp: Option<&WarpConfig>,
    ) -> Result<Vec<FrameOutput>> {
        check_frame(&self.config, frame)?;
        if let Some(w) = warp {
            self.config.update_warp(w)?;
        }
        let copy = copy_into_spare(&mut self.spare, frame);
        self.queued.push((index, copy, self.config.warp.clone()));
        if self.queued.len() >= self.window {
            self.run()
        } else {
            Ok(Vec::new())
        }
    }

    /// The outputs of every queued frame, in submission order.
    pub fn finish(&mut self) -> Result<Vec<FrameOutput>> {
        self.run()
    }

    /// One frame, synchronously (after the queued ones, whose outputs are dropped: call
    /// [`finish`](Self::finish) first to keep them).
    pub fn process(
        &mut self,
        index: u64,
        frame: &Rgba8,
        warp: Option<&WarpConfig>,
    ) -> Result<FrameOutput> {
        self.queued.clear();
        if let Some(w) = warp {
            self.config.update_warp(w)?;
        }
        self.pipeline.process(index, frame, Some(&self.config.warp))
    }

    fn run(&mut self) -> Result<Vec<FrameOutput>> {
        let workers = &self.workers;
        let jobs = &self.queued;
        let outputs: Vec<Result<FrameOutput>> = self.pool.install(|| {
            jobs.par_iter()
                .map(|(index, frame, warp)| {
                    let worker = rayon::current_thread_index().unwrap_or(0) % workers.len();
                    // A worker that panicked mid-frame left only scratch memory behind: every
                    // buffer is rewritten before it is read.
                    let mut pipeline = workers[worker]
                        .lock()
                        .unwrap_or_else(|poisoned| poisoned.into_inner());
                    pipeline.process(*index, frame, Some(warp))
                })
                .collect()
        });
        self.spare
            .extend(self.queued.drain(..).map(|(_, frame, _)| frame));
        outputs.into_iter().collect()
    }
}

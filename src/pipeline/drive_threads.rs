//! The CPU path across cores: the frames of a drive stream through worker threads, each with
//! its own copy of one [`CpuFramePipeline`], and come back in submission order. Every frame is
//! processed from its own pixels and the warp in force for it (resolved in submission order on
//! the caller's thread), so the outputs are the same bytes on any number of threads, one
//! included.
//!
//! The workers take frames as they come, from one queue: while they work, the caller goes on
//! with its own share of a drive (reading or rendering the next frames, the lane fit, the
//! overlays) and `submit` returns whatever has come back by then, in order. It waits only when
//! [`FRAMES_PER_THREAD`] frames a worker are out, which bounds the memory.

use std::collections::{BTreeMap, VecDeque};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;

use super::cpu::{check_frame, CpuFramePipeline};
use super::{FrameConfig, FrameOutput};
use crate::error::{Error, Result};
use crate::frame::Rgba8;
use crate::stages::warp::WarpConfig;

/// Frames out per worker thread (submitted, not yet handed back): enough to keep every core
/// busy while the caller does its own work and when frames differ in cost, few enough that
/// memory stays a handful of frames per core.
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

/// What comes back from threads in any order, handed on in submission order: values under
/// consecutive sequence numbers from 0, each put once. The frame workers' outputs and the
/// device queues' (`gpu_queues`) go through one.
#[derive(Debug)]
pub(super) struct InOrder<T> {
    /// The sequence number handed on next.
    next: u64,
    /// Values that came back ahead of an earlier one's.
    early: BTreeMap<u64, T>,
}

impl<T> Default for InOrder<T> {
    fn default() -> Self {
        Self {
            next: 0,
            early: BTreeMap::new(),
        }
    }
}

impl<T> InOrder<T> {
    pub(super) fn put(&mut self, seq: u64, value: T) {
        self.early.insert(seq, value);
    }

    /// The next value in submission order, if it has come back.
    pub(super) fn pop(&mut self) -> Option<T> {
        let value = self.early.remove(&self.next)?;
        self.next += 1;
        Some(value)
    }

    /// How many values have been handed on.
    pub(super) fn handed_on(&self) -> u64 {
        self.next
    }
}

/// A frame for a worker, under the caller's sequence number.
struct Job {
    seq: u64,
    index: u64,
    frame: Rgba8,
    warp: WarpConfig,
}

/// A frame done: its output, and its pixel buffer back for reuse.
struct Done {
    seq: u64,
    output: Result<FrameOutput>,
    frame: Rgba8,
}

/// Frames across cores (see the module docs).
pub struct CpuFrameWindow {
    /// Checks frames, holds the warp in force (the latest one submitted) and runs `process`.
    pipeline: CpuFramePipeline,
    config: FrameConfig,
    jobs: Option<mpsc::Sender<Job>>,
    done: mpsc::Receiver<Done>,
    workers: Vec<JoinHandle<()>>,
    /// Most frames out at once (submitted, not yet handed on by `finished`).
    window: usize,
    /// The next frame's sequence number.
    next_seq: u64,
    /// Outputs back from the workers, put in submission order.
    finished: InOrder<Result<FrameOutput>>,
    /// Outputs in submission order, not yet handed back.
    ready: VecDeque<Result<FrameOutput>>,
    /// Frame buffers of earlier frames, refilled by later ones: a frame is copied into one,
    /// not allocated (and page-faulted) anew.
    spare: Vec<Rgba8>,
}

impl std::fmt::Debug for CpuFrameWindow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CpuFrameWindow")
            .field("threads", &self.workers.len())
            .field("window", &self.window)
            .field("out", &(self.next_seq - self.finished.handed_on()))
            .finish_non_exhaustive()
    }
}

impl CpuFrameWindow {
    /// `threads`: worker threads (0: one per core, as rayon counts them).
    pub fn new(config: FrameConfig, threads: usize) -> Result<Self> {
        if threads > MAX_THREADS {
            return Err(Error::param(
                "threads",
                format!("{threads} (must be 0..={MAX_THREADS}; 0 is one per core)"),
            ));
        }
        let pipeline = CpuFramePipeline::new(config.clone())?;
        let count = if threads == 0 {
            rayon::current_num_threads().clamp(1, MAX_THREADS)
        } else {
            threads
        };
        let (jobs, inbox) = mpsc::channel::<Job>();
        let inbox = Arc::new(Mutex::new(inbox));
        let (done_tx, done) = mpsc::channel();
        let mut window = Self {
            pipeline,
            config,
            jobs: Some(jobs),
            done,
            workers: Vec::with_capacity(count),
            window: FRAMES_PER_THREAD * count,
            next_seq: 0,
            finished: InOrder::default(),
            ready: VecDeque::new(),
            spare: Vec::with_capacity(FRAMES_PER_THREAD * count),
        };
        for i in 0..count {
            let worker = window.pipeline.clone();
            let (inbox, done_tx) = (Arc::clone(&inbox), done_tx.clone());
            let thread = std::thread::Builder::new()
                .name(format!("birdseye-frames-{i}"))
                .spawn(move || serve(worker, &inbox, &done_tx))
                .map_err(|e| Error::param("threads", format!("cannot start a worker: {e}")))?;
            // On an error here, dropping `window` closes the queue and joins those started.
            window.workers.push(thread);
        }
        Ok(window)
    }

    /// Worker threads.
    pub fn threads(&self) -> usize {
        self.workers.len()
    }

    /// Queues frame `index` (with a new warp from this frame on, if given; checked now, so a
    /// bad frame or warp is this call's error) and returns the outputs that have come back
    /// since the last call, in submission order; it waits for the oldest only when the window
    /// is full.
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
        let frame = copy_into_spare(&mut self.spare, frame);
        let job = Job {
            seq: self.next_seq,
            index,
            frame,
            warp: self.config.warp.clone(),
        };
        self.jobs
            .as_ref()
            .ok_or_else(stopped)?
            .send(job)
            .map_err(|_| stopped())?;
        self.next_seq += 1;
        while let Ok(done) = self.done.try_recv() {
            self.take(done);
        }
        while self.next_seq - self.finished.handed_on() >= self.window as u64 {
            let done = self.done.recv().map_err(|_| stopped())?;
            self.take(done);
        }
        self.hand_back(false)
    }

    /// The outputs of every frame still out, in submission order (an error of any of them is
    /// this call's error).
    pub fn finish(&mut self) -> Result<Vec<FrameOutput>> {
        while self.finished.handed_on() < self.next_seq {
            let done = self.done.recv().map_err(|_| stopped())?;
            self.take(done);
        }
        self.hand_back(true)
    }

    /// One frame, synchronously (after the frames still out, whose outputs are dropped: call
    /// [`finish`](Self::finish) first to keep them).
    pub fn process(
        &mut self,
        index: u64,
        frame: &Rgba8,
        warp: Option<&WarpConfig>,
    ) -> Result<FrameOutput> {
        let _ = self.finish();
        self.ready.clear();
        if let Some(w) = warp {
            self.config.update_warp(w)?;
        }
        self.pipeline.process(index, frame, Some(&self.config.warp))
    }

    /// A frame back from a worker: its output put in order (with any that waited for it), its
    /// buffer kept for a later frame.
    fn take(&mut self, done: Done) {
        self.finished.put(done.seq, done.output);
        if self.spare.len() < self.window {
            self.spare.push(done.frame);
        }
        while let Some(output) = self.finished.pop() {
            self.ready.push_back(output);
        }
    }

    /// The outputs in order up to the first error; that error, where it comes first (or, at
    /// the end, anywhere). The outputs after an error wait for the next call.
    fn hand_back(&mut self, last: bool) -> Result<Vec<FrameOutput>> {
        let mut outputs = Vec::with_capacity(self.ready.len());
        while let Some(next) = self.ready.pop_front() {
            match next {
                Ok(output) => outputs.push(output),
                Err(e) if outputs.is_empty() || last => return Err(e),
                Err(e) => {
                    self.ready.push_front(Err(e));
                    break;
                }
            }
        }
        Ok(outputs)
    }
}

impl Drop for CpuFrameWindow {
    fn drop(&mut self) {
        // A closed queue ends every worker once its frame is done.
        self.jobs = None;
        for worker in self.workers.drain(..) {
            let _ = worker.join();
        }
    }
}

/// A worker: frames from the shared queue until it closes. A panic in the pipeline becomes
/// that frame's error, so the caller never waits for an answer that cannot come.
fn serve(
    mut pipeline: CpuFramePipeline,
    inbox: &Mutex<mpsc::Receiver<Job>>,
    done: &mpsc::Sender<Done>,
) {
    loop {
        let job = {
            let inbox = inbox
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner());
            inbox.recv()
        };
        let Ok(job) = job else {
            return; // the window is gone
        };
        let output = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pipeline.process(job.index, &job.frame, Some(&job.warp))
        }))
        .unwrap_or_else(|_| {
            // The worker goes on with a pipeline of the same configuration, fresh buffers and
            // no warp map: nothing the panic left half done is read again.
            pipeline = pipeline.clone();
            Err(Error::param(
                "threads",
                format!("a worker's pipeline panicked on frame {}", job.index),
            ))
        });
        let reply = Done {
            seq: job.seq,
            output,
            frame: job.frame,
        };
        if done.send(reply).is_err() {
            return;
        }
    }
}

/// Every worker has stopped (only a panic outside a frame can do that).
fn stopped() -> Error {
    Error::param("threads", "the frame workers have stopped")
}

//! Frames across device queues. A queue runs its submissions one after another, so frames in
//! flight on one [`GpuFramePipeline`] overlap the host's work (upload, readback, the lane fit)
//! with the device's, but never one frame's kernels with another's. [`GpuQueues`] gives each of
//! its queues a device of its own on the same adapter (wgpu has one queue a device) and a
//! [`GpuFramePipeline`] on it, driven by a host thread of its own; frames go to the queues in
//! turn and come back in submission order.
//!
//! Where that pays: a device whose single frame leaves part of it idle. On lavapipe one queue
//! keeps about 1.6-1.7 of 2 cores busy (a dispatch's last workgroups, the small dispatches of
//! the hysteresis and the lists, the queue thread's own work between dispatches); two queues,
//! whose devices have their own workers, 1.8-1.85, for 1.04-1.16x the frames per second in the
//! runs of the host's slow state for lavapipe and none in its fast state (each frame's kernels
//! take longer, sharing the cores; `docs/speed-log.md`). A real GPU at 1280x720
//! runs many small dispatches, each far from filling it; no real GPU has measured this here.
//! The cost: every queue builds its own pipelines and keeps its own working set, and the caller
//! copies each frame once for the queue's thread.
//!
//! Every frame is processed from its own pixels with the warp in force for it (resolved in
//! submission order on the caller's thread, and sent to each queue with the first frame it gets
//! after a change), so the outputs are the same bytes on any number of queues, one included.

use std::collections::VecDeque;
use std::sync::mpsc;
use std::thread::JoinHandle;

use super::cpu::check_frame;
use super::drive_threads::{copy_into_spare, InOrder};
use super::gpu::{DeviceTimes, GpuFramePipeline, GpuPipelineStats};
use super::{FrameConfig, FrameOutput};
use crate::error::{Error, Result};
use crate::frame::Rgba8;
use crate::gpu::GpuContext;
use crate::stages::warp::WarpConfig;

/// Most device queues (each one a device, a host thread and a frame's working set).
pub const MAX_QUEUES: usize = 8;

/// What the caller's thread sends a queue's thread (one at a time, so the size of a frame's
/// message does not matter).
#[allow(clippy::large_enum_variant)]
enum Job {
    /// A frame, under the caller's sequence number; the warp where it changed for this queue.
    Frame {
        seq: u64,
        frame: Rgba8,
        warp: Option<WarpConfig>,
    },
    /// Every frame still in flight on the queue, then its counters.
    Finish,
}

/// What a queue's thread sends back.
enum Done {
    /// A frame was queued (its pixel buffer returned for reuse); the outputs complete then.
    Submitted {
        outputs: Result<Vec<FrameOutput>>,
        spare: Option<Rgba8>,
    },
    Finished {
        outputs: Result<Vec<FrameOutput>>,
        stats: GpuPipelineStats,
        device_times: Option<DeviceTimes>,
    },
}

/// One queue: its thread and the channel to it.
struct Queue {
    jobs: Option<mpsc::SyncSender<Job>>,
    thread: Option<JoinHandle<()>>,
    /// The warp generation this queue's pipeline has.
    warp_generation: u64,
    stats: GpuPipelineStats,
    device_times: Option<DeviceTimes>,
}

/// Frames across device queues (see the module docs).
pub struct GpuQueues {
    queues: Vec<Queue>,
    done: mpsc::Receiver<(usize, Done)>,
    /// Checks frames, and holds the warp in force (the latest one submitted).
    config: FrameConfig,
    warp_generation: u64,
    in_flight: usize,
    readback_bytes: u64,
    /// The caller's indices of the submitted frames whose outputs have not been returned, in
    /// submission order (sequence numbers `complete.handed_on()` on).
    pending: VecDeque<u64>,
    /// The queues' outputs, under their sequence numbers, put in submission order.
    complete: InOrder<FrameOutput>,
    next_seq: u64,
    /// Frame buffers the queues are done with, refilled by later frames.
    spare: Vec<Rgba8>,
}

impl std::fmt::Debug for GpuQueues {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuQueues")
            .field("queues", &self.queues.len())
            .field("in_flight", &self.in_flight)
            .field("pending", &self.pending.len())
            .finish()
    }
}

impl GpuQueues {
    /// `queues` devices on `ctx`'s adapter (the first is `ctx`'s own), each with a pipeline of
    /// `in_flight` frames in flight.
    pub fn new(
        ctx: &GpuContext,
        config: FrameConfig,
        queues: usize,
        in_flight: usize,
    ) -> Result<Self> {
        Self::on_devices(&Self::open_devices(ctx, queues)?, config, in_flight)
    }

    /// `queues` devices on `ctx`'s adapter, `ctx`'s own first: what [`on_devices`](Self::on_devices)
    /// takes, for a caller that keeps them across several `GpuQueues`.
    pub fn open_devices(ctx: &GpuContext, queues: usize) -> Result<Vec<GpuContext>> {
        check_queue_count(queues)?;
        let mut devices = vec![ctx.clone()];
        for _ in 1..queues {
            devices.push(ctx.another_device()?);
        }
        Ok(devices)
    }

    /// A queue on each of `devices` (contexts the caller keeps: a context builds its pipelines
    /// once, so a second `GpuQueues` on the same devices starts without compiling anything).
    pub fn on_devices(
        devices: &[GpuContext],
        config: FrameConfig,
        in_flight: usize,
    ) -> Result<Self> {
        let queues = devices.len();
        check_queue_count(queues)?;
        let pipelines = devices
            .iter()
            .map(|device| GpuFramePipeline::new(device, config.clone(), in_flight))
            .collect::<Result<Vec<_>>>()?;
        let readback_bytes = pipelines[0].readback_bytes();
        let (done_tx, done) = mpsc::channel();
        let mut started = Vec::with_capacity(queues);
        for (q, pipeline) in pipelines.into_iter().enumerate() {
            // One job waiting a queue: the caller runs ahead of a queue by at most its frames
            // in flight and that one, so memory stays bounded.
            let (jobs, inbox) = mpsc::sync_channel(1);
            let done_tx = done_tx.clone();
            let thread = std::thread::Builder::new()
                .name(format!("birdseye-queue-{q}"))
                .spawn(move || serve(q, pipeline, inbox, done_tx))
                .map_err(|e| {
                    Error::param(
                        "queues",
                        format!("cannot start device queue {q}'s thread: {e}"),
                    )
                })?;
            started.push(Queue {
                jobs: Some(jobs),
                thread: Some(thread),
                warp_generation: 0,
                stats: GpuPipelineStats::default(),
                device_times: None,
            });
        }
        Ok(Self {
            queues: started,
            done,
            config,
            warp_generation: 0,
            in_flight,
            readback_bytes,
            pending: VecDeque::new(),
            complete: InOrder::default(),
            next_seq: 0,
            spare: Vec::new(),
        })
    }

    pub fn queues(&self) -> usize {
        self.queues.len()
    }

    /// Frames in flight on each queue.
    pub fn in_flight(&self) -> usize {
        self.in_flight
    }

    /// Bytes read back per frame (the same on every queue).
    pub fn readback_bytes(&self) -> u64 {
        self.readback_bytes
    }

    /// Every queue's counters together, as of the last [`finish`](Self::finish).
    pub fn stats(&self) -> GpuPipelineStats {
        self.queues
            .iter()
            .fold(GpuPipelineStats::default(), |a, q| GpuPipelineStats {
                frames: a.frames + q.stats.frames,
                device_waits: a.device_waits + q.stats.device_waits,
                resumed_frames: a.resumed_frames + q.stats.resumed_frames,
                mapped_warps: a.mapped_warps + q.stats.mapped_warps,
                run_map_builds: a.run_map_builds + q.stats.run_map_builds,
            })
    }

    /// Every queue's device times together (each frame's on its own queue), as of the last
    /// [`finish`](Self::finish); `None` where the adapter has no timestamps.
    pub fn device_times(&self) -> Option<DeviceTimes> {
        let mut all: Option<DeviceTimes> = None;
        for t in self.queues.iter().filter_map(|q| q.device_times.as_ref()) {
            let sum = all.get_or_insert_with(DeviceTimes::default);
            sum.frames += t.frames;
            for (s, x) in sum.total_ms.iter_mut().zip(t.total_ms) {
                if let Some(x) = x {
                    *s = Some(s.unwrap_or(0.0) + x);
                }
            }
        }
        all
    }

    /// Queues frame `index` (with a new warp from this frame on, if given; checked now, so a
    /// bad frame or warp is this call's error) and returns the outputs complete now, in
    /// submission order.
    pub fn submit(
        &mut self,
        index: u64,
        frame: &Rgba8,
        warp: Option<&WarpConfig>,
    ) -> Result<Vec<FrameOutput>> {
        check_frame(&self.config, frame)?;
        if let Some(w) = warp {
            self.config.update_warp(w)?;
            self.warp_generation += 1;
        }
        let copy = copy_into_spare(&mut self.spare, frame);
        let seq = self.next_seq;
        self.next_seq += 1;
        let q = (seq % self.queues.len() as u64) as usize;
        let queue = &mut self.queues[q];
        let warp = (queue.warp_generation != self.warp_generation).then(|| {
            queue.warp_generation = self.warp_generation;
            self.config.warp.clone()
        });
        self.pending.push_back(index);
        send(
            queue,
            q,
            Job::Frame {
                seq,
                frame: copy,
                warp,
            },
        )?;
        // Whatever the queues have finished meanwhile, without waiting.
        let mut first_error = None;
        while let Ok((q, done)) = self.done.try_recv() {
            if let Err(e) = self.take(q, done) {
                first_error.get_or_insert(e);
            }
        }
        match first_error {
            Some(e) => Err(e),
            None => Ok(self.ready()),
        }
    }

    /// The outputs of every frame still in flight, in submission order.
    pub fn finish(&mut self) -> Result<Vec<FrameOutput>> {
        for (q, queue) in self.queues.iter_mut().enumerate() {
            send(queue, q, Job::Finish)?;
        }
        let mut first_error = None;
        let mut finished = 0;
        while finished < self.queues.len() {
            // Every queue's thread answers each job, a panic included (`serve`), so this ends.
            let (q, done) = self.done.recv().map_err(|_| gone(None))?;
            finished += matches!(done, Done::Finished { .. }) as usize;
            if let Err(e) = self.take(q, done) {
                first_error.get_or_insert(e);
            }
        }
        if let Some(e) = first_error {
            return Err(e);
        }
        let outputs = self.ready();
        if !self.pending.is_empty() {
            return Err(Error::param(
                "queues",
                format!(
                    "{} frames never came back from the device queues",
                    self.pending.len()
                ),
            ));
        }
        Ok(outputs)
    }

    /// One frame, synchronously (after the frames in flight, whose outputs are dropped: call
    /// [`finish`](Self::finish) first to keep them).
    pub fn process(
        &mut self,
        index: u64,
        frame: &Rgba8,
        warp: Option<&WarpConfig>,
    ) -> Result<FrameOutput> {
        self.finish()?;
        self.submit(index, frame, warp)?;
        self.finish()?
            .pop()
            .ok_or_else(|| Error::param("queues", "the frame did not come back"))
    }

    /// Files what a queue sent.
    fn take(&mut self, q: usize, done: Done) -> Result<()> {
        let outputs = match done {
            Done::Submitted { outputs, spare } => {
                self.spare.extend(spare);
                outputs
            }
            Done::Finished {
                outputs,
                stats,
                device_times,
            } => {
                self.queues[q].stats = stats;
                self.queues[q].device_times = device_times;
                outputs
            }
        };
        for out in outputs? {
            self.complete.put(out.index, out);
        }
        Ok(())
    }

    /// The outputs at the head of the submission order, under the caller's indices.
    fn ready(&mut self) -> Vec<FrameOutput> {
        let mut outputs = Vec::new();
        while let Some(mut out) = self.complete.pop() {
            // Every output handed on was submitted, so its caller's index is pending.
            if let Some(index) = self.pending.pop_front() {
                out.index = index;
            }
            outputs.push(out);
        }
        outputs
    }
}

impl Drop for GpuQueues {
    fn drop(&mut self) {
        for queue in &mut self.queues {
            // A closed channel ends the queue's thread once its job is done.
            queue.jobs = None;
        }
        for queue in &mut self.queues {
            if let Some(thread) = queue.thread.take() {
                let _ = thread.join();
            }
        }
    }
}

/// A queue's thread: its pipeline's frames, under the caller's sequence numbers.
fn serve(
    q: usize,
    mut pipeline: GpuFramePipeline,
    inbox: mpsc::Receiver<Job>,
    done: mpsc::Sender<(usize, Done)>,
) {
    while let Ok(job) = inbox.recv() {
        // A panic in the pipeline becomes this job's error and ends the thread, so the caller
        // never waits for an answer that cannot come.
        let finishing = matches!(job, Job::Finish);
        let answer = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| match job {
            Job::Frame { seq, frame, warp } => Done::Submitted {
                outputs: pipeline
                    .submit(seq, &frame, warp.as_ref())
                    .map(|o| o.into_iter().collect()),
                spare: Some(frame),
            },
            Job::Finish => Done::Finished {
                outputs: pipeline.finish(),
                stats: pipeline.stats(),
                device_times: pipeline.device_times().cloned(),
            },
        }));
        let (reply, stop) = match answer {
            Ok(reply) => (reply, false),
            Err(_) => {
                let outputs = Err(Error::param(
                    "queues",
                    format!("device queue {q}'s pipeline panicked"),
                ));
                let reply = if finishing {
                    Done::Finished {
                        outputs,
                        stats: GpuPipelineStats::default(),
                        device_times: None,
                    }
                } else {
                    Done::Submitted {
                        outputs,
                        spare: None,
                    }
                };
                (reply, true)
            }
        };
        if done.send((q, reply)).is_err() || stop {
            return; // the caller is gone, or the pipeline is in no state to go on
        }
    }
}

fn send(queue: &Queue, q: usize, job: Job) -> Result<()> {
    queue
        .jobs
        .as_ref()
        .ok_or_else(|| gone(Some(q)))?
        .send(job)
        .map_err(|_| gone(Some(q)))
}

fn check_queue_count(queues: usize) -> Result<()> {
    if queues == 0 || queues > MAX_QUEUES {
        return Err(Error::param(
            "queues",
            format!("{queues} (must be 1..={MAX_QUEUES})"),
        ));
    }
    Ok(())
}

/// A queue's thread ended (a panic in its pipeline).
fn gone(q: Option<usize>) -> Error {
    let which = q.map_or("a device queue".to_string(), |q| {
        format!("device queue {q}")
    });
    Error::param("queues", format!("the thread of {which} has stopped"))
}

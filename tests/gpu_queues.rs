//! Frames across device queues (`pipeline::gpu_queues`): the frames go to the queues in turn,
//! come back in submission order under the caller's indices, and are the same bytes as on one
//! queue, with the warp in force for each frame whichever queue saw it change.

mod common;

use std::sync::atomic::AtomicBool;

use birdseye::frame::Rgba8;
use birdseye::pipeline::drive::{run_drive, DriveEvent, DriveInput, DriveOptions};
use birdseye::pipeline::gpu_queues::{GpuQueues, MAX_QUEUES};
use birdseye::pipeline::{Backend, EdgeConfig, FrameConfig, FrameOutput, GpuFramePipeline};
use birdseye::stages::warp::WarpConfig;
use birdseye::Error;
use common::straight_lines1_warp as warp;

fn frame() -> Rgba8 {
    Rgba8::load(&common::opencv_ref("straight_lines1_decoded_bgr.png")).unwrap()
}

fn config() -> FrameConfig {
    FrameConfig {
        src_width: 1280,
        src_height: 720,
        warp: warp(0.0),
        blur_ksize: 5,
        blur_sigma: 0.0,
        read_back_bev: true,
        edges: Some(EdgeConfig::lanes(360)),
        lanes: Some(birdseye::stages::lane_features::LaneFeatureConfig::default()),
        read_back_bev_rgba: false,
    }
}

/// Frame `i`'s caller index, and the warp it brings (`None`: the one in force stays). The
/// changes fall on frames that go to different queues, and some queues see a frame under a
/// warp another queue was given.
fn plan(i: u64) -> (u64, Option<WarpConfig>) {
    let change = match i {
        0 => Some(0.0),
        3 => Some(9.0),
        4 => Some(18.0),
        8 => Some(4.0),
        _ => None,
    };
    (1000 + 7 * i, change.map(warp))
}

const FRAMES: u64 = 11;

/// Every frame's pixels differ a little (a moving dot), so that an output under the wrong
/// index would show.
fn frame_for(base: &Rgba8, i: u64) -> Rgba8 {
    let mut f = base.clone();
    let (x, y) = (400 + 40 * i as usize, 600);
    for dy in 0..6 {
        for dx in 0..6 {
            let p = ((y + dy) * f.width as usize + x + dx) * 4;
            f.data[p..p + 3].copy_from_slice(&[255, 255, 255]);
        }
    }
    f
}

fn one_queue(frames: &[Rgba8]) -> Vec<FrameOutput> {
    let ctx = common::gpu();
    let mut gpu = GpuFramePipeline::new(&ctx, config(), 2).unwrap();
    let mut outputs = Vec::new();
    for (i, f) in frames.iter().enumerate() {
        let (index, w) = plan(i as u64);
        outputs.extend(gpu.submit(index, f, w.as_ref()).unwrap());
    }
    outputs.extend(gpu.finish().unwrap());
    outputs
}

#[test]
fn frames_across_queues_come_back_in_order_and_equal_one_queue() {
    let base = frame();
    let frames: Vec<Rgba8> = (0..FRAMES).map(|i| frame_for(&base, i)).collect();
    let expected = one_queue(&frames);
    assert_eq!(expected.len(), FRAMES as usize);
    let indices: Vec<u64> = (0..FRAMES).map(|i| plan(i).0).collect();
    assert_eq!(
        expected.iter().map(|o| o.index).collect::<Vec<_>>(),
        indices
    );
    // The warps really differ, so a queue that missed a change would show.
    assert_ne!(expected[2].bev, expected[3].bev);
    assert_ne!(expected[3].bev, expected[4].bev);
    assert!(expected.iter().all(|o| !o.lane_points.is_empty()));

    let ctx = common::gpu();
    for (queues, in_flight) in [(2, 2), (3, 1)] {
        let mut gpu = GpuQueues::new(&ctx, config(), queues, in_flight).unwrap();
        assert_eq!(gpu.queues(), queues);
        let mut outputs = Vec::new();
        for (i, f) in frames.iter().enumerate() {
            let (index, w) = plan(i as u64);
            let done = gpu.submit(index, f, w.as_ref()).unwrap();
            // Memory stays bounded: a queue holds its frames in flight, the one its thread is
            // queueing and the one waiting for it; one more frame may be held behind them.
            assert!(
                i + 1 - (outputs.len() + done.len()) <= queues * (in_flight + 2) + 1,
                "{queues} queues: {} of {} frames back",
                outputs.len() + done.len(),
                i + 1
            );
            outputs.extend(done);
        }
        outputs.extend(gpu.finish().unwrap());
        assert_eq!(
            outputs.iter().map(|o| o.index).collect::<Vec<_>>(),
            indices,
            "{queues} queues: the outputs come back in submission order"
        );
        for (ours, theirs) in outputs.iter().zip(&expected) {
            assert!(
                ours == theirs,
                "{queues} queues, frame {}: not the one-queue output",
                ours.index
            );
        }
        let stats = gpu.stats();
        assert_eq!(stats.frames, FRAMES, "{queues} queues: {stats:?}");
        // A frame submitted after finish still runs, and process gives the one frame.
        let again = gpu.process(5, &frames[10], None).unwrap();
        assert_eq!(again.index, 5);
        assert_eq!(
            again,
            FrameOutput {
                index: 5,
                ..expected[10].clone()
            }
        );
    }
}

#[test]
fn bad_queue_counts_and_frames_are_errors_and_the_queues_go_on() {
    let ctx = common::gpu();
    for queues in [0, MAX_QUEUES + 1] {
        match GpuQueues::new(&ctx, config(), queues, 1) {
            Err(Error::InvalidParameter { name, .. }) => assert_eq!(name, "queues"),
            other => panic!("{queues} queues: {other:?}"),
        }
    }
    let mut gpu = GpuQueues::new(&ctx, config(), 2, 1).unwrap();
    let base = frame();
    let small = Rgba8::new(640, 360).unwrap();
    assert!(
        gpu.submit(1, &small, None).is_err(),
        "a frame of the wrong size"
    );
    let mut bad_warp = warp(0.0);
    bad_warp.out_width = 0;
    assert!(
        gpu.submit(2, &base, Some(&bad_warp)).is_err(),
        "a warp with no width"
    );
    let mut outputs = gpu.submit(3, &base, None).unwrap();
    outputs.extend(gpu.submit(4, &base, None).unwrap());
    outputs.extend(gpu.finish().unwrap());
    assert_eq!(outputs.iter().map(|o| o.index).collect::<Vec<_>>(), [3, 4]);
    assert_eq!(outputs[0].lines, outputs[1].lines);
    assert!(!outputs[0].lines.is_empty());
}

#[test]
fn a_drive_on_two_queues_writes_the_one_queue_results_and_survives_a_lost_device() {
    let dir = std::env::temp_dir().join(format!("birdseye-gpu-queues-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // The built-in drive: its IMU gives every frame a homography of its own.
    let options = |name: &str, queues: usize| DriveOptions {
        input: DriveInput::Builtin,
        frames: Some(10),
        queues,
        in_flight: 2,
        results: Some(dir.join(format!("{name}.jsonl"))),
        ..Default::default()
    };
    let stop = AtomicBool::new(false);
    let read = |name: &str| std::fs::read_to_string(dir.join(format!("{name}.jsonl"))).unwrap();
    run_drive(
        &options("one", 1),
        &Backend::Gpu(common::gpu()),
        &stop,
        &mut |_| {},
    )
    .unwrap();
    let two = run_drive(
        &options("two", 2),
        &Backend::Gpu(common::gpu()),
        &stop,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(two.frames_ok, 10);
    assert_eq!(read("one").lines().count(), 10);
    assert_eq!(
        read("one"),
        read("two"),
        "the same bytes on one queue and two"
    );

    // The first queue's device destroyed mid-drive: the frames in flight on both queues run
    // again on the CPU twins, and the records but the switch note are the same.
    let ctx = common::gpu();
    let device = ctx.device.clone();
    let lost = run_drive(
        &options("lost", 2),
        &Backend::Gpu(ctx),
        &stop,
        &mut |event| {
            if let DriveEvent::FrameDone { frames_ok: 3, .. } = event {
                device.destroy()
            }
        },
    )
    .unwrap();
    assert_eq!(lost.frames_ok, 10, "{:?}", lost.failures);
    assert!(lost.device_switch.is_some());
    let strip = |text: String| -> Vec<serde_json::Value> {
        text.lines()
            .map(|l| {
                let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
                v["warnings"]
                    .as_array_mut()
                    .unwrap()
                    .retain(|w| !w.as_str().unwrap_or("").contains("was lost"));
                v
            })
            .collect()
    };
    assert_eq!(strip(read("lost")), strip(read("one")));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn queues_on_an_applications_own_device_are_a_clear_error() {
    // A context made from the application's device has no adapter to open a second one on.
    let ctx = common::gpu();
    let info = ctx.device.adapter_info();
    let theirs =
        birdseye::gpu::GpuContext::from_device(ctx.device.clone(), ctx.queue.clone(), &info);
    let err = GpuQueues::new(&theirs, config(), 2, 1)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("a second device") && err.contains(&info.name),
        "{err}"
    );
    // One queue needs no second device.
    let mut one = GpuQueues::new(&theirs, config(), 1, 1).unwrap();
    assert_eq!(one.process(7, &frame(), None).unwrap().index, 7);
}

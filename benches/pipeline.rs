//! The whole frame pipeline (gray, undistort + bird's-eye warp, blur, Canny, edge list, Hough,
//! histogram, lane features) on 1280x720: the CPU twin (on one thread, in row bands on every
//! core, and with frames across the cores), and the GPU at 1, 3 and 8 frames in flight. Each iteration pushes a batch of frames through and waits for the last output (one
//! device wait a frame whatever the number in flight: `GpuPipelineStats`).
//!
//! Two groups: `frame_pipeline` submits the same decoded frame again and again (the device's
//! share alone), `drive_png_frames` does what a drive over image files does on the host for
//! each frame (decode the PNG, then the lane fit on the frame that comes back). With frames in
//! flight the host's decoding and fitting overlap the device's work on the frames before, so
//! the time per frame falls from 1 to 3 in flight; with one in flight they take turns.

#[macro_use]
mod common;

use birdseye::camera::{Distortion, Lens};
use birdseye::lanes::{BevGeometry, LaneFinder, LaneFinderConfig};
use birdseye::pipeline::{Backend, EdgeConfig, FrameConfig, FramePipeline};
use birdseye::stages::warp::{Border, WarpConfig};
use criterion::{criterion_group, Criterion, SamplingMode, Throughput};

const BATCH: u64 = 8;

fn config() -> FrameConfig {
    let lens = Lens::new(
        [[1157.0, 0.0, 667.0], [0.0, 1152.0, 386.0], [0.0, 0.0, 1.0]],
        Distortion::from_slice(&[-0.24, -0.05, 0.0, 0.0, 0.03]).expect("lens"),
    )
    .expect("lens");
    FrameConfig {
        src_width: 1280,
        src_height: 720,
        warp: WarpConfig {
            homography: common::udacity_bev_homography(),
            out_width: 1280,
            out_height: 720,
            border: Border::Constant([0, 0, 0, 255]),
            lens: Some(lens),
        },
        blur_ksize: 5,
        blur_sigma: 0.0,
        read_back_bev: false,
        edges: Some(EdgeConfig::lanes(720)),
        lanes: Some(birdseye::stages::lane_features::LaneFeatureConfig::default()),
        read_back_bev_rgba: false,
    }
}

fn run_batch(pipeline: &mut FramePipeline, frame: &birdseye::Rgba8) -> usize {
    let mut n = 0;
    for i in 0..BATCH {
        n += pipeline.submit(i, frame, None).expect("frame").len();
    }
    n + pipeline.finish().expect("finish").len()
}

/// One frame as a drive over PNG files has it: decoded from the file's bytes on the host.
fn decode(png: &[u8]) -> birdseye::Rgba8 {
    let img = image::load_from_memory(png).expect("png").to_rgba8();
    let (w, h) = img.dimensions();
    birdseye::Rgba8::from_vec(w, h, img.into_raw()).expect("frame")
}

/// A batch of the drive's host work around the pipeline: decode each frame, submit it, fit the
/// lanes of every frame that comes back.
fn run_drive_batch(pipeline: &mut FramePipeline, png: &[u8], finder: &mut LaneFinder) -> usize {
    let mut fitted = 0;
    let mut fit = |outputs: Vec<birdseye::pipeline::FrameOutput>| {
        for out in outputs {
            finder.process(&out.lane_points).expect("lanes");
            fitted += 1;
        }
    };
    for i in 0..BATCH {
        let frame = decode(png);
        fit(pipeline.submit(i, &frame, None).expect("frame"));
    }
    fit(pipeline.finish().expect("finish"));
    fitted
}

fn lane_finder() -> LaneFinder {
    let geometry =
        BevGeometry::new(1280, 720, 3.7 / 640.0, 30.0 / 720.0, 640.0, 719.5).expect("geometry");
    LaneFinder::new(LaneFinderConfig::default(), geometry).expect("finder")
}

fn drive_bench(c: &mut Criterion) {
    let path = common::data_dir().join("opencv_ref/straight_lines1_decoded_bgr.png");
    let png = std::fs::read(&path).expect("frame file");
    let mut group = c.benchmark_group("drive_png_frames_1280x720");
    group.throughput(Throughput::Elements(BATCH));
    // A batch takes seconds on a software GPU: a few equal samples, not a growing series.
    group.sampling_mode(SamplingMode::Flat).sample_size(10);
    let mut finder = lane_finder();
    let mut cpu = FramePipeline::new(&Backend::Cpu, config(), 1).expect("cpu pipeline");
    group.bench_function("cpu", |b| {
        b.iter(|| run_drive_batch(&mut cpu, &png, &mut finder))
    });
    let gpu = Backend::Gpu(common::gpu());
    for in_flight in [1, 3, 8] {
        let mut p = FramePipeline::new(&gpu, config(), in_flight).expect("gpu pipeline");
        assert_eq!(run_drive_batch(&mut p, &png, &mut finder), BATCH as usize);
        group.bench_function(format!("gpu_in_flight_{in_flight}"), |b| {
            b.iter(|| run_drive_batch(&mut p, &png, &mut finder))
        });
    }
    let mut p = FramePipeline::with_queues(&gpu, config(), 2, 3).expect("gpu queues");
    assert_eq!(run_drive_batch(&mut p, &png, &mut finder), BATCH as usize);
    group.bench_function("gpu_2_queues_in_flight_3", |b| {
        b.iter(|| run_drive_batch(&mut p, &png, &mut finder))
    });
    group.finish();
}

fn bench(c: &mut Criterion) {
    let frame = common::road_frame();
    let mut group = c.benchmark_group("frame_pipeline_1280x720");
    group.throughput(Throughput::Elements(BATCH));
    let mut cpu = FramePipeline::new(&Backend::Cpu, config(), 1).expect("cpu pipeline");
    group.bench_function("cpu", |b| b.iter(|| run_batch(&mut cpu, &frame)));
    // One frame at a time on every core, its banded stages in row bands (the least latency).
    let mut bands = FramePipeline::Cpu(
        birdseye::pipeline::CpuFramePipeline::new(config())
            .expect("cpu pipeline")
            .with_threads(birdseye::stages::bands::Threads::Pool),
    );
    group.bench_function("cpu_row_bands", |b| {
        b.iter(|| run_batch(&mut bands, &frame))
    });
    // Whole frames side by side, one a core (the most frames a second).
    let mut across = FramePipeline::CpuFrames(
        birdseye::pipeline::drive_threads::CpuFrameWindow::new(config(), 0).expect("cpu window"),
    );
    group.bench_function("cpu_frames_across_cores", |b| {
        b.iter(|| run_batch(&mut across, &frame))
    });
    let gpu = Backend::Gpu(common::gpu());
    for in_flight in [1, 3, 8] {
        let mut p = FramePipeline::new(&gpu, config(), in_flight).expect("gpu pipeline");
        assert_eq!(run_batch(&mut p, &frame), BATCH as usize);
        group.bench_function(format!("gpu_in_flight_{in_flight}"), |b| {
            b.iter(|| run_batch(&mut p, &frame))
        });
        if let FramePipeline::Gpu(g) = &p {
            let s = g.stats();
            eprintln!(
                "in flight {in_flight}: {:.2} device waits per frame, {} bytes read back per frame",
                s.device_waits as f64 / s.frames as f64,
                g.readback_bytes()
            );
        }
    }
    // Frames across two device queues (`pipeline::gpu_queues`), three in flight on each.
    let mut p = FramePipeline::with_queues(&gpu, config(), 2, 3).expect("gpu queues");
    assert_eq!(run_batch(&mut p, &frame), BATCH as usize);
    group.bench_function("gpu_2_queues_in_flight_3", |b| {
        b.iter(|| run_batch(&mut p, &frame))
    });
    group.finish();
}

criterion_group! { name = benches; config = common::config(); targets = bench, drive_bench }
bench_main!(benches);

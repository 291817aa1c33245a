//! The whole frame pipeline (gray, undistort + bird's-eye warp, blur, Canny, edge list, Hough,
//! histogram) on 1280x720: the CPU twin, and the GPU at 1, 3 and 8 frames in flight. Each
//! iteration pushes a batch of frames through and waits for the last output, so the time per
//! frame falls with more frames in flight where the device overlaps them (one device wait a
//! frame either way: `GpuPipelineStats`).

mod common;

use birdseye::camera::{Distortion, Lens};
use birdseye::pipeline::{Backend, EdgeConfig, FrameConfig, FramePipeline};
use birdseye::stages::warp::{Border, WarpConfig};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};

const BATCH: u64 = 8;

fn config() -> FrameConfig {
    let lens = Lens::new(
        [[1157.0, 0.0, 667.0], [0.0, 1152.0, 386.0], [0.0, 0.0, 1.0]],
        Distortion::from_slice(&[-0.24, -0.05, 0.0, 0.0, 0.03]).expect("lens"),
    )
    .expect("lens");
    let src = [
        [585.0, 455.0],
        [705.0, 455.0],
        [1130.0, 720.0],
        [190.0, 720.0],
    ];
    let dst = [[320.0, 0.0], [960.0, 0.0], [960.0, 720.0], [320.0, 720.0]];
    FrameConfig {
        src_width: 1280,
        src_height: 720,
        warp: WarpConfig {
            homography: birdseye::calib::homography::four_point(&src, &dst).expect("H"),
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

fn bench(c: &mut Criterion) {
    let frame = common::road_frame();
    let mut group = c.benchmark_group("frame_pipeline_1280x720");
    group.throughput(Throughput::Elements(BATCH));
    let mut cpu = FramePipeline::new(&Backend::Cpu, config(), 1).expect("cpu pipeline");
    group.bench_function("cpu", |b| b.iter(|| run_batch(&mut cpu, &frame)));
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
    group.finish();
}

criterion_group! { name = benches; config = common::config(); targets = bench }
criterion_main!(benches);

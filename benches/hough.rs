//! HoughLines(1, 1 degree, 100) and HoughLinesP(1, 1 degree, 50, 50, 10) on OpenCV's Canny
//! of the road frame (18,433 edge pixels). CPU twins (OpenCV 1 thread: 5.4 ms and 6.0 ms);
//! GPU upload, kernel (compaction + voting + peaks + ranking) and peak read-back separately;
//! and the whole frame-resident chain (blur, Canny, lines, histogram) per frame.
#[macro_use]
mod common;
mod timing;

use birdseye::frame::Gray8;
use birdseye::stages::bands::Threads;
use birdseye::stages::histogram;
use birdseye::stages::histogram::HistogramConfig;
use birdseye::stages::hough::{self, HoughConfig};
use birdseye::stages::segments::{self, SegmentConfig};
use criterion::{criterion_group, Criterion};

fn bench(c: &mut Criterion) {
    let edges =
        Gray8::load(&common::data_dir().join("opencv_ref/straight_lines1_canny_50_150.png"))
            .expect("edge map");
    let params = HoughConfig {
        max_lines: hough::gpu::GPU_MAX_LINES,
        ..HoughConfig::default()
    };
    let mut group = c.benchmark_group("hough_1280x720_18433_edges");
    group.bench_function("cpu_lines", |b| {
        b.iter(|| hough::cpu::hough_lines(&edges, &params).unwrap())
    });
    let mut scratch = hough::cpu::HoughScratch::default();
    group.bench_function("cpu_lines_with_scratch", |b| {
        b.iter(|| {
            hough::cpu::hough_lines_with(&edges, &params, &mut scratch, Threads::One).unwrap()
        })
    });
    let seg = SegmentConfig::default();
    group.bench_function("cpu_segments", |b| {
        b.iter(|| segments::cpu::segments(&edges, &seg).unwrap())
    });
    let hp = HistogramConfig::lower_half(edges.height);
    group.bench_function("cpu_histogram", |b| {
        b.iter(|| histogram::cpu::column_histogram(&edges, &hp).unwrap())
    });

    let ctx = common::gpu();
    let run = hough::gpu::HoughRun::new(&ctx, &edges, &params, None).unwrap();
    group.bench_function("gpu_upload", |b| {
        b.iter(|| {
            run.image.write_gray(&ctx, &edges).unwrap();
            ctx.queue.submit([]);
            ctx.wait().unwrap();
        })
    });
    group.bench_function("gpu_kernel", |b| {
        b.iter(|| {
            run.run(&ctx);
            ctx.wait().unwrap();
        })
    });
    run.list_stage.run(&ctx, &run.list);
    timing::report(&ctx, "hough vote + peaks + rank", 10, |pass| {
        run.hough_stage.record(pass, &run.hough)
    });
    group.bench_function("gpu_download_peaks", |b| {
        b.iter(|| run.hough.read_peaks(&ctx).unwrap())
    });
    group.bench_function("gpu_download_edge_list", |b| {
        b.iter(|| run.list.list.download(&ctx).unwrap())
    });
    group.finish();
}

criterion_group! { name = benches; config = common::config(); targets = bench }
bench_main!(benches);

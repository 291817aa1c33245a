//! Canny(50, 150) at 1280x720 on the blurred road frame: CPU twin (OpenCV 1 thread: 1.8 ms);
//! GPU upload, kernel (Sobel + NMS + hysteresis rounds + finalize) and download separately.
#[macro_use]
mod common;
mod timing;

use birdseye::frame::Gray8;
use birdseye::gpu::{GpuImage, PixelFormat};
use birdseye::stages::bands::Threads;
use birdseye::stages::canny::{self, CannyConfig};
use criterion::{criterion_group, Criterion};

fn bench(c: &mut Criterion) {
    let src = Gray8::load(&common::data_dir().join("opencv_ref/straight_lines1_blur5.png"))
        .expect("blurred frame");
    let params = CannyConfig::default();
    let mut group = c.benchmark_group("canny_50_150_1280x720");
    group.bench_function("cpu", |b| {
        b.iter(|| canny::cpu::canny(&src, &params).unwrap())
    });
    let mut out = Gray8::new(src.width, src.height).unwrap();
    let mut scratch = canny::cpu::CannyScratch::default();
    group.bench_function("cpu_into", |b| {
        b.iter(|| {
            canny::cpu::canny_into(&src, &params, &mut out, &mut scratch, Threads::One).unwrap()
        })
    });
    // The parts: Sobel + magnitude + NMS, then hysteresis on a copy of that map.
    group.bench_function("cpu_part_sobel_nms", |b| {
        b.iter(|| canny::cpu::nms(&src, 50, 150, false))
    });
    group.bench_function("cpu_part_sobel_mag_scan", |b| {
        b.iter(|| canny::cpu::nms(&src, 5000, 5000, false))
    });
    group.bench_function("cpu_part_sobel", |b| {
        let w = src.width as usize;
        let (mut vs, mut vd) = (vec![0i16; w + 2], vec![0i16; w + 2]);
        let (mut dx, mut dy) = (vec![0i16; w], vec![0i16; w]);
        b.iter(|| {
            for y in 0..src.height as usize {
                canny::cpu::sobel_row(&src, y, &mut vs, &mut vd, &mut dx, &mut dy);
            }
            dx[7]
        })
    });
    let (map, strong) = canny::cpu::nms(&src, 50, 150, false);
    group.bench_function("cpu_part_hysteresis", |b| {
        b.iter(|| {
            let mut m = map.clone();
            canny::cpu::hysteresis(&mut m, src.width as usize, strong.clone());
            m
        })
    });

    let ctx = common::gpu();
    let stage = canny::gpu::CannyStage::new(&ctx);
    let input = GpuImage::upload_gray(&ctx, "src", &src).unwrap();
    let edges = GpuImage::new(&ctx, "edges", PixelFormat::Gray8, src.width, src.height).unwrap();
    let binding = stage.bind(&ctx, &input, &edges, &params).unwrap();
    group.bench_function("gpu_upload", |b| {
        b.iter(|| {
            input.write_gray(&ctx, &src).unwrap();
            ctx.queue.submit([]);
            ctx.wait().unwrap();
        })
    });
    group.bench_function("gpu_kernel", |b| {
        b.iter(|| {
            stage.run(&ctx, &binding).unwrap();
            ctx.wait().unwrap();
        })
    });
    timing::report(&ctx, "canny whole stage (one pass)", 10, |pass| {
        stage.record(pass, &binding)
    });
    group.bench_function("gpu_download", |b| {
        b.iter(|| edges.download_gray(&ctx).unwrap())
    });
    group.finish();
}

criterion_group! { name = benches; config = common::config(); targets = bench }
bench_main!(benches);

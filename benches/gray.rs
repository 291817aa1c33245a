//! gray at 1280x720: CPU twin; GPU upload, kernel and download separately; the kernel with
//! 32-bit loads beside the 64-bit one where the device has 64-bit integers.
#[macro_use]
mod common;

use birdseye::frame::Gray8;
use birdseye::gpu::{GpuImage, PixelFormat};
use birdseye::stages::bands::Threads;
use birdseye::stages::gray;
use criterion::{criterion_group, Criterion};

fn bench(c: &mut Criterion) {
    let frame = common::road_frame();
    let mut group = c.benchmark_group("gray_1280x720");
    group.bench_function("cpu", |b| b.iter(|| gray::cpu::gray(&frame)));
    let mut out = Gray8::new(frame.width, frame.height).unwrap();
    for (name, threads) in [
        ("cpu_into", Threads::One),
        ("cpu_into_all_threads", Threads::Pool),
    ] {
        group.bench_function(name, |b| {
            threads
                .run_caller(|| b.iter(|| gray::cpu::gray_into(&frame, &mut out, threads).unwrap()))
        });
    }

    let ctx = common::gpu();
    let stage = gray::gpu::GrayStage::new(&ctx);
    let src = GpuImage::upload_rgba(&ctx, "src", &frame).unwrap();
    let dst = GpuImage::new(&ctx, "dst", PixelFormat::Gray8, frame.width, frame.height).unwrap();
    let binding = stage.bind(&ctx, &src, &dst).unwrap();
    group.bench_function("gpu_upload", |b| {
        b.iter(|| {
            src.write_rgba(&ctx, &frame).unwrap();
            ctx.queue.submit([]);
            ctx.wait().unwrap();
        })
    });
    group.bench_function("gpu_kernel", |b| {
        b.iter(|| common::submit_and_wait(&ctx, "gray", |pass| stage.record(pass, &binding)))
    });
    if ctx.int64() {
        let words = gray::gpu::GrayStage::new(&ctx.with_int64(false));
        let binding = words.bind(&ctx, &src, &dst).unwrap();
        group.bench_function("gpu_kernel_32_bit_loads", |b| {
            b.iter(|| common::submit_and_wait(&ctx, "gray", |pass| words.record(pass, &binding)))
        });
    }
    group.bench_function("gpu_download", |b| {
        b.iter(|| dst.download_gray(&ctx).unwrap())
    });
    group.finish();
}

criterion_group! { name = benches; config = common::config(); targets = bench }
bench_main!(benches);

//! blur 5x5 (sigma 0) at 1280x720: CPU twin; GPU upload, kernel and download separately; the
//! kernel a word a load beside two words a load where the device has 64-bit integers.
#[macro_use]
mod common;

use birdseye::frame::Gray8;
use birdseye::gpu::{GpuImage, PixelFormat};
use birdseye::stages::bands::Threads;
use birdseye::stages::{blur, gray};
use criterion::{criterion_group, Criterion};

fn bench(c: &mut Criterion) {
    let frame = gray::cpu::gray(&common::road_frame());
    let kernel = blur::BlurConfig::gaussian(5, 0.0).unwrap();
    let mut group = c.benchmark_group("blur5_1280x720");
    group.bench_function("cpu", |b| {
        b.iter(|| blur::cpu::blur_with_kernel(&frame, &kernel))
    });
    let mut out = Gray8::new(frame.width, frame.height).unwrap();
    for (name, threads) in [
        ("cpu_into", Threads::One),
        ("cpu_into_all_threads", Threads::Pool),
    ] {
        group.bench_function(name, |b| {
            threads.run_caller(|| {
                b.iter(|| blur::cpu::blur_into(&frame, &kernel, &mut out, threads).unwrap())
            })
        });
    }

    let ctx = common::gpu();
    let stage = blur::gpu::BlurStage::new(&ctx);
    let src = GpuImage::upload_gray(&ctx, "src", &frame).unwrap();
    let dst = GpuImage::new(&ctx, "dst", PixelFormat::Gray8, frame.width, frame.height).unwrap();
    let binding = stage.bind(&ctx, &src, &dst, &kernel).unwrap();
    group.bench_function("gpu_upload", |b| {
        b.iter(|| {
            src.write_gray(&ctx, &frame).unwrap();
            ctx.queue.submit([]);
            ctx.wait().unwrap();
        })
    });
    group.bench_function("gpu_kernel", |b| {
        b.iter(|| common::submit_and_wait(&ctx, "blur", |pass| stage.record(pass, &binding)))
    });
    if ctx.int64() {
        let words = blur::gpu::BlurStage::new(&ctx.with_int64(false));
        let binding = words.bind(&ctx, &src, &dst, &kernel).unwrap();
        group.bench_function("gpu_kernel_32_bit_words", |b| {
            b.iter(|| common::submit_and_wait(&ctx, "blur", |pass| words.record(pass, &binding)))
        });
    }
    group.bench_function("gpu_download", |b| {
        b.iter(|| dst.download_gray(&ctx).unwrap())
    });
    group.finish();
}

criterion_group! { name = benches; config = common::config(); targets = bench }
bench_main!(benches);

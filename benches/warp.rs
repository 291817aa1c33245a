//! warp at 1280x720 -> 1280x720: the bird's-eye homography alone, and fused with lens
//! undistortion (OpenCV pays undistort 3.0 ms + warp 1.2 ms for the two passes).
#[macro_use]
mod common;

use birdseye::frame::{Gray8, Rgba8};
use birdseye::gpu::{GpuImage, PixelFormat};
use birdseye::stages::bands::Threads;
use birdseye::stages::gray;
use birdseye::stages::warp::{self, Border, WarpConfig};
use criterion::{criterion_group, Criterion};

fn specs() -> Vec<(&'static str, WarpConfig)> {
    let h = common::udacity_bev_homography();
    let lens = common::udacity_lens();
    let base = WarpConfig {
        homography: h,
        out_width: 1280,
        out_height: 720,
        border: Border::Constant([0, 0, 0, 255]),
        lens: None,
    };
    vec![
        ("bev", base.clone()),
        (
            "bev_fused_undistort",
            WarpConfig {
                lens: Some(lens),
                ..base
            },
        ),
    ]
}

fn bench(c: &mut Criterion) {
    let rgba = common::road_frame();
    let frame = gray::cpu::gray(&rgba);
    let ctx = common::gpu();
    let stage = warp::gpu::WarpStage::new(&ctx);
    let src = GpuImage::upload_gray(&ctx, "src", &frame).unwrap();
    let src_rgba = GpuImage::upload_rgba(&ctx, "src rgba", &rgba).unwrap();
    for (name, spec) in specs() {
        let mut group = c.benchmark_group(format!("warp_{name}_1280x720"));
        group.bench_function("cpu_gray", |b| {
            b.iter(|| warp::cpu::warp_gray(&frame, &spec).unwrap())
        });
        group.bench_function("cpu_rgba", |b| {
            b.iter(|| warp::cpu::warp_rgba(&rgba, &spec).unwrap())
        });
        let u_gray = spec.uniform(frame.width, frame.height, false).unwrap();
        let u_rgba = spec.uniform(frame.width, frame.height, true).unwrap();
        let mut out_gray = Gray8::new(1280, 720).unwrap();
        let mut out_rgba = Rgba8::from_vec(1280, 720, vec![0; 4 * 1280 * 720]).unwrap();
        for (suffix, threads) in [("", Threads::One), ("_all_threads", Threads::Pool)] {
            group.bench_function(format!("cpu_gray_into{suffix}"), |b| {
                threads.run_caller(|| {
                    b.iter(|| {
                        warp::cpu::warp_gray_into(&frame, &u_gray, &mut out_gray, threads).unwrap()
                    })
                })
            });
            group.bench_function(format!("cpu_rgba_into{suffix}"), |b| {
                threads.run_caller(|| {
                    b.iter(|| {
                        warp::cpu::warp_rgba_into(&rgba, &u_rgba, &mut out_rgba, threads).unwrap()
                    })
                })
            });
        }
        let dst = GpuImage::new(&ctx, "dst", PixelFormat::Gray8, 1280, 720).unwrap();
        let binding = stage.bind(&ctx, &src, &dst, &spec).unwrap();
        let dst_rgba = GpuImage::new(&ctx, "dst rgba", PixelFormat::Rgba8, 1280, 720).unwrap();
        let binding_rgba = stage.bind(&ctx, &src_rgba, &dst_rgba, &spec).unwrap();
        group.bench_function("gpu_upload_gray", |b| {
            b.iter(|| {
                src.write_gray(&ctx, &frame).unwrap();
                ctx.queue.submit([]);
                ctx.wait().unwrap();
            })
        });
        group.bench_function("gpu_uniform_update", |b| {
            b.iter(|| {
                binding.update(&ctx, &spec).unwrap();
                ctx.queue.submit([]);
                ctx.wait().unwrap();
            })
        });
        group.bench_function("gpu_kernel_gray", |b| {
            b.iter(|| common::submit_and_wait(&ctx, "warp", |pass| stage.record(pass, &binding)))
        });
        group.bench_function("gpu_kernel_rgba", |b| {
            b.iter(|| {
                common::submit_and_wait(&ctx, "warp", |pass| stage.record(pass, &binding_rgba))
            })
        });
        // The frame pipeline's warp of both views from the RGBA frame, computing its positions
        // (a new homography) and by the run map (a fixed camera), beside the CPU twin's pair
        // warp by its WarpMap.
        let map = warp::cpu::WarpMap::new(&u_gray);
        group.bench_function("cpu_both_mapped_into", |b| {
            b.iter(|| {
                warp::cpu::warp_gray_and_rgba_mapped_into(
                    &frame,
                    &rgba,
                    &map,
                    &mut out_gray,
                    &mut out_rgba,
                    Threads::One,
                )
                .unwrap()
            })
        });
        let mut both = stage
            .bind_both(&ctx, &src_rgba, (&dst, &dst_rgba), &spec)
            .unwrap();
        let run_map =
            birdseye::gpu::storage_buffer(&ctx, "run map", warp::gpu::run_map_bytes(1280, 720));
        stage.attach_run_map(&ctx, &mut both, &run_map).unwrap();
        common::submit_and_wait(&ctx, "run map", |pass| stage.record_run_map(pass, &both));
        group.bench_function("gpu_kernel_both", |b| {
            b.iter(|| common::submit_and_wait(&ctx, "warp", |pass| stage.record(pass, &both)))
        });
        group.bench_function("gpu_kernel_both_by_run_map", |b| {
            b.iter(|| {
                common::submit_and_wait(&ctx, "warp", |pass| stage.record_mapped(pass, &both))
            })
        });
        group.bench_function("gpu_download_gray", |b| {
            b.iter(|| dst.download_gray(&ctx).unwrap())
        });
        group.finish();
    }
}

criterion_group! { name = benches; config = common::config(); targets = bench }
bench_main!(benches);

//! Lane features at 1280x720 (CPU twin; GPU upload, kernel and download separately) and the
//! lane finder on that frame's feature points (a fresh window search, and a search around the
//! previous fit).
#[macro_use]
mod common;

use birdseye::calib::homography::apply;
use birdseye::gpu::{GpuImage, PixelFormat};
use birdseye::lanes::{BevGeometry, LaneFinder, LaneFinderConfig};
use birdseye::stages::edge_list;
use birdseye::stages::lane_features::{self, LaneFeatureConfig};
use birdseye::stages::warp::{self, Border, WarpConfig};
use criterion::{criterion_group, Criterion};

fn bench(c: &mut Criterion) {
    // The classic Udacity bird's-eye view of the road frame (already undistorted by OpenCV).
    let frame = common::road_frame();
    let h = common::udacity_bev_homography();
    let spec = WarpConfig {
        homography: h,
        out_width: 1280,
        out_height: 720,
        border: Border::Constant([0, 0, 0, 255]),
        lens: None,
    };
    let bev = warp::cpu::warp_rgba(&frame, &spec).expect("warp");
    let config = LaneFeatureConfig::default();

    let mut group = c.benchmark_group("lane_features_1280x720");
    group.bench_function("cpu", |b| {
        b.iter(|| lane_features::cpu::lane_features(&bev, &config).expect("features"))
    });
    let ctx = common::gpu();
    let stage = lane_features::gpu::LaneFeatureStage::new(&ctx);
    let src = GpuImage::upload_rgba(&ctx, "src", &bev).expect("upload");
    let dst = GpuImage::new(&ctx, "dst", PixelFormat::Gray8, bev.width, bev.height).expect("dst");
    let binding = stage.bind(&ctx, &src, &dst, &config).expect("bind");
    group.bench_function("gpu_upload", |b| {
        b.iter(|| {
            src.write_rgba(&ctx, &bev).expect("write");
            ctx.queue.submit([]);
            ctx.wait().expect("wait");
        })
    });
    group.bench_function("gpu_kernel", |b| {
        b.iter(|| {
            common::submit_and_wait(&ctx, "lane_features", |pass| stage.record(pass, &binding))
        })
    });
    group.bench_function("gpu_download", |b| {
        b.iter(|| dst.download_gray(&ctx).expect("download"))
    });
    group.finish();

    let mask = lane_features::cpu::lane_features(&bev, &config).expect("features");
    let points = edge_list::cpu::edge_points(&mask, None).expect("points");
    let car = apply(&h, [640.0, 719.5]).expect("car column");
    let geometry =
        BevGeometry::new(1280, 720, 3.7 / 640.0, 30.0 / 720.0, car[0], 719.5).expect("geometry");
    let mut finder = LaneFinder::new(LaneFinderConfig::default(), geometry).expect("finder");
    let mut group = c.benchmark_group("lane_finder_1280x720");
    group.bench_function("windows", |b| {
        b.iter(|| {
            finder.reset();
            finder.process(&points).expect("lanes")
        })
    });
    group.bench_function("around_previous", |b| {
        b.iter(|| finder.process(&points).expect("lanes"))
    });
    group.finish();
}

criterion_group! { name = benches; config = common::config(); targets = bench }
bench_main!(benches);

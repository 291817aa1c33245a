//! Chessboard detection of the 20 Udacity photos (OpenCV: 478 ms total for
//! findChessboardCorners and cornerSubPix, one thread) and calibration of the 17 views (OpenCV calibrateCamera:
//! 19 ms, one thread). Single thread; images decoded to gray before timing.
//!
//! cargo bench --bench calibration

use std::path::PathBuf;
use std::time::Duration;

use birdseye::calib::chessboard::{find_chessboard, ChessboardConfig};
use birdseye::calib::intrinsics::{calibrate_camera, Options, View};
use birdseye::calib::Pattern;
use birdseye::Gray8;
use criterion::{criterion_group, criterion_main, Criterion};

fn camera_cal() -> Vec<Gray8> {
    let dir = std::env::var_os("BIRDSEYE_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"))
        .join("udacity_advanced_lane_lines/camera_cal");
    (1..=20)
        .map(|i| {
            let p = dir.join(format!("calibration{i}.jpg"));
            Gray8::load(&p).unwrap_or_else(|e| panic!("{e}"))
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let images = camera_cal();
    let pattern = Pattern::new(9, 6).unwrap();
    let params = ChessboardConfig::default();
    let mut g = c.benchmark_group("calibration");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(8));
    g.bench_function("detect_20_photos", |b| {
        b.iter(|| {
            images
                .iter()
                .filter(|img| find_chessboard(img, pattern, &params).is_ok())
                .count()
        })
    });
    let obj = pattern.object_points(1.0);
    let views: Vec<View> = images
        .iter()
        .filter_map(|img| find_chessboard(img, pattern, &params).ok())
        .map(|image| View {
            object: obj.clone(),
            image,
        })
        .collect();
    assert_eq!(views.len(), 17);
    g.bench_function("calibrate_17_views", |b| {
        b.iter(|| calibrate_camera(&views, [1280, 720], &Options::default()).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

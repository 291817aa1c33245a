//! The built-in drive (1280x720, 75 frames at 25 fps): building it (camera, IMU log and the
//! per-frame truth) and rendering one frame. The whole drive costs the setup plus 75 frames.
use std::time::Duration;

use birdseye::scene::drive::Drive;
use criterion::{criterion_group, criterion_main, Criterion};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("drive");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(6))
        .warm_up_time(Duration::from_secs(1));
    g.bench_function("builtin_setup", |b| b.iter(|| Drive::builtin().unwrap()));
    let drive = Drive::builtin().unwrap();
    g.bench_function("render_frame_1280x720", |b| {
        b.iter(|| drive.render_frame(40).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

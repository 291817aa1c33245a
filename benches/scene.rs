//! Synthetic scene rendering and automatic calibration, CPU.
use std::time::Duration;

use birdseye::camera::{Distortion, Lens};
use birdseye::scene::auto::{self, AutoConfig};
use birdseye::scene::synth::{self, RenderConfig, Scene};
use birdseye::scene::{Pose, RoadCamera};
use criterion::{criterion_group, criterion_main, Criterion};

fn wide() -> RoadCamera {
    let lens = Lens::new(
        [[650.0, 0.0, 639.5], [0.0, 650.0, 359.5], [0.0, 0.0, 1.0]],
        Distortion {
            k1: -0.25,
            k2: 0.06,
            ..Default::default()
        },
    )
    .unwrap();
    RoadCamera::new(lens, Pose::from_degrees(1.2, 6.0, -1.5, 1.28)).unwrap()
}

fn bench(c: &mut Criterion) {
    let cam = wide();
    let scene = Scene::highway();
    let mut g = c.benchmark_group("scene");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(8))
        .warm_up_time(Duration::from_secs(1));
    for ss in [1u32, 3] {
        let p = RenderConfig {
            supersample: ss,
            ..RenderConfig::new(1280, 720)
        };
        g.bench_function(format!("render_1280x720_ss{ss}"), |b| {
            b.iter(|| synth::render(&cam, &scene, &p).unwrap())
        });
    }
    let frame = birdseye::stages::gray::cpu::gray(
        &synth::render(&cam, &scene, &RenderConfig::new(1280, 720)).unwrap(),
    );
    g.bench_function("auto_detect_and_calibrate_1280x720", |b| {
        b.iter(|| {
            let segs = auto::detect_segments(&frame, Some(&cam.lens)).unwrap();
            auto::calibrate_segments(
                &segs,
                [1280, 720],
                Some((639.5, 359.5)),
                1.28,
                None,
                &AutoConfig::default(),
            )
            .unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! The CPU chain gray -> undistort + bird's-eye warp (one fused pass) -> blur 5x5 -> Canny(50,
//! 150) -> HoughLines(1, 1 degree, 100) at 1280x720, against OpenCV's
//! `chain_gray_undistort_warp_blur_canny_hough` (cvtColor, remap with CV_16SC2 maps,
//! warpPerspective, GaussianBlur, Canny, HoughLines; see benches/opencv_timings.py). Every
//! buffer is reused across frames. Three ways to use cores: one thread; one frame in row bands
//! on all cores; two frames at once, one per core (the time shown is per frame).
mod common;

use birdseye::frame::{Gray8, Rgba8};
use birdseye::stages::bands::Threads;
use birdseye::stages::blur::{self, BlurConfig};
use birdseye::stages::canny::{self, CannyConfig};
use birdseye::stages::gray;
use birdseye::stages::hough::{self, HoughConfig, HoughLine};
use birdseye::stages::warp::{self, Border, WarpConfig, WarpUniform};
use criterion::{criterion_group, criterion_main, Criterion};

/// The buffers one chain reuses frame after frame.
struct Chain {
    gray: Gray8,
    bev: Gray8,
    blurred: Gray8,
    edges: Gray8,
    canny: canny::cpu::CannyScratch,
    hough: hough::cpu::HoughScratch,
}

impl Chain {
    fn new(w: u32, h: u32) -> Self {
        let g = || Gray8::new(w, h).unwrap();
        Self {
            gray: g(),
            bev: g(),
            blurred: g(),
            edges: g(),
            canny: Default::default(),
            hough: Default::default(),
        }
    }

    fn run(
        &mut self,
        frame: &Rgba8,
        warp: &WarpUniform,
        kernel: &BlurConfig,
        threads: Threads,
    ) -> Vec<HoughLine> {
        gray::cpu::gray_into(frame, &mut self.gray, threads).unwrap();
        warp::cpu::warp_gray_into(&self.gray, warp, &mut self.bev, threads).unwrap();
        blur::cpu::blur_into(&self.bev, kernel, &mut self.blurred, threads).unwrap();
        canny::cpu::canny_into(
            &self.blurred,
            &CannyConfig::default(),
            &mut self.edges,
            &mut self.canny,
            threads,
        )
        .unwrap();
        hough::cpu::hough_lines_with(
            &self.edges,
            &HoughConfig::default(),
            &mut self.hough,
            threads,
        )
        .unwrap()
    }
}

fn fused_spec() -> WarpConfig {
    let lens = common::udacity_lens();
    WarpConfig {
        homography: common::udacity_bev_homography(),
        out_width: 1280,
        out_height: 720,
        border: Border::Constant([0, 0, 0, 255]),
        lens: Some(lens),
    }
}

fn bench(c: &mut Criterion) {
    let frame = common::road_frame();
    let u = fused_spec()
        .uniform(frame.width, frame.height, false)
        .unwrap();
    let kernel = BlurConfig::gaussian(5, 0.0).unwrap();
    let mut group = c.benchmark_group("chain_gray_undistort_warp_blur_canny_hough_1280x720");
    let mut chain = Chain::new(frame.width, frame.height);
    let one = chain.run(&frame, &u, &kernel, Threads::One);
    assert_eq!(
        one,
        chain.run(&frame, &u, &kernel, Threads::Pool),
        "bands changed the lines"
    );
    group.bench_function("cpu_one_thread", |b| {
        b.iter(|| chain.run(&frame, &u, &kernel, Threads::One))
    });
    group.bench_function("cpu_row_bands_all_threads", |b| {
        Threads::Pool.run_caller(|| b.iter(|| chain.run(&frame, &u, &kernel, Threads::Pool)))
    });
    // Frames across cores: as many chains as the pool has threads, each on its own frame.
    let n = rayon::current_num_threads().max(1);
    let mut chains: Vec<Chain> = (0..n)
        .map(|_| Chain::new(frame.width, frame.height))
        .collect();
    group.bench_function(format!("cpu_frames_across_cores_per_frame_{n}"), |b| {
        b.iter_custom(|iters| {
            use rayon::prelude::*;
            let start = std::time::Instant::now();
            chains.par_iter_mut().for_each(|c| {
                for _ in 0..iters {
                    std::hint::black_box(c.run(&frame, &u, &kernel, Threads::One));
                }
            });
            // n frames were done per iteration: report the time per frame.
            start.elapsed() / n as u32
        })
    });
    group.finish();
}

criterion_group! { name = benches; config = common::config(); targets = bench }
criterion_main!(benches);

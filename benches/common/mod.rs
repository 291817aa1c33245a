//! Shared bench inputs: the real 1280x720 road frame, and the GPU context.
#![allow(dead_code)]

use std::time::Duration;

use birdseye::frame::Rgba8;
use birdseye::gpu::GpuContext;

// The tests' helpers: the reference data folder (fails loudly when missing) and the GPU.
#[path = "../../tests/common/mod.rs"]
mod test_common;
// Not every bench uses both.
#[allow(unused_imports)]
pub use test_common::{data_dir, gpu, udacity_bev_homography};

/// OpenCV's decoded straight_lines1 frame, 1280x720.
pub fn road_frame() -> Rgba8 {
    Rgba8::load(&data_dir().join("opencv_ref/straight_lines1_decoded_bgr.png")).expect("frame")
}

/// The Udacity camera's lens (its chessboard calibration, as OpenCV computes it).
pub fn udacity_lens() -> birdseye::camera::Lens {
    birdseye::camera::Lens::new(
        [
            [1156.4576, 0.0, 671.3197],
            [0.0, 1151.2673, 389.2167],
            [0.0, 0.0, 1.0],
        ],
        birdseye::camera::Distortion::from_slice(&[
            -0.24667,
            -0.025444,
            -0.00067022,
            0.00013403,
            0.010671,
        ])
        .expect("five coefficients"),
    )
    .expect("a valid lens")
}

pub fn config() -> criterion::Criterion {
    criterion::Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2))
}

/// Times `f` as a GPU round: submit what it records, wait for the device.
pub fn submit_and_wait(ctx: &GpuContext, label: &str, f: impl FnOnce(&mut wgpu::ComputePass<'_>)) {
    ctx.run_pass(label, f);
    ctx.wait().expect("device wait");
}

/// `criterion_main!` that first chooses lavapipe's worker threads as the `birdseye` binary does
/// (`gpu::software::choose_workers`: two a core unless `LP_NUM_THREADS` is set), so that these
/// GPU rows and `birdseye bench`'s run a software rasterizer alike.
#[allow(unused_macros)] // benches without GPU rows keep criterion_main!
macro_rules! bench_main {
    ($($group:path),+ $(,)?) => {
        fn main() {
            // SAFETY: the first thing main does: no other thread and no GPU device exist yet.
            unsafe {
                birdseye::gpu::software::choose_workers();
            }
            $($group();)+
            criterion::Criterion::default()
                .configure_from_args()
                .final_summary();
        }
    };
}

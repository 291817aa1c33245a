//! Shared test helpers: the reference data folder and a GPU context that is a hard failure
//! when missing (CI runs on lavapipe; a missing adapter must not turn into a skip).
#![allow(dead_code)]

use std::path::PathBuf;

use birdseye::gpu::GpuContext;

/// `../shared/data` (or `$BIRDSEYE_DATA`). Panics with instructions when it is missing: tests
/// that need it must fail loudly, never skip.
pub fn data_dir() -> PathBuf {
    let dir = std::env::var_os("BIRDSEYE_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"));
    assert!(
        dir.join("opencv_ref").is_dir(),
        "reference data not found at {} (set BIRDSEYE_DATA or place shared/data beside the repository)",
        dir.display()
    );
    dir
}

pub fn opencv_ref(name: &str) -> PathBuf {
    data_dir().join("opencv_ref").join(name)
}

/// The lane trapezoid of straight_lines1 with its far edge lifted by `lift` pixels (as an IMU
/// pitch update would), warped to a 640x360 bird's-eye view.
pub fn straight_lines1_warp(lift: f64) -> birdseye::stages::warp::WarpConfig {
    use birdseye::calib::homography::four_point as four_point_homography;
    use birdseye::stages::warp::{Border, WarpConfig};
    let src = [
        [585.0, 455.0 - lift],
        [705.0, 455.0 - lift],
        [1130.0, 720.0],
        [190.0, 720.0],
    ];
    let dst = [[160.0, 0.0], [480.0, 0.0], [480.0, 360.0], [160.0, 360.0]];
    WarpConfig {
        homography: four_point_homography(&src, &dst).unwrap(),
        out_width: 640,
        out_height: 360,
        border: Border::Constant([0, 0, 0, 255]),
        lens: None,
    }
}

/// The classic Udacity bird's-eye homography of the 1280x720 road frames: the straight lane's
/// trapezoid to a lane 640 columns wide in a 1280x720 view.
pub fn udacity_bev_homography() -> [[f64; 3]; 3] {
    birdseye::calib::homography::four_point(
        &[
            [585.0, 455.0],
            [705.0, 455.0],
            [1130.0, 720.0],
            [190.0, 720.0],
        ],
        &[[320.0, 0.0], [960.0, 0.0], [960.0, 720.0], [320.0, 720.0]],
    )
    .expect("the lane trapezoid gives a homography")
}

/// A GPU context; panics when no adapter exists (install mesa-vulkan-drivers for lavapipe).
pub fn gpu() -> GpuContext {
    GpuContext::new().unwrap_or_else(|e| panic!("GPU tests need an adapter (lavapipe in CI): {e}"))
}

/// The GPU context twice: its kernels with the subgroup vote (shaders/vote.wgsl; on wherever
/// the device has subgroups, as lavapipe does) and with the fallback, for parity tests of both.
pub fn gpu_with_and_without_vote() -> [GpuContext; 2] {
    gpu_with_and_without(
        "the subgroup vote",
        wgpu::Features::SUBGROUP,
        GpuContext::subgroup_vote,
        GpuContext::with_subgroup_vote,
    )
}

/// The GPU context twice: its stages with their 64-bit-integer kernels (`stages::SHADERS_INT64`;
/// on wherever the device has 64-bit integers, as lavapipe does) and without, for parity tests
/// of both.
pub fn gpu_with_and_without_int64() -> [GpuContext; 2] {
    gpu_with_and_without(
        "the 64-bit kernels",
        wgpu::Features::SHADER_INT64,
        GpuContext::int64,
        GpuContext::with_int64,
    )
}

/// The GPU context with a kernel variant on (`on` true exactly where the device has `feature`)
/// and off (`with(false)`). On a software adapter (lavapipe, as in CI) the feature must be
/// there, so that both variants are among those tested.
fn gpu_with_and_without(
    what: &str,
    feature: wgpu::Features,
    on: fn(&GpuContext) -> bool,
    with: fn(&GpuContext, bool) -> GpuContext,
) -> [GpuContext; 2] {
    let ctx = gpu();
    let has = ctx.device.features().contains(feature);
    assert_eq!(
        on(&ctx),
        has,
        "{what}: on exactly where the device has {feature:?}"
    );
    if ctx.adapter.software {
        assert!(has, "{} has no {feature:?}", ctx.adapter.name);
    }
    let off = with(&ctx, false);
    assert!(!on(&off), "{what}: still on after turning it off");
    [ctx, off]
}

/// Counts pixels whose absolute difference exceeds `tol`, and the largest difference.
pub fn diff_stats(a: &[u8], b: &[u8], tol: u8) -> (usize, u8) {
    assert_eq!(a.len(), b.len(), "images differ in size");
    let mut over = 0;
    let mut max = 0;
    for (&x, &y) in a.iter().zip(b) {
        let d = x.abs_diff(y);
        max = max.max(d);
        if d > tol {
            over += 1;
        }
    }
    (over, max)
}

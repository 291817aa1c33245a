mod common;

use birdseye::frame::Rgba8;
use birdseye::pipeline::{CpuFramePipeline, FrameSetup, GpuFramePipeline};
use birdseye::stages::warp::{four_point_homography, Border, WarpSpec};
use birdseye::Error;

fn frame() -> Rgba8 {
    Rgba8::load(&common::opencv_ref("straight_lines1_decoded_bgr.png")).unwrap()
}

/// The lane trapezoid of straight_lines1, tilted a little more each frame (as an IMU pitch
/// update would), so every frame has its own homography.
fn spec_for(frame: u64) -> WarpSpec {
    let lift = frame as f64 * 3.0;
    let src = [
        [585.0, 455.0 - lift],
        [705.0, 455.0 - lift],
        [1130.0, 720.0],
        [190.0, 720.0],
    ];
    let dst = [[160.0, 0.0], [480.0, 0.0], [480.0, 360.0], [160.0, 360.0]];
    WarpSpec {
        homography: four_point_homography(&src, &dst).unwrap(),
        out_width: 640,
        out_height: 360,
        border: Border::Constant([0, 0, 0, 255]),
        lens: None,
    }
}

fn setup(read_back: bool) -> FrameSetup {
    FrameSetup {
        src_width: 1280,
        src_height: 720,
        warp: spec_for(0),
        blur_ksize: 5,
        blur_sigma: 0.0,
        read_back_bev: read_back,
    }
}

#[test]
fn gpu_pipeline_with_frames_in_flight_matches_cpu_twin() {
    let ctx = common::gpu();
    let img = frame();
    let mut cpu = CpuFramePipeline::new(setup(true)).unwrap();
    let mut gpu = GpuFramePipeline::new(&ctx, setup(true), 3).unwrap();
    let mut gpu_outputs = Vec::new();
    for i in 0..5 {
        let spec = spec_for(i);
        if let Some(out) = gpu.submit(i, &img, Some(&spec)).unwrap() {
            gpu_outputs.push(out);
        }
    }
    gpu_outputs.extend(gpu.finish().unwrap());
    assert_eq!(
        gpu_outputs.iter().map(|o| o.index).collect::<Vec<_>>(),
        [0, 1, 2, 3, 4],
        "outputs come back in order"
    );
    let mut previous: Option<Vec<u8>> = None;
    for out in gpu_outputs {
        let expected = cpu
            .process(out.index, &img, Some(&spec_for(out.index)))
            .unwrap();
        let (ours, theirs) = (out.bev.unwrap(), expected.bev.unwrap());
        let (over, max) = common::diff_stats(&ours.data, &theirs.data, 1);
        assert_eq!(
            over, 0,
            "frame {}: {over} pixels off by more than 1 (max {max})",
            out.index
        );
        // Each frame really used its own homography.
        if let Some(p) = &previous {
            assert_ne!(p, &ours.data, "frame {} equals the previous one", out.index);
        }
        previous = Some(ours.data);
    }
}

#[test]
fn pipeline_reads_back_no_image_unless_asked() {
    let ctx = common::gpu();
    let mut gpu = GpuFramePipeline::new(&ctx, setup(false), 2).unwrap();
    let out = gpu.process(7, &frame(), None).unwrap();
    assert_eq!(out.index, 7);
    assert!(out.bev.is_none());
}

#[test]
fn a_bad_frame_is_an_error_and_the_batch_goes_on() {
    let ctx = common::gpu();
    let mut gpu = GpuFramePipeline::new(&ctx, setup(true), 2).unwrap();
    let mut cpu = CpuFramePipeline::new(setup(true)).unwrap();
    let small = Rgba8::from_vec(64, 32, vec![0; 64 * 32 * 4]).unwrap();
    assert!(matches!(
        gpu.submit(0, &small, None),
        Err(Error::SizeMismatch { .. })
    ));
    assert!(matches!(
        cpu.process(0, &small, None),
        Err(Error::SizeMismatch { .. })
    ));
    let resized = WarpSpec {
        out_width: 100,
        ..spec_for(1)
    };
    assert!(gpu.submit(1, &frame(), Some(&resized)).is_err());
    let ok = gpu.process(2, &frame(), None).unwrap();
    assert_eq!(ok.index, 2);
    assert!(ok.bev.is_some());
}

#[test]
fn invalid_setup_is_rejected() {
    let ctx = common::gpu();
    let mut bad = setup(false);
    bad.blur_ksize = 4;
    assert!(GpuFramePipeline::new(&ctx, bad.clone(), 1).is_err());
    assert!(CpuFramePipeline::new(bad).is_err());
    let mut bad = setup(false);
    bad.warp.homography = [[0.0; 3]; 3];
    assert!(CpuFramePipeline::new(bad).is_err());
}

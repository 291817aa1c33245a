mod common;

use birdseye::calib::homography::four_point as four_point_homography;
use birdseye::camera::{Distortion, Lens};
use birdseye::frame::Rgba8;
use birdseye::pipeline::{
    lane_bases, Backend, CpuFramePipeline, EdgeConfig, FrameConfig, FramePipeline, GpuFramePipeline,
};
use birdseye::stages::warp::{Border, WarpConfig};
use birdseye::Error;

fn frame() -> Rgba8 {
    Rgba8::load(&common::opencv_ref("straight_lines1_decoded_bgr.png")).unwrap()
}

/// The lane trapezoid of straight_lines1, tilted a little more each frame (as an IMU pitch
/// update would), so every frame has its own homography.
fn spec_for(frame: u64) -> WarpConfig {
    common::straight_lines1_warp(frame as f64 * 3.0)
}

fn config(read_back: bool) -> FrameConfig {
    FrameConfig {
        src_width: 1280,
        src_height: 720,
        warp: spec_for(0),
        blur_ksize: 5,
        blur_sigma: 0.0,
        read_back_bev: read_back,
        edges: Some(EdgeConfig::lanes(360)),
        lanes: None,
        read_back_bev_rgba: false,
    }
}

#[test]
fn gpu_pipeline_with_frames_in_flight_matches_cpu_twin() {
    let ctx = common::gpu();
    let img = frame();
    let mut cpu = CpuFramePipeline::new(config(true)).unwrap();
    let mut gpu = GpuFramePipeline::new(&ctx, config(true), 3).unwrap();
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
fn lane_feature_points_of_the_gpu_frame_match_the_cpu_twin_exactly() {
    // The colour branch at the bench's size: the bird's-eye view as wide as the frame, the lane
    // 640 columns wide (the default lane-feature widths are for that scale). Without the colour
    // view read back the GPU warp writes only its paint for the lane features (warp_paint);
    // with it, the RGBA view (warp_both), from which the lane features take their paint.
    let ctx = common::gpu();
    let img = frame();
    for read_back_bev_rgba in [false, true] {
        let mut with_lanes = config(false);
        with_lanes.warp = WarpConfig {
            homography: common::udacity_bev_homography(),
            out_width: 1280,
            out_height: 720,
            border: Border::Constant([0, 0, 0, 255]),
            lens: None,
        };
        with_lanes.edges = None;
        with_lanes.lanes = Some(birdseye::stages::lane_features::LaneFeatureConfig::default());
        with_lanes.read_back_bev_rgba = read_back_bev_rgba;
        let mut cpu = CpuFramePipeline::new(with_lanes.clone()).unwrap();
        let mut gpu = GpuFramePipeline::new(&ctx, with_lanes, 2).unwrap();
        for i in 0..3 {
            let expected = cpu.process(i, &img, None).unwrap();
            let ours = gpu.process(i, &img, None).unwrap();
            assert!(
                expected.lane_points.len() > 500,
                "{} points",
                expected.lane_points.len()
            );
            let case = format!("frame {i}, colour view read back: {read_back_bev_rgba}");
            assert_eq!(ours.lane_point_count, expected.lane_point_count, "{case}");
            assert_eq!(ours.lane_points, expected.lane_points, "{case}");
            assert_eq!(ours.bev_rgba.is_some(), read_back_bev_rgba, "{case}");
            assert_eq!(ours.bev_rgba, expected.bev_rgba, "{case}");
        }
    }
}

/// The Udacity camera's lens (straight_lines1_pipeline.json).
fn udacity_lens() -> Lens {
    let camera: serde_json::Value =
        birdseye::json::read_json(&common::opencv_ref("straight_lines1_pipeline.json")).unwrap();
    let k: [[f64; 3]; 3] =
        serde_json::from_value(camera["undistort"]["camera_matrix"].clone()).unwrap();
    let d: Vec<f64> = serde_json::from_value(camera["undistort"]["dist"].clone()).unwrap();
    Lens::new(k, Distortion::from_slice(&d).unwrap()).unwrap()
}

#[test]
fn the_colour_warp_by_the_run_map_matches_the_cpu_twin_and_follows_each_new_homography() {
    // The GPU builds its run map when a frame's homography equals the previous frame's and
    // warps by it while the homography stays (as the CPU twin's WarpMap). Homographies A A A B
    // B A A, two frames in flight (a frame reads the map while the next rebuilds it): builds at
    // frames 1, 4 and 6, the map used on frames 1, 2, 4 and 6; every frame's gray view, lane
    // points and colour view equal the CPU twin's.
    let ctx = common::gpu();
    let img = frame();
    let warp_for = |i: u64| {
        let lift = if (3..5).contains(&i) { 12.0 } else { 0.0 };
        let h = four_point_homography(
            &[
                [585.0, 455.0 - lift],
                [705.0, 455.0 - lift],
                [1130.0, 720.0],
                [190.0, 720.0],
            ],
            &[[320.0, 0.0], [960.0, 0.0], [960.0, 720.0], [320.0, 720.0]],
        )
        .unwrap();
        WarpConfig {
            homography: h,
            out_width: 1280,
            out_height: 720,
            border: Border::Constant([0, 0, 0, 255]),
            lens: Some(udacity_lens()),
        }
    };
    for read_back_bev_rgba in [false, true] {
        let mut setup = config(true);
        setup.warp = warp_for(0);
        setup.edges = None;
        setup.lanes = Some(birdseye::stages::lane_features::LaneFeatureConfig::default());
        setup.read_back_bev_rgba = read_back_bev_rgba;
        let mut cpu = CpuFramePipeline::new(setup.clone()).unwrap();
        let mut gpu = GpuFramePipeline::new(&ctx, setup, 2).unwrap();
        let mut outputs = Vec::new();
        for i in 0..7 {
            outputs.extend(gpu.submit(i, &img, Some(&warp_for(i))).unwrap());
        }
        outputs.extend(gpu.finish().unwrap());
        let stats = gpu.stats();
        assert_eq!(stats.run_map_builds, 3, "read back {read_back_bev_rgba}");
        assert_eq!(stats.mapped_warps, 4, "read back {read_back_bev_rgba}");
        assert_eq!(outputs.len(), 7);
        for ours in outputs {
            let i = ours.index;
            let expected = cpu.process(i, &img, Some(&warp_for(i))).unwrap();
            let case = format!("frame {i}, colour view read back: {read_back_bev_rgba}");
            assert!(expected.lane_points.len() > 500, "{case}");
            assert_eq!(ours.lane_points, expected.lane_points, "{case}");
            assert_eq!(ours.bev_rgba, expected.bev_rgba, "{case}");
            assert!(ours.bev.is_some(), "{case}");
            assert_eq!(ours.bev, expected.bev, "{case}");
        }
    }
}

#[test]
fn the_cpu_pipeline_in_row_bands_gives_the_bytes_of_one_thread() {
    // One frame at a time on every core (`Threads::Pool`: gray, the warps, the blur, Canny's
    // Sobel + NMS and the Hough vote in row bands) against the calling thread alone, on frames
    // whose warps go A A B A (the warp map built, used, dropped): every output equal, the
    // images too. Called from the test's own thread (not one of the pool's), as a caller would.
    use birdseye::stages::bands::Threads;
    let img = frame();
    let warp_for = |i: u64| {
        let mut w = spec_for(if i == 2 { 1 } else { 0 });
        w.lens = Some(udacity_lens());
        w
    };
    let mut setup = config(true);
    setup.warp = warp_for(0);
    setup.lanes = Some(birdseye::stages::lane_features::LaneFeatureConfig::default());
    setup.read_back_bev_rgba = true;
    let mut one = CpuFramePipeline::new(setup.clone()).unwrap();
    let mut bands = CpuFramePipeline::new(setup)
        .unwrap()
        .with_threads(Threads::Pool);
    assert_eq!(bands.threads(), Threads::Pool);
    assert_eq!(bands.clone().threads(), Threads::Pool);
    for i in 0..4 {
        let expected = one.process(i, &img, Some(&warp_for(i))).unwrap();
        let ours = bands.process(i, &img, Some(&warp_for(i))).unwrap();
        assert!(
            expected.edge_count > 1000 && expected.lane_points.len() > 500,
            "frame {i}"
        );
        assert!(!expected.lines.is_empty(), "frame {i}");
        assert_eq!(ours, expected, "frame {i}");
    }
    // A bad frame is the same error on both, and the bands go on.
    let small = Rgba8::new(64, 64).unwrap();
    assert!(matches!(
        bands.process(9, &small, None),
        Err(Error::SizeMismatch { .. })
    ));
    assert_eq!(
        bands.process(4, &img, None).unwrap(),
        one.process(4, &img, None).unwrap()
    );
}

#[test]
fn frames_across_cores_stream_back_in_order_with_the_bytes_of_one_thread() {
    // The workers take frames as they come and the caller gets them back in submission order
    // (under its own indices) from `submit` and `finish`: every output equal to one pipeline's,
    // frame after frame, on 1, 2 and 3 workers, with warps that change mid-stream and frames
    // that differ (a dot moving across each). A bad frame is its submit's error; the stream
    // goes on without it.
    use birdseye::pipeline::drive_threads::CpuFrameWindow;
    let base = frame();
    let frames: Vec<Rgba8> = (0..10)
        .map(|i| {
            let mut f = base.clone();
            for dx in 0..40 {
                for dy in 0..40 {
                    let at = 4 * ((600 + dy) * 1280 + 200 + 80 * i + dx);
                    f.data[at..at + 3].copy_from_slice(&[250, 250, 250]);
                }
            }
            f
        })
        .collect();
    let warp_at = |i: usize| match i {
        4 => Some(spec_for(1)),
        5 => Some(spec_for(2)),
        _ => None,
    };
    let mut setup = config(true);
    setup.lanes = Some(birdseye::stages::lane_features::LaneFeatureConfig::default());
    let mut one = CpuFramePipeline::new(setup.clone()).unwrap();
    let mut warp = setup.warp.clone();
    let expected: Vec<_> = frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            if let Some(w) = warp_at(i) {
                warp = w;
            }
            one.process(100 + 3 * i as u64, f, Some(&warp)).unwrap()
        })
        .collect();
    for threads in [1, 2, 3] {
        let mut window = CpuFrameWindow::new(setup.clone(), threads).unwrap();
        assert_eq!(window.threads(), threads);
        let mut outputs = Vec::new();
        for (i, f) in frames.iter().enumerate() {
            outputs.extend(
                window
                    .submit(100 + 3 * i as u64, f, warp_at(i).as_ref())
                    .unwrap(),
            );
            // Never more than two frames a worker out (the window's memory bound).
            assert!(
                i + 1 - outputs.len() <= 2 * threads,
                "{threads} threads, frame {i}"
            );
            if i == 6 {
                let small = Rgba8::new(64, 64).unwrap();
                assert!(matches!(
                    window.submit(999, &small, None),
                    Err(Error::SizeMismatch { .. })
                ));
            }
        }
        outputs.extend(window.finish().unwrap());
        assert_eq!(outputs.len(), expected.len(), "{threads} threads");
        for (ours, want) in outputs.iter().zip(&expected) {
            assert_eq!(ours, want, "{threads} threads, frame {}", want.index);
        }
        assert!(window.finish().unwrap().is_empty());
        // One frame synchronously afterwards, with the warp in force.
        assert_eq!(
            window.process(7, &frames[9], None).unwrap(),
            one.process(7, &frames[9], None).unwrap()
        );
    }
}

#[test]
fn pipeline_reads_back_no_image_unless_asked() {
    let ctx = common::gpu();
    let mut gpu = GpuFramePipeline::new(&ctx, config(false), 2).unwrap();
    let out = gpu.process(7, &frame(), None).unwrap();
    assert_eq!(out.index, 7);
    assert!(out.bev.is_none());
}

#[test]
fn a_bad_frame_is_an_error_and_the_batch_goes_on() {
    let ctx = common::gpu();
    let mut gpu = GpuFramePipeline::new(&ctx, config(true), 2).unwrap();
    let mut cpu = CpuFramePipeline::new(config(true)).unwrap();
    let small = Rgba8::from_vec(64, 32, vec![0; 64 * 32 * 4]).unwrap();
    assert!(matches!(
        gpu.submit(0, &small, None),
        Err(Error::SizeMismatch { .. })
    ));
    assert!(matches!(
        cpu.process(0, &small, None),
        Err(Error::SizeMismatch { .. })
    ));
    let resized = WarpConfig {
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
    let mut bad = config(false);
    bad.blur_ksize = 4;
    assert!(GpuFramePipeline::new(&ctx, bad.clone(), 1).is_err());
    assert!(CpuFramePipeline::new(bad).is_err());
    let mut bad = config(false);
    bad.warp.homography = [[0.0; 3]; 3];
    assert!(CpuFramePipeline::new(bad).is_err());
}

#[test]
fn edges_lines_and_histogram_of_the_frame_match_the_cpu_twin_exactly() {
    // An integer translation warps exactly on both sides, so everything after it (blur, Canny,
    // Hough, histogram) must agree bit for bit.
    let ctx = common::gpu();
    let img = frame();
    let mut s = config(false);
    s.warp = WarpConfig {
        homography: [[1.0, 0.0, -320.0], [0.0, 1.0, -360.0], [0.0, 0.0, 1.0]],
        ..s.warp
    };
    let mut cpu = CpuFramePipeline::new(s.clone()).unwrap();
    let mut gpu = GpuFramePipeline::new(&ctx, s, 2).unwrap();
    let expected = cpu.process(0, &img, None).unwrap();
    let ours = gpu.process(0, &img, None).unwrap();
    assert!(
        expected.edge_count > 1000,
        "{} edge pixels",
        expected.edge_count
    );
    assert!(!expected.lines.is_empty());
    assert_eq!(ours.edge_count, expected.edge_count);
    assert_eq!(ours.histogram, expected.histogram);
    assert_eq!(ours.lines, expected.lines);
}

#[test]
fn bird_s_eye_histogram_finds_both_lane_bases() {
    // Against OpenCV's chain (undistort, warpPerspective, blur, Canny): the lane bases in the
    // histogram of its bird's-eye edges. Ours undistorts the raw frame in the same pass.
    let ctx = common::gpu();
    let camera: serde_json::Value =
        birdseye::json::read_json(&common::opencv_ref("straight_lines1_pipeline.json")).unwrap();
    let k: [[f64; 3]; 3] =
        serde_json::from_value(camera["undistort"]["camera_matrix"].clone()).unwrap();
    let d: Vec<f64> = serde_json::from_value(camera["undistort"]["dist"].clone()).unwrap();
    let lens = Lens::new(k, Distortion::from_slice(&d).unwrap()).unwrap();
    let s = FrameConfig {
        src_width: 1280,
        src_height: 720,
        warp: WarpConfig {
            homography: common::udacity_bev_homography(),
            out_width: 1280,
            out_height: 720,
            border: Border::Replicate,
            lens: Some(lens),
        },
        blur_ksize: 5,
        blur_sigma: 0.0,
        read_back_bev: false,
        edges: Some(EdgeConfig::lanes(720)),
        lanes: None,
        read_back_bev_rgba: false,
    };
    let opencv_edges =
        birdseye::Gray8::load(&common::opencv_ref("straight_lines1_bev_canny_50_150.png")).unwrap();
    let opencv_hist = birdseye::stages::histogram::cpu::column_histogram(
        &opencv_edges,
        &birdseye::stages::histogram::HistogramConfig::lower_half(720),
    )
    .unwrap();
    let [cv_left, cv_right] = lane_bases(&opencv_hist).map(Option::unwrap);
    let img = frame();
    let mut cpu = CpuFramePipeline::new(s.clone()).unwrap();
    let mut gpu = GpuFramePipeline::new(&ctx, s, 1).unwrap();
    for out in [
        cpu.process(0, &img, None).unwrap(),
        gpu.process(0, &img, None).unwrap(),
    ] {
        let [left, right] = out.lane_bases().map(Option::unwrap);
        assert!(
            left.abs_diff(cv_left) <= 2,
            "left lane base {left}, OpenCV's {cv_left}"
        );
        assert!(
            right.abs_diff(cv_right) <= 2,
            "right lane base {right}, OpenCV's {cv_right}"
        );
    }
}

#[test]
fn compute_pipelines_are_built_once_per_context_whatever_the_frames_in_flight() {
    let ctx = common::gpu();
    let built = |in_flight| {
        let before = ctx.pipelines_built();
        let mut pipeline = GpuFramePipeline::new(&ctx, config(false), in_flight).unwrap();
        pipeline.process(0, &frame(), None).unwrap();
        drop(pipeline);
        ctx.pipelines_built() - before
    };
    let one = built(1);
    assert!(
        one >= 10,
        "{one} pipelines for gray, warp, blur and the edge stages"
    );
    // Later frame pipelines and one-shot calls on the context reuse them.
    assert_eq!(built(3), 0);
    assert_eq!(built(8), 0);
    let before = ctx.pipelines_built();
    birdseye::stages::gray::gpu::gray(&ctx, &frame()).unwrap();
    assert_eq!(
        ctx.pipelines_built(),
        before,
        "the one-shot gray compiled again"
    );
}

#[test]
fn a_colour_branch_builds_no_gray_pipeline() {
    // A context of its own: the gray pipelines must not exist before the one-shot gray.
    let ctx = common::gpu();
    let colour = FrameConfig {
        read_back_bev_rgba: true,
        ..config(false)
    };
    let mut pipeline = GpuFramePipeline::new(&ctx, colour, 1).unwrap();
    pipeline.process(0, &frame(), None).unwrap();
    let before = ctx.pipelines_built();
    birdseye::stages::gray::gpu::gray(&ctx, &frame()).unwrap();
    assert!(
        ctx.pipelines_built() > before,
        "the gray stage was compiled by a pipeline that has no gray pass"
    );
}

#[test]
fn one_device_wait_per_frame_and_small_readback() {
    let ctx = common::gpu();
    let img = frame();
    let mut gpu = GpuFramePipeline::new(&ctx, config(false), 3).unwrap();
    let mut outputs = Vec::new();
    for i in 0..9 {
        outputs.extend(gpu.submit(i, &img, Some(&spec_for(i))).unwrap());
    }
    outputs.extend(gpu.finish().unwrap());
    assert_eq!(outputs.len(), 9);
    let stats = gpu.stats();
    assert_eq!(stats.frames, 9);
    assert_eq!(stats.resumed_frames, 0, "real frames settle in one pass");
    assert_eq!(stats.device_waits, 9, "one wait per frame");
    assert!(
        gpu.readback_bytes() <= 64 * 1024,
        "{} bytes a frame",
        gpu.readback_bytes()
    );
}

#[test]
fn device_times_cover_the_stages_that_ran_on_every_frame() {
    let ctx = common::gpu();
    let img = frame();
    // With the colour branch (lane features; stage 1 warps both views from the frame, so no
    // gray pass) and without the edges: stages 1, 2 and 4 run.
    let mut with_lanes = config(false);
    with_lanes.edges = None;
    with_lanes.lanes = Some(birdseye::stages::lane_features::LaneFeatureConfig::default());
    for (config, edges) in [(config(false), true), (with_lanes, false)] {
        let mut gpu = GpuFramePipeline::new(&ctx, config, 2).unwrap();
        for i in 0..5 {
            gpu.submit(i, &img, None).unwrap();
        }
        gpu.finish().unwrap();
        let Some(times) = gpu.device_times() else {
            assert!(
                !ctx.timestamps,
                "the adapter has timestamps, the pipeline none"
            );
            continue;
        };
        assert_eq!(times.frames, 5);
        let ran: Vec<&str> = times.per_frame().iter().map(|(s, _)| *s).collect();
        let warp = "undistort + warp gray (+ colour or its paint from the frame, with lanes)";
        let want = if edges {
            vec![
                "gray",
                warp,
                "blur",
                "edges (Canny, list, Hough, histogram)",
            ]
        } else {
            vec![warp, "blur", "lane features + list"]
        };
        assert_eq!(ran, want);
        for (stage, ms) in times.per_frame() {
            // lavapipe's kernels take milliseconds; a real GPU's at least microseconds.
            assert!(ms > 0.0 && ms < 10_000.0, "{stage}: {ms} ms a frame");
        }
    }
}

#[test]
fn frame_pipeline_gives_the_same_results_on_both_backends() {
    let ctx = common::gpu();
    let img = frame();
    // An exact (integer translation) warp, so every stage after it agrees bit for bit.
    let mut s = config(false);
    s.warp.homography = [[1.0, 0.0, -320.0], [0.0, 1.0, -360.0], [0.0, 0.0, 1.0]];
    let run = |backend: &Backend| {
        let mut p = FramePipeline::new(backend, s.clone(), 3).unwrap();
        let mut out = Vec::new();
        for i in 0..4 {
            out.extend(p.submit(i, &img, None).unwrap());
        }
        out.extend(p.finish().unwrap());
        out
    };
    let cpu = run(&Backend::Cpu);
    let gpu = run(&Backend::Gpu(ctx));
    assert_eq!(cpu.len(), 4);
    assert_eq!(cpu, gpu);
}

#[test]
fn frames_written_one_after_another_reach_the_device() {
    use birdseye::gpu::{PixelFormat, UploadImage};
    let ctx = common::gpu();
    let upload = UploadImage::new(&ctx, "frame", PixelFormat::Rgba8, 37, 5).unwrap();
    // A device that shares the host's memory (lavapipe in CI) maps the kernels' buffer itself.
    assert_eq!(upload.is_direct(), ctx.maps_storage);
    if ctx.adapter.software {
        assert!(upload.is_direct(), "{}: no mappable storage", ctx.adapter);
    }
    for k in 0..3u32 {
        let data = (0..37 * 5 * 4).map(|i| (i * 7 + k * 31) as u8).collect();
        let img = Rgba8 {
            width: 37,
            height: 5,
            data,
        };
        upload.write(&ctx, &img.data).unwrap();
        assert_eq!(
            upload.image().download_rgba(&ctx).unwrap(),
            img,
            "frame {k}"
        );
    }
}

/// A frame whose only strong edge pixels on a long faint line are at its end: hysteresis
/// promotes the line a tile further each dispatch, so it needs more dispatches than one
/// frame's pass holds (`DISPATCHES_PER_FRAME`), across 1280 / 32 = 40 tiles.
fn faint_line_frame(seed_strong: bool) -> Rgba8 {
    let (w, h) = (1280u32, 720u32);
    let mut data = vec![0u8; (w * h * 4) as usize];
    for y in 350..353 {
        for x in 0..w {
            // Bright enough at the left end for strong edges (a magnitude over 150 after the
            // blur), faint elsewhere (between 50 and 150: weak).
            let v = if seed_strong && x < 24 { 120 } else { 40 };
            let i = ((y * w + x) * 4) as usize;
            data[i..i + 4].copy_from_slice(&[v, v, v, 255]);
        }
    }
    // A white stripe well above the line, for the lane features; its edges are strong, and
    // apart from the line's.
    for y in 40..300 {
        for x in 640..646 {
            let i = ((y * w + x) * 4) as usize;
            data[i..i + 4].copy_from_slice(&[255, 255, 255, 255]);
        }
    }
    Rgba8::from_vec(w, h, data).unwrap()
}

#[test]
fn a_frame_whose_hysteresis_outlasts_a_pass_resumes_and_equals_the_cpu_twin_with_frames_in_flight()
{
    let ctx = common::gpu();
    let gray_only = FrameConfig {
        warp: WarpConfig {
            homography: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            out_width: 1280,
            out_height: 720,
            border: Border::Constant([0, 0, 0, 255]),
            lens: None,
        },
        read_back_bev: true,
        edges: Some(EdgeConfig::lanes(720)),
        ..config(false)
    };
    // With the colour branch too: its lane points come back with the frame's first run.
    let with_lanes = FrameConfig {
        lanes: Some(birdseye::stages::lane_features::LaneFeatureConfig::default()),
        ..gray_only.clone()
    };
    for setup in [gray_only, with_lanes] {
        // The line with no strong end has no edge at all (its edges are all weak): only the
        // stripe's are left.
        let mut cpu = CpuFramePipeline::new(setup.clone()).unwrap();
        let unseeded = cpu.process(0, &faint_line_frame(false), None).unwrap();
        assert!(unseeded.edge_count > 0 && unseeded.edge_count < 1200);
        let seeded = cpu.process(1, &faint_line_frame(true), None).unwrap();
        assert!(
            seeded.edge_count > unseeded.edge_count + 2 * 1200,
            "{} edges: the strong end promotes both sides of the whole line",
            seeded.edge_count
        );
        if setup.lanes.is_some() {
            assert!(!seeded.lane_points.is_empty());
        }
        // Frames in flight: a frame runs again after later frames were queued and used the
        // shared buffers; every output still equals the CPU twin's, in order.
        for in_flight in [1, 3] {
            let mut gpu = GpuFramePipeline::new(&ctx, setup.clone(), in_flight).unwrap();
            let frames = [true, false, true, true, false];
            let mut outputs = Vec::new();
            for (i, seed) in frames.iter().enumerate() {
                outputs.extend(
                    gpu.submit(i as u64, &faint_line_frame(*seed), None)
                        .unwrap(),
                );
            }
            outputs.extend(gpu.finish().unwrap());
            assert_eq!(outputs.len(), frames.len());
            for (i, (out, seed)) in outputs.iter().zip(frames).enumerate() {
                let what = format!(
                    "frame {i}, in flight {in_flight}, lanes {}",
                    setup.lanes.is_some()
                );
                let expected = if seed { &seeded } else { &unseeded };
                assert_eq!(out.index, i as u64);
                assert!(out.bev == expected.bev, "{what}: the blurred views differ");
                assert_eq!(out.edge_count, expected.edge_count, "{what}");
                assert_eq!(out.lines, expected.lines, "{what}");
                assert_eq!(out.histogram, expected.histogram, "{what}");
                assert_eq!(out.lane_points, expected.lane_points, "{what}");
            }
            // The seeded frames, each run three times (40 tiles: one pass of 16 dispatches,
            // then runs of two passes and of four), each run one more wait.
            let stats = gpu.stats();
            assert_eq!(stats.resumed_frames, 3, "in flight {in_flight}");
            assert_eq!(stats.device_waits, 5 + 3 * 2, "in flight {in_flight}");
        }
    }
}

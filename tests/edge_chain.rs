mod common;

use birdseye::frame::{Gray8, Rgba8};
use birdseye::gpu::{GpuImage, Readback};
use birdseye::pipeline::edges::EdgeStages;
use birdseye::pipeline::{lane_bases, Backend, EdgeConfig, FrameConfig, FramePipeline};
use birdseye::stages::histogram::HistogramConfig;
use birdseye::stages::hough::HoughConfig;
use birdseye::stages::warp::{Border, WarpConfig};
use birdseye::stages::{blur, canny, histogram, hough};

/// The frame pipeline's edge chain (identity warp: exact) reads back under 64 KiB a frame and
/// equals the CPU twins and OpenCV's Canny.
#[test]
fn chain_reads_back_little_and_equals_cpu() {
    let ctx = common::gpu();
    let rgba = Rgba8::load(&common::opencv_ref("straight_lines1_decoded_bgr.png")).unwrap();
    let frame = birdseye::stages::gray::cpu::gray(&rgba);
    let edge_config = EdgeConfig {
        canny: canny::CannyConfig::default(),
        hough: HoughConfig {
            max_lines: 4096,
            ..HoughConfig::default()
        },
        histogram: HistogramConfig::lower_half(frame.height),
        roi: None,
    };
    let config = FrameConfig {
        src_width: frame.width,
        src_height: frame.height,
        warp: WarpConfig {
            homography: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            out_width: frame.width,
            out_height: frame.height,
            border: Border::Replicate,
            lens: None,
        },
        blur_ksize: 5,
        blur_sigma: 0.0,
        read_back_bev: false,
        edges: Some(edge_config.clone()),
        lanes: None,
        read_back_bev_rgba: false,
    };
    let mut pipeline = FramePipeline::new(&Backend::Gpu(ctx), config, 2).unwrap();
    let FramePipeline::Gpu(gpu) = &pipeline else {
        unreachable!()
    };
    let readback = gpu.readback_bytes();
    eprintln!("read back {readback} bytes a frame");
    assert!(readback <= 64 * 1024, "{readback} bytes");
    let out = pipeline.process(0, &rgba, None).unwrap();
    let blurred = blur::cpu::gaussian_blur(&frame, 5, 0.0).unwrap();
    let edges = canny::cpu::canny(&blurred, &edge_config.canny).unwrap();
    assert_eq!(
        edges,
        Gray8::load(&common::opencv_ref("straight_lines1_canny_50_150.png")).unwrap()
    );
    assert_eq!(out.edge_count, 18433);
    assert_eq!(
        out.lines,
        hough::cpu::hough_lines(&edges, &edge_config.hough).unwrap()
    );
    assert_eq!(out.lines.len(), 263);
    assert_eq!(
        out.histogram,
        histogram::cpu::column_histogram(&edges, &edge_config.histogram).unwrap()
    );
    // A second frame through the same buffers gives the same answer.
    let again = pipeline.process(1, &rgba, None).unwrap();
    assert_eq!(again.lines, out.lines);
    assert_eq!(again.histogram, out.histogram);
}

/// Bound to another stage's output buffer (here an uploaded bird's-eye frame), the edge stages
/// read it in place, and one pass plus one readback give what the CPU twins and OpenCV's
/// bird's-eye Canny give.
#[test]
fn chain_on_an_existing_gpu_image() {
    let ctx = common::gpu();
    let bev = Gray8::load(&common::opencv_ref("straight_lines1_bev.png")).unwrap();
    let blurred = blur::cpu::gaussian_blur(&bev, 5, 0.0).unwrap();
    let resident = GpuImage::upload_gray(&ctx, "bev", &blurred).unwrap();
    let config = EdgeConfig {
        canny: canny::CannyConfig::default(),
        hough: HoughConfig {
            threshold: 50,
            max_lines: 64,
            ..HoughConfig::default()
        },
        histogram: HistogramConfig::lower_half(bev.height),
        roi: None,
    };
    let stages = EdgeStages::new(&ctx);
    let bindings = stages.bind(&ctx, &resident, &config, 0).unwrap();
    let mut readback = Readback::new(&ctx, "edges", bindings.readback_bytes());
    let mut encoder = ctx.encoder("edges");
    stages.reset(&mut encoder, &bindings);
    {
        let mut pass = encoder.begin_compute_pass(&Default::default());
        stages.record(&mut pass, &bindings);
    }
    stages.copy_results(&mut encoder, &bindings, &readback);
    readback.request(ctx.queue.submit([encoder.finish()]));
    let out = readback
        .read(&ctx, |bytes| bindings.parse(bytes))
        .unwrap()
        .unwrap();
    assert!(out.hysteresis.settled);
    eprintln!("hysteresis: {} dispatches", out.hysteresis.dispatches);
    let expected =
        Gray8::load(&common::opencv_ref("straight_lines1_bev_canny_50_150.png")).unwrap();
    assert_eq!(out.edge_count, 2189);
    assert_eq!(
        out.lines,
        hough::cpu::hough_lines(&expected, &config.hough).unwrap()
    );
    let hist = histogram::cpu::column_histogram(&expected, &config.histogram).unwrap();
    assert_eq!(out.histogram, hist);
    // The lane bases: the two histogram peaks sit near the bird's-eye lane lines (x 320, 960).
    let [left, right] = lane_bases(&hist).map(Option::unwrap);
    eprintln!("lane bases at x = {left}, {right}");
    assert!(
        (250..400).contains(&left) && (880..1040).contains(&right),
        "{left} {right}"
    );
}

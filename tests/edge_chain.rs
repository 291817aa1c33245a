mod common;

use birdseye::frame::{Gray8, Rgba8};
use birdseye::gpu::{GpuImage, Readback};
use birdseye::pipeline::edges::{EdgeBindings, EdgeResults, EdgeStages};
use birdseye::pipeline::{lane_bases, Backend, EdgeConfig, FrameConfig, FramePipeline};
use birdseye::stages::histogram::HistogramConfig;
use birdseye::stages::hough::HoughConfig;
use birdseye::stages::warp::{Border, WarpConfig};
use birdseye::stages::{blur, canny, histogram, hough};

/// OpenCV's bird's-eye view of straight_lines1, and its blur by the CPU twin uploaded.
fn resident_bev(ctx: &birdseye::gpu::GpuContext) -> (Gray8, GpuImage) {
    let bev = Gray8::load(&common::opencv_ref("straight_lines1_bev.png")).unwrap();
    let blurred = blur::cpu::gaussian_blur(&bev, 5, 0.0).unwrap();
    let resident = GpuImage::upload_gray(ctx, "bev", &blurred).unwrap();
    (bev, resident)
}

/// One frame of the edge stages: reset, one pass, the results copied and read back.
fn run_edges(
    ctx: &birdseye::gpu::GpuContext,
    stages: &EdgeStages,
    bindings: &EdgeBindings,
    readback: &mut Readback,
) -> EdgeResults {
    let mut encoder = ctx.encoder("edges");
    stages.reset(&mut encoder, bindings);
    {
        let mut pass = encoder.begin_compute_pass(&Default::default());
        stages.record(&mut pass, bindings);
    }
    stages.copy_results(&mut encoder, bindings, readback);
    readback.request(ctx.queue.submit([encoder.finish()]));
    readback
        .read(ctx, |bytes| bindings.parse(bytes))
        .unwrap()
        .unwrap()
}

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
    let (bev, resident) = resident_bev(&ctx);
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
    let out = run_edges(&ctx, &stages, &bindings, &mut readback);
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

/// The edge chain lists the edges inside a region of interest (a polygon mask and rectangles)
/// where Canny writes them: the count and the lines are those of the CPU edge list over
/// OpenCV's bird's-eye Canny with the same region.
#[test]
fn chain_lists_the_region_of_interest_like_the_cpu_edge_list() {
    use birdseye::stages::edge_list::{self, Rect, Roi};
    let ctx = common::gpu();
    let (bev, resident) = resident_bev(&ctx);
    let (w, h) = (bev.width as f64, bev.height as f64);
    let mut roi = Roi::polygon(
        bev.width,
        bev.height,
        &[[0.1 * w, h], [0.3 * w, 0.2 * h], [0.9 * w, 0.3 * h], [w, h]],
    )
    .unwrap();
    roi.rects = vec![
        Rect {
            x0: 0,
            y0: 0,
            x1: bev.width / 2 + 3,
            y1: bev.height,
        },
        Rect {
            x0: 900,
            y0: 101,
            x1: 1101,
            y1: 700,
        },
    ];
    let config = EdgeConfig {
        canny: canny::CannyConfig::default(),
        hough: HoughConfig {
            threshold: 30,
            max_lines: 64,
            ..HoughConfig::default()
        },
        histogram: HistogramConfig::lower_half(bev.height),
        roi: Some(roi.clone()),
    };
    let stages = EdgeStages::new(&ctx);
    let bindings = stages.bind(&ctx, &resident, &config, 0).unwrap();
    let mut readback = Readback::new(&ctx, "edges", bindings.readback_bytes());
    let expected =
        Gray8::load(&common::opencv_ref("straight_lines1_bev_canny_50_150.png")).unwrap();
    let points = edge_list::cpu::edge_points(&expected, Some(&roi)).unwrap();
    assert!(
        (200..2000).contains(&points.len()),
        "the region keeps some of the 2189 edges: {}",
        points.len()
    );
    let grid = hough::HoughGrid::new(bev.width, bev.height, &config.hough).unwrap();
    let accum = hough::cpu::accumulate(&grid, &points);
    let lines = hough::cpu::lines(&grid, &accum, config.hough.threshold, 64);
    assert!(!lines.is_empty());
    // Twice through the same binding: the second frame starts from the reset list.
    for _ in 0..2 {
        let out = run_edges(&ctx, &stages, &bindings, &mut readback);
        assert_eq!(out.edge_count as usize, points.len());
        assert_eq!(out.lines, lines);
    }
}

mod common;

use birdseye::frame::{Gray8, Rgba8};
use birdseye::stages::edge_chain::{ChainParams, EdgeChain};
use birdseye::stages::histogram::HistogramParams;
use birdseye::stages::hough::HoughParams;
use birdseye::stages::{blur, canny, gray, histogram, hough};

/// The frame-resident chain reads back under 64 KiB a frame and equals the CPU twins.
#[test]
fn chain_reads_back_little_and_equals_cpu() {
    let ctx = common::gpu();
    let frame = gray::cpu::gray(
        &Rgba8::load(&common::opencv_ref("straight_lines1_decoded_bgr.png")).unwrap(),
    );
    let params = ChainParams {
        blur: 5,
        canny: canny::CannyParams::default(),
        hough: HoughParams {
            max_lines: 4096,
            ..HoughParams::default()
        },
        histogram: HistogramParams::lower_half(frame.height),
        roi: None,
    };
    let chain = EdgeChain::new(&ctx, frame.width, frame.height, &params).unwrap();
    let out = chain.process(&ctx, &frame).unwrap();
    eprintln!(
        "edges {}, lines {}, hysteresis rounds {}, read back {} bytes",
        out.edge_count,
        out.lines.len(),
        out.hysteresis_rounds,
        out.readback_bytes
    );
    assert!(
        out.readback_bytes <= 64 * 1024,
        "{} bytes",
        out.readback_bytes
    );
    let blurred = blur::cpu::gaussian_blur(&frame, 5, 0.0).unwrap();
    let edges = canny::cpu::canny(&blurred, &params.canny).unwrap();
    assert_eq!(
        edges,
        Gray8::load(&common::opencv_ref("straight_lines1_canny_50_150.png")).unwrap()
    );
    assert_eq!(out.edge_count, 18433);
    assert_eq!(
        out.lines,
        hough::cpu::hough_lines(&edges, &params.hough).unwrap()
    );
    assert_eq!(out.lines.len(), 263);
    assert_eq!(
        out.histogram,
        histogram::cpu::column_histogram(&edges, &params.histogram).unwrap()
    );
    // A second frame through the same buffers gives the same answer.
    let again = chain.process(&ctx, &frame).unwrap();
    assert_eq!(again.lines, out.lines);
    assert_eq!(again.histogram, out.histogram);
}

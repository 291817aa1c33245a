mod common;

use birdseye::frame::Gray8;
use birdseye::stages::histogram::{self, HistogramConfig};

#[test]
fn gpu_histogram_equals_cpu_on_edge_map() {
    let ctx = common::gpu();
    let edges = Gray8::load(&common::opencv_ref("straight_lines1_canny_50_150.png")).unwrap();
    let params = HistogramConfig::lower_half(edges.height);
    let cpu = histogram::cpu::column_histogram(&edges, &params).unwrap();
    let gpu = histogram::gpu::column_histogram(&ctx, &edges, &params).unwrap();
    assert_eq!(cpu.len(), 1280);
    assert_eq!(cpu, gpu);
    // The counts are the edge pixels of the lower half, column by column.
    let total: u32 = cpu.iter().sum();
    let expected = edges.data[(360 * 1280) as usize..]
        .iter()
        .filter(|&&v| v != 0)
        .count();
    assert_eq!(total as usize, expected);
}

#[test]
fn histogram_of_bright_pixels_in_a_synthetic_frame() {
    let ctx = common::gpu();
    // Three vertical stripes (x = 3, 10 and 12, alone in the last word) in rows 4..9 of a
    // 13x12 frame, value 200; noise 50.
    let mut img = Gray8::new(13, 12).unwrap();
    for y in 0..12 {
        for x in 0..13 {
            let v = if (4..9).contains(&y) && (x == 3 || x == 10 || x == 12) {
                200
            } else {
                50
            };
            img.data[y * 13 + x] = v;
        }
    }
    let params = HistogramConfig {
        y0: 2,
        y1: 10,
        threshold: 100,
    };
    let cpu = histogram::cpu::column_histogram(&img, &params).unwrap();
    let mut expected = vec![0u32; 13];
    expected[3] = 5;
    expected[10] = 5;
    expected[12] = 5;
    assert_eq!(cpu, expected);
    assert_eq!(
        histogram::gpu::column_histogram(&ctx, &img, &params).unwrap(),
        expected
    );
}

#[test]
fn bad_row_ranges_are_errors() {
    let img = Gray8::new(8, 8).unwrap();
    for (y0, y1) in [(4, 4), (5, 2), (0, 9)] {
        let p = HistogramConfig {
            y0,
            y1,
            threshold: 0,
        };
        let err = histogram::cpu::column_histogram(&img, &p).unwrap_err();
        assert!(err.to_string().contains("row range"), "{err}");
    }
}

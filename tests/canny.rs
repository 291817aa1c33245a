mod common;

use birdseye::frame::Gray8;
use birdseye::stages::canny::{self, CannyParams};

fn load(name: &str) -> Gray8 {
    Gray8::load(&common::opencv_ref(name)).expect(name)
}

/// (our pixels that OpenCV also has, our count, OpenCV's count).
fn overlap(ours: &Gray8, theirs: &Gray8) -> (usize, usize, usize) {
    let both = ours
        .data
        .iter()
        .zip(&theirs.data)
        .filter(|(a, b)| **a != 0 && **b != 0)
        .count();
    let count = |g: &Gray8| g.data.iter().filter(|&&v| v != 0).count();
    (both, count(ours), count(theirs))
}

#[test]
fn cpu_canny_equals_opencv_on_blurred_frame() {
    let src = load("straight_lines1_blur5.png");
    let expected = load("straight_lines1_canny_50_150.png");
    let ours = canny::cpu::canny(&src, &CannyParams::default()).unwrap();
    let (both, n_ours, n_cv) = overlap(&ours, &expected);
    eprintln!("ours {n_ours}, opencv {n_cv}, common {both}");
    assert_eq!(n_cv, 18433);
    assert_eq!(
        ours, expected,
        "ours {n_ours}, opencv {n_cv}, common {both}"
    );
}

#[test]
fn gpu_canny_equals_cpu_twin_and_opencv() {
    let ctx = common::gpu();
    let src = load("straight_lines1_blur5.png");
    let expected = load("straight_lines1_canny_50_150.png");
    let params = CannyParams::default();
    let gpu = canny::gpu::canny(&ctx, &src, &params).unwrap();
    let cpu = canny::cpu::canny(&src, &params).unwrap();
    assert_eq!(gpu, cpu);
    assert_eq!(gpu, expected);
}

mod common;

use birdseye::frame::Gray8;
use birdseye::stages::blur;

fn reference_gray() -> Gray8 {
    Gray8::load(&common::opencv_ref("straight_lines1_gray.png")).expect("reference gray")
}

#[test]
fn cpu_blur5_equals_opencv_gaussianblur() {
    let expected = Gray8::load(&common::opencv_ref("straight_lines1_blur5.png")).unwrap();
    let ours = blur::cpu::gaussian_blur(&reference_gray(), 5, 0.0).unwrap();
    let (over, max) = common::diff_stats(&ours.data, &expected.data, 0);
    assert_eq!(over, 0, "{over} pixels differ from OpenCV (max {max})");
}

#[test]
fn gpu_blur_equals_cpu_twin_for_every_kernel_size() {
    let ctx = common::gpu();
    let gray = reference_gray();
    for (ksize, sigma) in [(5, 0.0), (3, 0.0), (9, 0.0), (15, 2.5), (7, 1.2)] {
        let cpu = blur::cpu::gaussian_blur(&gray, ksize, sigma).unwrap();
        let gpu = blur::gpu::gaussian_blur(&ctx, &gray, ksize, sigma).unwrap();
        let (over, max) = common::diff_stats(&cpu.data, &gpu.data, 0);
        assert_eq!(
            over, 0,
            "ksize {ksize} sigma {sigma}: {over} pixels differ (max {max})"
        );
    }
}

#[test]
fn gpu_blur_handles_small_and_odd_sizes() {
    let ctx = common::gpu();
    for (w, h) in [(1, 1), (2, 3), (5, 1), (7, 9), (13, 4)] {
        let data: Vec<u8> = (0..w * h).map(|i| (i * 97 % 253) as u8).collect();
        let img = Gray8::from_vec(w, h, data).unwrap();
        let cpu = blur::cpu::gaussian_blur(&img, 5, 0.0).unwrap();
        let gpu = blur::gpu::gaussian_blur(&ctx, &img, 5, 0.0).unwrap();
        assert_eq!(cpu, gpu, "{w}x{h}");
    }
}

#[test]
fn bad_kernel_sizes_are_typed_errors() {
    let img = Gray8::new(8, 8).unwrap();
    for k in [0, 2, 16, 17] {
        let err = blur::cpu::gaussian_blur(&img, k, 0.0).unwrap_err();
        assert!(err.to_string().contains("ksize"), "{err}");
    }
}

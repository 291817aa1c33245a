mod common;

use birdseye::frame::{Gray8, Rgba8};
use birdseye::stages::bands::Threads;
use birdseye::stages::gray;

fn decoded_frame() -> Rgba8 {
    Rgba8::load(&common::opencv_ref("straight_lines1_decoded_bgr.png")).expect("decoded frame")
}

#[test]
fn cpu_gray_equals_opencv_cvtcolor() {
    let frame = decoded_frame();
    let expected = Gray8::load(&common::opencv_ref("straight_lines1_gray.png")).unwrap();
    let ours = gray::cpu::gray(&frame);
    let (over, max) = common::diff_stats(&ours.data, &expected.data, 0);
    assert_eq!(over, 0, "{over} pixels differ from OpenCV (max {max})");
}

#[test]
fn gpu_gray_equals_cpu_twin() {
    let frame = decoded_frame();
    let cpu = gray::cpu::gray(&frame);
    // The flat kernel with 64-bit loads (shaders/gray_int64.wgsl) and with 32-bit ones.
    for ctx in common::gpu_with_and_without_int64() {
        assert_eq!(gray::gpu::GrayStage::new(&ctx).loads_pairs(), ctx.int64());
        let gpu = gray::gpu::gray(&ctx, &frame).unwrap();
        assert!(cpu == gpu, "int64 {}: GPU gray differs", ctx.int64());
    }
}

#[test]
fn gpu_gray_equals_cpu_twin_at_any_width() {
    for ctx in common::gpu_with_and_without_int64() {
        // Widths that are not whole vec4s (the row kernel): rows of one partial output word, of
        // several whole ones, of whole ones then a partial one; rows starting at every offset in a
        // vec4; one workgroup (64 words x 16 rows) and several each way.
        // Widths that are (the flat kernel, a block of 64 x 64 words a workgroup): one word, and
        // runs that end inside the first block, in the second or after several.
        for (w, h) in [
            (1, 1),
            (3, 2),
            (5, 7),
            (13, 3),
            (75, 3),
            (257, 5),
            (263, 2),
            (1283, 19),
            (4, 1),
            (8, 3),
            (64, 2),
            (1028, 5),
            (1280, 17),
            (1280, 40),
        ] {
            let data: Vec<u8> = (0..w * h * 4).map(|i| (i * 37 % 251) as u8).collect();
            let img = Rgba8::from_vec(w, h, data).unwrap();
            assert_eq!(
                gray::cpu::gray(&img),
                gray::gpu::gray(&ctx, &img).unwrap(),
                "{w}x{h}, int64 {}",
                ctx.int64()
            );
        }
    }
}

#[test]
fn cpu_gray_simd_and_scalar_paths_agree_with_the_formula() {
    // Widths around the 16-pixel SIMD step, so both the kernel and the scalar tail run.
    for (w, h) in [(1, 1), (15, 2), (16, 1), (17, 3), (33, 5), (1283, 2)] {
        let data: Vec<u8> = (0..w * h * 4).map(|i| (i * 37 % 251) as u8).collect();
        let img = Rgba8::from_vec(w, h, data).unwrap();
        let expected: Vec<u8> = img
            .data
            .chunks_exact(4)
            .map(|p| gray::cpu::luma(p[0], p[1], p[2]))
            .collect();
        assert_eq!(gray::cpu::gray(&img).data, expected, "{w}x{h}");
    }
}

#[test]
fn gray_in_row_bands_equals_one_thread() {
    let frame = decoded_frame();
    let one = gray::cpu::gray(&frame);
    let mut banded = Gray8::new(frame.width, frame.height).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    pool.install(|| gray::cpu::gray_into(&frame, &mut banded, Threads::Pool).unwrap());
    assert_eq!(one, banded);
    let mut wrong = Gray8::new(2, 2).unwrap();
    assert!(gray::cpu::gray_into(&frame, &mut wrong, Threads::One).is_err());
}

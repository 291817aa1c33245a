mod common;

use birdseye::frame::Gray8;
use birdseye::stages::bands::Threads;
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
    let gray = reference_gray();
    // The fused kernel's rows two words a load and a store (shaders/blur_int64.wgsl) and one.
    for ctx in common::gpu_with_and_without_int64() {
        assert_eq!(blur::gpu::BlurStage::new(&ctx).loads_pairs(), ctx.int64());
        // 5x5 and 3x3 with sigma 0 run the fused kernel on taps over 16 (`fused_factored`),
        // 5x5 and 3x3 with these sigmas the fused one on the taps, the others two passes.
        let kernels = [
            (5, 0.0),
            (3, 0.0),
            (5, 1.4),
            (3, 0.7),
            (9, 0.0),
            (15, 2.5),
            (7, 1.2),
        ];
        let factored: Vec<bool> = kernels
            .iter()
            .map(|&(k, s)| blur::gpu::runs_factored(&blur::BlurConfig::gaussian(k, s).unwrap()))
            .collect();
        assert_eq!(
            factored,
            [true, true, false, false, false, false, false],
            "{kernels:?}"
        );
        for (ksize, sigma) in kernels {
            let cpu = blur::cpu::gaussian_blur(&gray, ksize, sigma).unwrap();
            let gpu = blur::gpu::gaussian_blur(&ctx, &gray, ksize, sigma).unwrap();
            let (over, max) = common::diff_stats(&cpu.data, &gpu.data, 0);
            assert_eq!(
                over,
                0,
                "ksize {ksize} sigma {sigma}, int64 {}: {over} pixels differ (max {max})",
                ctx.int64()
            );
        }
    }
}

#[test]
fn gpu_blur_handles_small_and_odd_sizes() {
    for ctx in common::gpu_with_and_without_int64() {
        // Also rows of a number of words that is not a multiple of four (the fused kernel's tiles
        // are four words wide), more than one and two 64-row tiles down, and rows wide enough for
        // workgroups (eight tiles, 128 pixels) whose taps all lie inside the row: 258 is the
        // narrowest with one, beside a partial edge group. Those rows are an odd number of words
        // (65, 75, 321: blur_int64.wgsl goes word by word there) or an even one (66, 322: by pairs
        // of words).
        for (w, h) in [
            (1, 1),
            (2, 3),
            (5, 1),
            (7, 9),
            (13, 4),
            (21, 35),
            (37, 66),
            (258, 70),
            (300, 140),
            (1283, 7),
            (264, 70),
            (1286, 67),
        ] {
            let data: Vec<u8> = (0..w * h).map(|i| (i * 97 % 253) as u8).collect();
            let img = Gray8::from_vec(w, h, data).unwrap();
            // Both fused kernels: on the taps over 16 (sigma 0) and on the taps (sigma 1.4).
            for sigma in [0.0, 1.4] {
                let cpu = blur::cpu::gaussian_blur(&img, 5, sigma).unwrap();
                let gpu = blur::gpu::gaussian_blur(&ctx, &img, 5, sigma).unwrap();
                assert_eq!(cpu, gpu, "{w}x{h}, sigma {sigma}, int64 {}", ctx.int64());
            }
        }
    }
}

#[test]
fn gpu_blur_on_taps_over_16_keeps_its_16_bit_halves_apart_at_the_largest_sums() {
    // `fused_factored` adds two pixels' sums in the halves of one word: all-255 areas give the
    // largest sum a half holds (255 * 256 before the rounding), beside 0 in the other half
    // (stripes a pixel wide and two wide, which put 255 in one parity of pixels) and in the
    // next row (stripes across). Any carry between halves, or an overflow, shows.
    let (w, h) = (133, 70);
    type Pattern = fn(u32, u32) -> u8;
    let patterns: [(&str, Pattern); 5] = [
        ("all 255", |_, _| 255),
        ("columns 255 0", |x, _| if x % 2 == 0 { 255 } else { 0 }),
        (
            "columns 255 255 0 0",
            |x, _| if x % 4 < 2 { 255 } else { 0 },
        ),
        ("rows 255 0", |_, y| if y % 2 == 0 { 255 } else { 0 }),
        ("checker", |x, y| if (x + y) % 2 == 0 { 255 } else { 0 }),
    ];
    for ctx in common::gpu_with_and_without_int64() {
        for (name, pattern) in patterns {
            let data: Vec<u8> = (0..w * h).map(|i| pattern(i % w, i / w)).collect();
            let img = Gray8::from_vec(w, h, data).unwrap();
            for ksize in [3, 5] {
                let kernel = blur::BlurConfig::gaussian(ksize, 0.0).unwrap();
                assert!(blur::gpu::runs_factored(&kernel));
                assert_eq!(
                    blur::cpu::gaussian_blur(&img, ksize, 0.0).unwrap().data,
                    naive_blur(&img, kernel.taps()),
                    "{name}, ksize {ksize}: the CPU twin"
                );
                let cpu = blur::cpu::gaussian_blur(&img, ksize, 0.0).unwrap();
                let gpu = blur::gpu::gaussian_blur(&ctx, &img, ksize, 0.0).unwrap();
                assert_eq!(cpu, gpu, "{name}, ksize {ksize}, int64 {}", ctx.int64());
            }
        }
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

/// The textbook formula OpenCV's fixed point implements: horizontal then vertical with
/// REFLECT_101, `(Σ_j k_j Σ_i k_i src + 2^15) >> 16`, one pixel at a time.
fn naive_blur(img: &Gray8, taps: &[u32]) -> Vec<u8> {
    let (w, h) = (img.width as i64, img.height as i64);
    let r = taps.len() as i64 / 2;
    let px = |x: i64, y: i64| {
        img.data[blur::reflect_101(y, h) * w as usize + blur::reflect_101(x, w)] as u32
    };
    let mut out = Vec::with_capacity(img.data.len());
    for y in 0..h {
        for x in 0..w {
            let mut acc = 1u32 << 15;
            for (j, &kj) in taps.iter().enumerate() {
                let row: u32 = taps
                    .iter()
                    .enumerate()
                    .map(|(i, &ki)| ki * px(x + i as i64 - r, y + j as i64 - r))
                    .sum();
                acc += kj * row;
            }
            out.push((acc >> 16) as u8);
        }
    }
    out
}

#[test]
fn cpu_blur_equals_the_naive_formula_for_every_size_and_path() {
    // Sizes around the column tile (1024) and the SIMD widths; kernels on the 16-bit path
    // (taps multiples of 16) and the 32-bit path.
    let kernels = [(5, 0.0), (3, 0.0), (1, 0.0), (7, 1.2), (15, 2.5), (9, 0.0)];
    for (w, h) in [(1, 1), (2, 3), (5, 1), (17, 9), (1030, 3), (2049, 2)] {
        let data: Vec<u8> = (0..w * h).map(|i| (i * 97 % 253) as u8).collect();
        let img = Gray8::from_vec(w, h, data).unwrap();
        for (k, sigma) in kernels {
            let kernel = blur::BlurConfig::gaussian(k, sigma).unwrap();
            let ours = blur::cpu::blur_with_kernel(&img, &kernel);
            assert_eq!(
                ours.data,
                naive_blur(&img, kernel.taps()),
                "{w}x{h} k={k} s={sigma}"
            );
        }
    }
}

#[test]
fn blur_in_row_bands_equals_one_thread() {
    let gray = reference_gray();
    let kernel = blur::BlurConfig::gaussian(5, 0.0).unwrap();
    let one = blur::cpu::blur_with_kernel(&gray, &kernel);
    let mut banded = Gray8::new(gray.width, gray.height).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    pool.install(|| blur::cpu::blur_into(&gray, &kernel, &mut banded, Threads::Pool).unwrap());
    assert_eq!(one, banded);
    let mut wrong = Gray8::new(3, 3).unwrap();
    let err = blur::cpu::blur_into(&gray, &kernel, &mut wrong, Threads::One).unwrap_err();
    assert!(err.to_string().contains("blur destination"), "{err}");
}

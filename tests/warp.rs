mod common;

use birdseye::camera::{Distortion, Lens};
use birdseye::frame::{Gray8, Rgba8};
use birdseye::gpu::{GpuImage, PixelFormat};
use birdseye::stages::bands::Threads;
use birdseye::stages::warp::{self, Border, WarpConfig};
use birdseye::stages::{gray, warp::cpu, warp::gpu};

#[derive(serde::Deserialize)]
struct Pipeline {
    undistort: Undistort,
    bev: Bev,
}
#[derive(serde::Deserialize)]
struct Undistort {
    camera_matrix: [[f64; 3]; 3],
    dist: Vec<f64>,
}
#[derive(serde::Deserialize)]
struct Bev {
    #[serde(rename = "H")]
    h: [[f64; 3]; 3],
}

fn pipeline() -> Pipeline {
    birdseye::json::read_json(&common::opencv_ref("straight_lines1_pipeline.json")).unwrap()
}

fn lens(p: &Pipeline) -> Lens {
    Lens::new(
        p.undistort.camera_matrix,
        Distortion::from_slice(&p.undistort.dist).unwrap(),
    )
    .unwrap()
}

const IDENTITY: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// Share of channel values within `tol` of the reference, and the largest difference.
fn agreement(ours: &Rgba8, reference: &Rgba8, tol: u8) -> (f64, u8) {
    assert_eq!(
        (ours.width, ours.height),
        (reference.width, reference.height)
    );
    let (mut within, mut total, mut max) = (0usize, 0usize, 0u8);
    for (a, b) in ours
        .data
        .chunks_exact(4)
        .zip(reference.data.chunks_exact(4))
    {
        for c in 0..3 {
            let d = a[c].abs_diff(b[c]);
            max = max.max(d);
            within += (d <= tol) as usize;
            total += 1;
        }
    }
    (within as f64 / total as f64, max)
}

#[test]
fn bev_warp_matches_opencv_warpperspective() {
    let p = pipeline();
    let undistorted = Rgba8::load(&common::opencv_ref("straight_lines1_undistorted.png")).unwrap();
    let expected = Rgba8::load(&common::opencv_ref("straight_lines1_bev.png")).unwrap();
    let spec = WarpConfig {
        homography: p.bev.h,
        out_width: 1280,
        out_height: 720,
        border: Border::Constant([0, 0, 0, 255]),
        lens: None,
    };
    let ours = cpu::warp_rgba(&undistorted, &spec).unwrap();
    // OpenCV 5 blends in f32; the fixed point of OpenCV 4 (ours) gives the same byte for 97%
    // of the values (bit-identical with OpenCV 4.14, checked outside the tests).
    let (exact, _) = agreement(&ours, &expected, 0);
    eprintln!("bev cpu: {:.4}% identical", exact * 100.0);
    assert!(exact >= 0.97, "only {:.3}% identical", exact * 100.0);
    let (share, max) = agreement(&ours, &expected, 2);
    eprintln!(
        "bev cpu: {:.4}% within 2 levels, max diff {max}",
        share * 100.0
    );
    assert!(share >= 0.99, "only {:.3}% within 2 levels", share * 100.0);

    let ctx = common::gpu();
    let on_gpu = gpu::warp_rgba(&ctx, &undistorted, &spec).unwrap();
    let (share, max) = agreement(&on_gpu, &expected, 2);
    eprintln!(
        "bev gpu: {:.4}% within 2 levels, max diff {max}",
        share * 100.0
    );
    assert!(share >= 0.99, "only {:.3}% within 2 levels", share * 100.0);
}

#[test]
fn fused_undistortion_matches_opencv_undistort() {
    let p = pipeline();
    let raw = Rgba8::load(&common::opencv_ref("straight_lines1_decoded_bgr.png")).unwrap();
    let expected = Rgba8::load(&common::opencv_ref("straight_lines1_undistorted.png")).unwrap();
    let spec = WarpConfig {
        homography: IDENTITY,
        out_width: 1280,
        out_height: 720,
        border: Border::Constant([0, 0, 0, 255]),
        lens: Some(lens(&p)),
    };
    let ours = cpu::warp_rgba(&raw, &spec).unwrap();
    // cv2.undistort remaps with fixed-point maps, as we blend: nearly every value identical
    // (the rest are positions on the other side of a 1/64-px rounding boundary).
    let (exact, _) = agreement(&ours, &expected, 0);
    eprintln!("undistort cpu: {:.4}% identical", exact * 100.0);
    assert!(exact >= 0.999, "only {:.3}% identical", exact * 100.0);
    let (share, max) = agreement(&ours, &expected, 2);
    eprintln!(
        "undistort cpu: {:.4}% within 2 levels, max diff {max}",
        share * 100.0
    );
    assert!(share >= 0.99, "only {:.3}% within 2 levels", share * 100.0);

    let ctx = common::gpu();
    let on_gpu = gpu::warp_rgba(&ctx, &raw, &spec).unwrap();
    let (share, max) = agreement(&on_gpu, &expected, 2);
    eprintln!(
        "undistort gpu: {:.4}% within 2 levels, max diff {max}",
        share * 100.0
    );
    assert!(share >= 0.99, "only {:.3}% within 2 levels", share * 100.0);
}

#[test]
fn fused_undistort_and_bev_is_close_to_the_two_step_opencv_chain() {
    // One pass over the output (raw frame -> bird's-eye) against OpenCV's two passes
    // (undistort, then warpPerspective): the two-step chain interpolates twice, so allow more.
    let p = pipeline();
    let raw = Rgba8::load(&common::opencv_ref("straight_lines1_decoded_bgr.png")).unwrap();
    let expected = Rgba8::load(&common::opencv_ref("straight_lines1_bev.png")).unwrap();
    let spec = WarpConfig {
        homography: p.bev.h,
        out_width: 1280,
        out_height: 720,
        border: Border::Constant([0, 0, 0, 255]),
        lens: Some(lens(&p)),
    };
    let ours = cpu::warp_rgba(&raw, &spec).unwrap();
    let (share, max) = agreement(&ours, &expected, 8);
    eprintln!(
        "fused chain: {:.4}% within 8 levels, max diff {max}",
        share * 100.0
    );
    assert!(share >= 0.97, "only {:.3}% within 8 levels", share * 100.0);
}

#[test]
fn gpu_warp_equals_cpu_twin_bit_for_bit() {
    // Integer blend after a 1/32-px quantization: the twins can differ only where their f32
    // positions round to different 1/32 steps, which lavapipe's never do on these cases. Both
    // shapes of the kernels: with the subgroup vote (the windowed runs' groups skip the
    // tap-by-tap code) and with its fallback.
    for ctx in common::gpu_with_and_without_vote() {
        gpu_warp_equals_cpu_twin_on(&ctx);
    }
}

fn gpu_warp_equals_cpu_twin_on(ctx: &birdseye::gpu::GpuContext) {
    let vote = ctx.subgroup_vote();
    let p = pipeline();
    let raw = Rgba8::load(&common::opencv_ref("straight_lines1_decoded_bgr.png")).unwrap();
    let raw_gray = gray::cpu::gray(&raw);
    let cases = [
        (
            p.bev.h,
            Some(lens(&p)),
            Border::Constant([7, 8, 9, 255]),
            1280,
            720,
        ),
        (p.bev.h, None, Border::Replicate, 640, 360),
        (IDENTITY, Some(lens(&p)), Border::Replicate, 1283, 721),
        (
            p.bev.h,
            Some(lens(&p)),
            Border::Constant([0, 0, 0, 255]),
            401,
            999,
        ),
    ];
    for (h, lens, border, w, ht) in cases {
        let spec = WarpConfig {
            homography: h,
            out_width: w,
            out_height: ht,
            border,
            lens,
        };
        let cpu_gray = cpu::warp_gray(&raw_gray, &spec).unwrap();
        let gpu_gray = gpu::warp_gray(ctx, &raw_gray, &spec).unwrap();
        let (over, max) = common::diff_stats(&cpu_gray.data, &gpu_gray.data, 0);
        assert_eq!(
            over, 0,
            "gray {w}x{ht} {border:?} (vote {vote}): {over} pixels differ (max {max})"
        );

        let cpu_rgba = cpu::warp_rgba(&raw, &spec).unwrap();
        let gpu_rgba = gpu::warp_rgba(ctx, &raw, &spec).unwrap();
        let (over, max) = common::diff_stats(&cpu_rgba.data, &gpu_rgba.data, 0);
        assert_eq!(
            over, 0,
            "rgba {w}x{ht} {border:?} (vote {vote}): {over} values differ (max {max})"
        );

        // Both views in one dispatch from the RGBA frame (the frame pipeline's), computing the
        // positions or by the run map (built, then read in place of them): the same bytes.
        type BothViews =
            fn(&birdseye::gpu::GpuContext, &Rgba8, &WarpConfig) -> birdseye::Result<(Gray8, Rgba8)>;
        let both_ways: [(&str, BothViews); 2] = [
            ("both views", gpu::warp_both),
            ("by the run map", gpu::warp_both_by_run_map),
        ];
        for (way, warp_both) in both_ways {
            let (both_gray, both_rgba) = warp_both(ctx, &raw, &spec).unwrap();
            assert!(
                both_gray == cpu_gray,
                "{way}, gray {w}x{ht} {border:?} (vote {vote}): differs"
            );
            assert!(
                both_rgba == cpu_rgba,
                "{way}, rgba {w}x{ht} {border:?} (vote {vote}): differs"
            );
        }
    }
    // Views of two sizes are not one warp's.
    let spec = WarpConfig {
        homography: IDENTITY,
        out_width: 8,
        out_height: 8,
        border: Border::Replicate,
        lens: None,
    };
    let stage = gpu::WarpStage::new(ctx);
    let src = GpuImage::upload_rgba(ctx, "src", &raw).unwrap();
    let gray_view = GpuImage::new(ctx, "gray view", PixelFormat::Gray8, 8, 8).unwrap();
    let rgba_view = GpuImage::new(ctx, "rgba view", PixelFormat::Rgba8, 8, 4).unwrap();
    let err = stage
        .bind_both(ctx, &src, (&gray_view, &rgba_view), &spec)
        .unwrap_err();
    assert!(err.to_string().contains("warp images"), "{err}");
}

#[test]
fn border_modes_behave_on_a_shifted_image() {
    // Shift by half the width: the left half comes from outside the source.
    let src = Gray8::from_vec(8, 2, (0..16).map(|v| v as u8 * 10 + 5).collect()).unwrap();
    let shift = [[1.0, 0.0, 4.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let spec = |border| WarpConfig {
        homography: shift,
        out_width: 8,
        out_height: 2,
        border,
        lens: None,
    };
    let constant = cpu::warp_gray(&src, &spec(Border::Constant([99, 0, 0, 0]))).unwrap();
    assert_eq!(&constant.data[..4], &[99, 99, 99, 99]);
    assert_eq!(&constant.data[4..8], &src.data[0..4]);
    let replicate = cpu::warp_gray(&src, &spec(Border::Replicate)).unwrap();
    assert_eq!(&replicate.data[..4], &[5, 5, 5, 5]);
    let ctx = common::gpu();
    assert_eq!(
        gpu::warp_gray(&ctx, &src, &spec(Border::Replicate)).unwrap(),
        replicate
    );
    assert_eq!(
        gpu::warp_gray(&ctx, &src, &spec(Border::Constant([99, 0, 0, 0]))).unwrap(),
        constant
    );
}

#[test]
fn bad_warp_specs_are_errors_not_panics() {
    let src = Gray8::new(16, 16).unwrap();
    let base = WarpConfig {
        homography: IDENTITY,
        out_width: 16,
        out_height: 16,
        border: Border::Replicate,
        lens: None,
    };
    let singular = WarpConfig {
        homography: [[1.0, 2.0, 0.0], [2.0, 4.0, 0.0], [0.0, 0.0, 0.0]],
        ..base.clone()
    };
    let nan = WarpConfig {
        homography: [[f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        ..base.clone()
    };
    let zero = WarpConfig {
        out_width: 0,
        ..base.clone()
    };
    let huge = WarpConfig {
        out_height: 20000,
        ..base.clone()
    };
    let ctx = common::gpu();
    for (name, spec) in [
        ("singular", singular),
        ("nan", nan),
        ("zero", zero),
        ("huge", huge),
    ] {
        let err = cpu::warp_gray(&src, &spec).expect_err(name);
        assert!(!err.to_string().is_empty());
        assert!(gpu::warp_gray(&ctx, &src, &spec).is_err(), "{name} on GPU");
    }
    assert!(warp::invert_homography(&IDENTITY, "H").is_ok());
}

#[test]
fn four_point_homography_reproduces_opencv_bev_matrix() {
    let p = pipeline();
    let src = [
        [585.0, 455.0],
        [705.0, 455.0],
        [1130.0, 720.0],
        [190.0, 720.0],
    ];
    let dst = [[320.0, 0.0], [960.0, 0.0], [960.0, 720.0], [320.0, 720.0]];
    let h = birdseye::calib::homography::four_point(&src, &dst).unwrap();
    for (r, (row, expected_row)) in h.iter().zip(&p.bev.h).enumerate() {
        for (c, (&value, &expected)) in row.iter().zip(expected_row).enumerate() {
            assert!(
                (value - expected).abs() < 1e-9 * expected.abs().max(1.0),
                "H[{r}][{c}] = {value} vs OpenCV's {expected}"
            );
        }
    }
}

/// OpenCV's fixed-point bilinear warp written out per pixel from the twin's public position
/// function: the reference the SIMD kernels and the row code must reproduce exactly.
fn fixed_point_reference(
    src: &[u8],
    channels: usize,
    sw: u32,
    sh: u32,
    spec: &WarpConfig,
) -> Vec<u8> {
    let u = spec.uniform(sw, sh, channels == 4).unwrap();
    let (sw, sh) = (sw as i32, sh as i32);
    let border = u.border_value.to_le_bytes();
    let replicate = spec.border == Border::Replicate;
    let tap = |x: i32, y: i32, c: usize| -> u32 {
        if x >= 0 && x < sw && y >= 0 && y < sh {
            src[channels * (y * sw + x) as usize + c] as u32
        } else if replicate {
            src[channels * (y.clamp(0, sh - 1) * sw + x.clamp(0, sw - 1)) as usize + c] as u32
        } else {
            border[c] as u32
        }
    };
    let mut out = Vec::new();
    for y in 0..spec.out_height {
        for x in 0..spec.out_width {
            let Some((sx, sy)) = cpu::source_position(&u, x, y) else {
                let outside = if replicate { [0, 0, 0, 255] } else { border };
                out.extend_from_slice(&outside[..channels]);
                continue;
            };
            let (qx, qy) = (cpu::quantize_position(sx), cpu::quantize_position(sy));
            let (x0, y0, ax, ay) = (qx >> 5, qy >> 5, (qx & 31) as u32, (qy & 31) as u32);
            for c in 0..channels {
                out.push(cpu::blend(
                    tap(x0, y0, c),
                    tap(x0 + 1, y0, c),
                    tap(x0, y0 + 1, c),
                    tap(x0 + 1, y0 + 1, c),
                    ax,
                    ay,
                ));
            }
        }
    }
    out
}

fn parity_cases(p: &Pipeline) -> Vec<WarpConfig> {
    let cases = [
        (
            p.bev.h,
            Some(lens(p)),
            Border::Constant([7, 8, 9, 255]),
            1280,
            720,
        ),
        (p.bev.h, None, Border::Replicate, 640, 360),
        (IDENTITY, Some(lens(p)), Border::Replicate, 1283, 721),
        (
            p.bev.h,
            Some(lens(p)),
            Border::Constant([0, 0, 0, 255]),
            401,
            999,
        ),
        (p.bev.h, None, Border::Constant([0, 0, 0, 255]), 1280, 720),
    ];
    cases
        .into_iter()
        .map(
            |(homography, lens, border, out_width, out_height)| WarpConfig {
                homography,
                out_width,
                out_height,
                border,
                lens,
            },
        )
        .collect()
}

#[test]
fn cpu_warp_equals_the_fixed_point_formula_on_every_path() {
    let p = pipeline();
    let raw = Rgba8::load(&common::opencv_ref("straight_lines1_decoded_bgr.png")).unwrap();
    let raw_gray = gray::cpu::gray(&raw);
    let mut specs = parity_cases(&p);
    // A small source (taps at every edge, runs shorter than the SIMD widths) and a zoom.
    specs.push(WarpConfig {
        homography: [[3.1, 0.2, -2.0], [0.1, 2.9, -1.5], [0.0001, 0.0002, 1.0]],
        out_width: 37,
        out_height: 29,
        border: Border::Replicate,
        lens: None,
    });
    let small =
        Rgba8::from_vec(9, 7, (0..9 * 7 * 4).map(|i| (i * 53 % 251) as u8).collect()).unwrap();
    for spec in &specs {
        for (src, src_gray) in [(&raw, &raw_gray), (&small, &gray::cpu::gray(&small))] {
            let g = cpu::warp_gray(src_gray, spec).unwrap();
            let expected = fixed_point_reference(&src_gray.data, 1, src.width, src.height, spec);
            let (over, max) = common::diff_stats(&g.data, &expected, 0);
            assert_eq!(
                over, 0,
                "gray {}x{}: {over} differ (max {max})",
                spec.out_width, spec.out_height
            );
            let c = cpu::warp_rgba(src, spec).unwrap();
            let expected = fixed_point_reference(&src.data, 4, src.width, src.height, spec);
            let (over, max) = common::diff_stats(&c.data, &expected, 0);
            assert_eq!(
                over, 0,
                "rgba {}x{}: {over} differ (max {max})",
                spec.out_width, spec.out_height
            );
        }
    }
}

#[test]
fn warp_in_row_bands_equals_one_thread() {
    let p = pipeline();
    let raw = Rgba8::load(&common::opencv_ref("straight_lines1_decoded_bgr.png")).unwrap();
    let raw_gray = gray::cpu::gray(&raw);
    let spec = &parity_cases(&p)[0];
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap();
    let u = spec.uniform(raw.width, raw.height, false).unwrap();
    let mut g = Gray8::new(spec.out_width, spec.out_height).unwrap();
    pool.install(|| cpu::warp_gray_into(&raw_gray, &u, &mut g, Threads::Pool).unwrap());
    assert_eq!(g, cpu::warp_gray(&raw_gray, spec).unwrap());
    let u = spec.uniform(raw.width, raw.height, true).unwrap();
    let mut c = Rgba8::from_vec(spec.out_width, spec.out_height, vec![0; 4 * 1280 * 720]).unwrap();
    pool.install(|| cpu::warp_rgba_into(&raw, &u, &mut c, Threads::Pool).unwrap());
    let rgba_view = cpu::warp_rgba(&raw, spec).unwrap();
    assert_eq!(c, rgba_view);
    // Both views at once, from positions computed per band and from a map, on the pool.
    let gray_view = cpu::warp_gray(&raw_gray, spec).unwrap();
    let (mut g2, mut c2) = (
        Gray8::new(spec.out_width, spec.out_height).unwrap(),
        c.clone(),
    );
    c2.data.fill(0);
    pool.install(|| {
        cpu::warp_gray_and_rgba_into(&raw_gray, &raw, &u, &mut g2, &mut c2, Threads::Pool).unwrap()
    });
    assert_eq!((&g2, &c2), (&gray_view, &rgba_view));
    let map = cpu::WarpMap::new(&u);
    g2.data.fill(0);
    c2.data.fill(0);
    pool.install(|| {
        cpu::warp_gray_and_rgba_mapped_into(&raw_gray, &raw, &map, &mut g2, &mut c2, Threads::Pool)
            .unwrap()
    });
    assert_eq!((&g2, &c2), (&gray_view, &rgba_view));
    g2.data.fill(0);
    pool.install(|| cpu::warp_gray_mapped_into(&raw_gray, &map, &mut g2, Threads::Pool).unwrap());
    assert_eq!(g2, gray_view);
    let u = spec.uniform(raw.width, raw.height, false).unwrap();
    let mut wrong = Gray8::new(3, 3).unwrap();
    let err = cpu::warp_gray_into(&raw_gray, &u, &mut wrong, Threads::One).unwrap_err();
    assert!(err.to_string().contains("warp destination"), "{err}");
}

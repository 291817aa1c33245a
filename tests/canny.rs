mod common;

use birdseye::frame::Gray8;
use birdseye::stages::canny::{self, CannyConfig};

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
    let ours = canny::cpu::canny(&src, &CannyConfig::default()).unwrap();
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
    let src = load("straight_lines1_blur5.png");
    let expected = load("straight_lines1_canny_50_150.png");
    let params = CannyConfig::default();
    let cpu = canny::cpu::canny(&src, &params).unwrap();
    assert_eq!(cpu, expected);
    // With the subgroup vote (rows without a magnitude above `low` skip the sector test,
    // about half of this frame's) and with its fallback.
    for ctx in common::gpu_with_and_without_vote() {
        let gpu = canny::gpu::canny(&ctx, &src, &params).unwrap();
        assert!(gpu == cpu, "vote {}: GPU edges differ", ctx.subgroup_vote());
    }
    // With the edge map stored two words at a time (shaders/canny_int64.wgsl) and one.
    for ctx in common::gpu_with_and_without_int64() {
        let gpu = canny::gpu::canny(&ctx, &src, &params).unwrap();
        assert!(gpu == cpu, "int64 {}: GPU edges differ", ctx.int64());
    }
}

#[test]
fn cpu_canny_equals_opencv_on_birds_eye_frame() {
    use birdseye::stages::blur;
    let bev = load("straight_lines1_bev.png");
    let expected = load("straight_lines1_bev_canny_50_150.png");
    let blurred = blur::cpu::gaussian_blur(&bev, 5, 0.0).unwrap();
    let ours = canny::cpu::canny(&blurred, &CannyConfig::default()).unwrap();
    let (both, n_ours, n_cv) = overlap(&ours, &expected);
    eprintln!("bev: ours {n_ours}, opencv {n_cv}, common {both}");
    assert_eq!(n_cv, 2189);
    assert_eq!(ours, expected);
}

/// Pseudo-random smooth texture: long weak chains that cross many hysteresis tiles.
fn texture(w: u32, h: u32, seed: u32) -> Gray8 {
    let mut s = seed;
    let mut data: Vec<u8> = (0..w * h)
        .map(|_| {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (s >> 24) as u8
        })
        .collect();
    // Two box passes make ridges and valleys of every orientation.
    for _ in 0..2 {
        let src = data.clone();
        for y in 0..h as i64 {
            for x in 0..w as i64 {
                let mut sum = 0u32;
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let xx = (x + dx).clamp(0, w as i64 - 1);
                        let yy = (y + dy).clamp(0, h as i64 - 1);
                        sum += src[(yy * w as i64 + xx) as usize] as u32;
                    }
                }
                data[(y * w as i64 + x) as usize] = (sum / 9) as u8;
            }
        }
    }
    Gray8::from_vec(w, h, data).unwrap()
}

#[test]
fn gpu_canny_equals_cpu_on_odd_sizes_l1_and_l2() {
    for ctx in common::gpu_with_and_without_vote() {
        canny_on_odd_sizes(&ctx);
    }
    // The edge map stored a word and two words at a time (shaders/canny_int64.wgsl), on rows
    // of an odd (203, 130 pixels: 51 and 33 words) and an even number of words (150 pixels: 38,
    // the last tile's six words three pairs; 1288: 322).
    for ctx in common::gpu_with_and_without_int64() {
        assert_eq!(
            canny::gpu::CannyStage::new(&ctx).stores_pairs(),
            ctx.int64()
        );
        canny_on_odd_sizes(&ctx);
    }
}

fn canny_on_odd_sizes(ctx: &birdseye::gpu::GpuContext) {
    for (w, h, seed) in [
        (1, 1, 1),
        (3, 2, 2),
        (203, 150, 3),
        (130, 67, 4),
        (150, 70, 5),
        (1288, 40, 6),
    ] {
        let img = texture(w, h, seed);
        for params in [
            CannyConfig {
                low: 5.0,
                high: 60.0,
                l2: false,
            },
            CannyConfig {
                low: 5.5,
                high: 60.5,
                l2: true,
            },
        ] {
            let cpu = canny::cpu::canny(&img, &params).unwrap();
            let gpu = canny::gpu::canny(ctx, &img, &params).unwrap();
            let edges = cpu.data.iter().filter(|&&v| v != 0).count();
            let vote = ctx.subgroup_vote();
            assert_eq!(
                gpu, cpu,
                "{w}x{h} {params:?}, vote {vote} ({edges} edge pixels)"
            );
            if w > 100 {
                assert!(edges > 500, "{w}x{h}: only {edges} edge pixels");
            }
        }
    }
}

#[test]
fn row_bands_on_the_pool_give_the_one_thread_edges() {
    use birdseye::stages::bands::Threads;
    // Four workers: sixteen bands of at least 16 rows, so edges cross many band boundaries
    // (hysteresis must follow them from one band's STRONG pixels into the next band's WEAK ones).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(4)
        .build()
        .unwrap();
    let frame = load("straight_lines1_blur5.png");
    let cases = [
        (frame, CannyConfig::default()),
        (
            texture(203, 150, 3),
            CannyConfig {
                low: 5.0,
                high: 60.0,
                l2: false,
            },
        ),
        (
            texture(130, 267, 4),
            CannyConfig {
                low: 5.5,
                high: 60.5,
                l2: true,
            },
        ),
        (
            texture(7, 17, 5),
            CannyConfig {
                low: 5.0,
                high: 60.0,
                l2: false,
            },
        ),
    ];
    let mut scratch = canny::cpu::CannyScratch::default();
    for (img, params) in &cases {
        let one = canny::cpu::canny(img, params).unwrap();
        let mut banded = Gray8::new(img.width, img.height).unwrap();
        pool.install(|| {
            canny::cpu::canny_into(img, params, &mut banded, &mut scratch, Threads::Pool).unwrap()
        });
        let edges = one.data.iter().filter(|&&v| v != 0).count();
        assert_eq!(
            banded, one,
            "{}x{} ({edges} edge pixels)",
            img.width, img.height
        );
        if img.width > 100 {
            assert!(
                edges > 500,
                "{}x{}: only {edges} edge pixels",
                img.width,
                img.height
            );
        }
    }
}

#[test]
fn hysteresis_keeps_weak_pixels_connected_to_strong_ones() {
    // A horizontal step whose contrast fades along x: strong at the left, weak at the right,
    // with a flat gap in the middle that cuts the chain: only the left part may survive, and
    // the weak pixels next to it must.
    let (w, h) = (40u32, 9u32);
    let mut img = Gray8::new(w, h).unwrap();
    for y in 0..h {
        for x in 0..w {
            let step = match x {
                0..=9 => 60,   // |dy| = 4 * 60 = 240 > high
                10..=19 => 20, // 80: weak, touching the strong part
                20..=24 => 0,  // gap
                _ => 20,       // weak, cut off
            };
            img.data[(y * w + x) as usize] = if y >= 4 { 100 + step } else { 100 };
        }
    }
    let params = CannyConfig {
        low: 50.0,
        high: 150.0,
        l2: false,
    };
    let edges = canny::cpu::canny(&img, &params).unwrap();
    let row_edges = |x: u32| (0..h).any(|y| edges.get(x, y) != 0);
    assert!((1..9).all(row_edges), "strong part");
    assert!(
        (11..19).all(row_edges),
        "weak part joined to the strong one"
    );
    assert!(!(26..40).any(row_edges), "weak part cut off by the gap");
    let ctx = common::gpu();
    assert_eq!(canny::gpu::canny(&ctx, &img, &params).unwrap(), edges);
}

/// A weak diagonal chain from one corner of the frame to the other, strong only near its start,
/// whose edge pixels pass from each tile to its diagonal neighbour through the tiles' common
/// corner alone ((31, 31) then (32, 32), neither (32, 31) nor (31, 32)): the neighbour reads
/// one bit of the tile before it. In the four orientations (the seed at each corner), so that
/// the promotions run against every order in which the tiles are listed and run.
#[test]
fn hysteresis_follows_a_weak_chain_through_the_corners_of_the_tiles() {
    let n = 256u32;
    let params = CannyConfig {
        low: 50.0,
        high: 150.0,
        l2: false,
    };
    let ctx = common::gpu();
    for (flip_x, flip_y) in [(false, false), (true, false), (false, true), (true, true)] {
        let at = |x: u32, y: u32| {
            (
                if flip_x { n - 1 - x } else { x },
                if flip_y { n - 1 - y } else { y },
            )
        };
        // A two-pixel ridge beside the diagonal, brighter on its near side (pixels (k + 1, k)
        // +20 and (k + 2, k) +10, three times that for k < 6): its far edge is the diagonal
        // itself, an 8-connected chain of single pixels.
        let mut img = Gray8::new(n, n).unwrap();
        img.data.fill(100);
        for k in 0..n {
            let seed = if k < 6 { 3 } else { 1 };
            for (j, rise) in [(1, 20), (2, 10)] {
                if k + j < n {
                    let (x, y) = at(k + j, k);
                    img.data[(y * n + x) as usize] += (rise * seed) as u8;
                }
            }
        }
        let cpu = canny::cpu::canny(&img, &params).unwrap();
        let edge = |x: u32, y: u32| {
            let (x, y) = at(x, y);
            cpu.get(x, y) != 0
        };
        for corner in [32, 64, 96, 128, 160, 192, 224] {
            let (a, b) = (corner - 1, corner);
            assert!(
                edge(a, a) && edge(b, b) && !edge(b, a) && !edge(a, b),
                "flip {flip_x} {flip_y}: the CPU twin's chain does not cross the corner at {corner}"
            );
        }
        let gpu = canny::gpu::canny(&ctx, &img, &params).unwrap();
        assert!(gpu == cpu, "flip {flip_x} {flip_y}: GPU edges differ");
    }
}

#[test]
fn bad_thresholds_are_errors_not_panics() {
    let img = Gray8::new(16, 16).unwrap();
    for (low, high, what) in [
        (150.0, 50.0, "above the high"),
        (-1.0, 50.0, "low threshold"),
        (10.0, f32::NAN, "high threshold"),
        (10.0, f32::INFINITY, "high threshold"),
    ] {
        let p = CannyConfig {
            low,
            high,
            l2: false,
        };
        let err = canny::cpu::canny(&img, &p).unwrap_err().to_string();
        assert!(err.contains(what), "{err}");
    }
    let ctx = common::gpu();
    let p = CannyConfig {
        low: 150.0,
        high: 50.0,
        l2: false,
    };
    assert!(canny::gpu::canny(&ctx, &img, &p).is_err());
}

#[test]
fn flat_image_has_no_edges() {
    let img = Gray8::from_vec(33, 17, vec![77; 33 * 17]).unwrap();
    let cpu = canny::cpu::canny(&img, &CannyConfig::default()).unwrap();
    assert!(cpu.data.iter().all(|&v| v == 0));
    let ctx = common::gpu();
    assert_eq!(
        canny::gpu::canny(&ctx, &img, &CannyConfig::default()).unwrap(),
        cpu
    );
}

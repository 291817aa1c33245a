mod common;

use birdseye::camera::{Distortion, Lens};
use birdseye::frame::{Gray8, Rgba8};
use birdseye::stages::lane_features::{self, cpu, gpu, LaneFeatureConfig, PaintThreshold};
use birdseye::stages::warp::{self, Border, WarpConfig};

/// The Udacity bird's-eye view of a test image (undistortion fused), 1280x720.
fn udacity_bev(name: &str) -> Rgba8 {
    #[derive(serde::Deserialize)]
    struct Calibration {
        camera_matrix: [[f64; 3]; 3],
        dist_coeffs_k1k2p1p2k3: Vec<f64>,
    }
    let cal: Calibration =
        birdseye::json::read_json(&common::opencv_ref("udacity_calibration.json")).unwrap();
    let lens = Lens::new(
        cal.camera_matrix,
        Distortion::from_slice(&cal.dist_coeffs_k1k2p1p2k3).unwrap(),
    )
    .unwrap();
    let h = common::udacity_bev_homography();
    let img = Rgba8::load(
        &common::data_dir()
            .join("udacity_advanced_lane_lines/test_images")
            .join(name),
    )
    .unwrap();
    let spec = WarpConfig {
        homography: h,
        out_width: 1280,
        out_height: 720,
        border: Border::Constant([0, 0, 0, 255]),
        lens: Some(lens),
    };
    warp::cpu::warp_rgba(&img, &spec).unwrap()
}

fn crop(img: &Rgba8, x0: u32, y0: u32, w: u32, h: u32) -> Rgba8 {
    let mut data = Vec::with_capacity((4 * w * h) as usize);
    for y in y0..y0 + h {
        let start = 4 * (y * img.width + x0) as usize;
        data.extend_from_slice(&img.data[start..start + 4 * w as usize]);
    }
    Rgba8::from_vec(w, h, data).unwrap()
}

/// Rows wider than one GPU workgroup's segment (1856 pixels): the frame's columns repeated from
/// a shifting start, so lines cross the segment boundaries at varying offsets.
fn wide(img: &Rgba8, width: u32) -> Rgba8 {
    let mut data = Vec::with_capacity((4 * width * img.height) as usize);
    for y in 0..img.height {
        for x in 0..width {
            let sx = (x + 7 * y) % img.width;
            let at = 4 * (y * img.width + sx) as usize;
            data.extend_from_slice(&img.data[at..at + 4]);
        }
    }
    Rgba8::from_vec(width, img.height, data).unwrap()
}

fn count(mask: &Gray8) -> usize {
    mask.data.iter().filter(|&&v| v != 0).count()
}

fn assert_parity(ctx: &birdseye::gpu::GpuContext, img: &Rgba8, config: &LaneFeatureConfig) {
    let on_cpu = cpu::lane_features(img, config).unwrap();
    let on_gpu = gpu::lane_features(ctx, img, config).unwrap();
    assert_eq!((on_gpu.width, on_gpu.height), (img.width, img.height));
    let differing = on_cpu
        .data
        .iter()
        .zip(&on_gpu.data)
        .filter(|(a, b)| a != b)
        .count();
    assert_eq!(
        differing,
        0,
        "{}x{} {config:?}: {differing} pixels differ (cpu {} features, gpu {})",
        img.width,
        img.height,
        count(&on_cpu),
        count(&on_gpu)
    );
    assert!(on_cpu.data.iter().all(|&v| v == 0 || v == 255));
}

#[test]
fn gpu_matches_cpu_bit_for_bit_on_real_frames() {
    // With the vote, a SIMD group whose pixels are all below both channels' minimum skips the
    // window tests; without it, every group runs them.
    let contexts = common::gpu_with_and_without_vote();
    let wide = LaneFeatureConfig {
        thin: false,
        ..LaneFeatureConfig::default()
    };
    for name in ["test1.jpg", "test4.jpg", "test5.jpg"] {
        let bev = udacity_bev(name);
        for config in [LaneFeatureConfig::default(), wide] {
            for ctx in &contexts {
                assert_parity(ctx, &bev, &config);
            }
        }
        let n = count(&cpu::lane_features(&bev, &LaneFeatureConfig::default()).unwrap());
        eprintln!("{name}: {n} thin features");
        // Two lines over most of 720 rows, one point a row each, and little else.
        assert!((500..16384).contains(&n), "{name}: {n} features");
    }
}

#[test]
fn gpu_matches_cpu_on_odd_sizes_and_configs() {
    let contexts = common::gpu_with_and_without_vote();
    let bev = udacity_bev("test5.jpg");
    let small = LaneFeatureConfig::new(
        3,
        2,
        PaintThreshold { min: 0, margin: 1 },
        PaintThreshold { min: 0, margin: 1 },
        true,
    )
    .unwrap();
    let widest = LaneFeatureConfig::new(
        64,
        64,
        PaintThreshold {
            min: 100,
            margin: 20,
        },
        PaintThreshold {
            min: 30,
            margin: 20,
        },
        true,
    )
    .unwrap();
    for (x0, y0, w, h) in [
        (0, 0, 1280, 720),
        (301, 400, 1277 - 301, 33),
        (290, 100, 131, 97),
        (330, 500, 5, 7),
        (0, 719, 1280, 1),
        (250, 0, 1, 720),
    ] {
        let img = crop(&bev, x0, y0, w, h);
        let imgs = if w == 1280 && h == 720 {
            // Two and three segments a row, the last one partial.
            vec![img.clone(), wide(&img, 1857), wide(&img, 4001)]
        } else {
            vec![img]
        };
        for img in &imgs {
            for config in [
                small,
                widest,
                LaneFeatureConfig::for_stripe_width(9).unwrap(),
            ] {
                for thin in [true, false] {
                    for ctx in &contexts {
                        assert_parity(ctx, img, &LaneFeatureConfig { thin, ..config });
                    }
                }
            }
        }
    }
}

/// A synthetic road row: light concrete with a yellow stripe, asphalt with a white stripe, and
/// sunlit concrete running into a shadow; each row the same.
fn synthetic_road() -> Rgba8 {
    let (w, h) = (400u32, 8u32);
    let mut data = Vec::new();
    for _ in 0..h {
        for x in 0..w {
            let p: [u8; 4] = match x {
                60..=71 => [215, 180, 70, 255],    // yellow paint, 12 px
                0..=139 => [175, 170, 165, 255],   // light concrete
                200..=209 => [225, 225, 230, 255], // white paint, 10 px
                140..=259 => [70, 70, 75, 255],    // asphalt
                260..=329 => [175, 170, 165, 255], // sunlit concrete ...
                _ => [40, 40, 45, 255],            // ... into a tree's shadow
            };
            data.extend_from_slice(&p);
        }
    }
    Rgba8::from_vec(w, h, data).unwrap()
}

#[test]
fn finds_yellow_on_concrete_and_white_stripes_but_not_edges_or_shadows() {
    let img = synthetic_road();
    let config = LaneFeatureConfig::for_stripe_width(16).unwrap();
    let wide = cpu::lane_features(
        &img,
        &LaneFeatureConfig {
            thin: false,
            ..config
        },
    )
    .unwrap();
    let row: Vec<u32> = (0..img.width).filter(|&x| wide.get(x, 3) != 0).collect();
    assert_eq!(
        row,
        (60..=71).chain(200..=209).collect::<Vec<_>>(),
        "wide features of a row"
    );
    let thin = cpu::lane_features(&img, &config).unwrap();
    let row: Vec<u32> = (0..img.width).filter(|&x| thin.get(x, 3) != 0).collect();
    // Run centres: 60..=71 -> 65 and 66 (both middle pixels: their mean is the centre),
    // 200..=209 -> 204 and 205.
    assert_eq!(row, vec![65, 66, 204, 205]);
    // Gray luma of the yellow stripe and the concrete differ by only a few levels: the
    // yellow channel is what finds it.
    let luma = |p: [u8; 3]| birdseye::stages::gray::cpu::luma(p[0], p[1], p[2]) as i32;
    assert!((luma([215, 180, 70]) - luma([175, 170, 165])).abs() < 15);
    let ctx = common::gpu();
    assert_eq!(gpu::lane_features(&ctx, &img, &config).unwrap(), thin);
}

#[test]
fn bad_configurations_and_sizes_are_errors() {
    let d = LaneFeatureConfig::default();
    let bad = LaneFeatureConfig {
        side_window_px: 0,
        ..d
    };
    let img = synthetic_road();
    assert!(cpu::lane_features(&img, &bad).is_err());
    let ctx = common::gpu();
    assert!(gpu::lane_features(&ctx, &img, &bad).is_err());
    assert!(lane_features::LaneFeatureConfig::for_stripe_width(200).is_err());
}

#[test]
fn gpu_feature_list_gives_the_same_lanes_as_the_cpu_twins() {
    use birdseye::gpu::{GpuImage, PixelFormat};
    use birdseye::lanes::{BevGeometry, LaneFinder, LaneFinderConfig, MAX_FEATURE_POINTS};
    use birdseye::stages::edge_list;

    let ctx = common::gpu();
    let config = LaneFeatureConfig::default();
    let geometry = BevGeometry::new(1280, 720, 3.7 / 640.0, 30.0 / 720.0, 626.0, 719.5).unwrap();
    // The GPU path as the pipeline runs it: the feature dispatch lists its pixels on the device;
    // only the count and the list come back.
    let stage = gpu::LaneFeatureStage::new(&ctx);
    for name in ["test4.jpg", "test5.jpg"] {
        let bev = udacity_bev(name);
        let src = GpuImage::upload_rgba(&ctx, "bev", &bev).unwrap();
        let mask = GpuImage::new(&ctx, "mask", PixelFormat::Gray8, 1280, 720).unwrap();
        let binding = stage
            .bind_listing(&ctx, &src, &mask, &config, MAX_FEATURE_POINTS as u32)
            .unwrap();
        let list = binding.points().expect("a listing binding lists");
        ctx.run_pass("lane_features", |pass| stage.record(pass, &binding));
        let count = list.read_count(&ctx).unwrap() as usize;
        assert!(count <= MAX_FEATURE_POINTS, "{name}: {count} points");
        let on_gpu = list.download(&ctx).unwrap();
        let cpu_mask = cpu::lane_features(&bev, &config).unwrap();
        let on_cpu = edge_list::cpu::edge_points(&cpu_mask, None).unwrap();
        assert_eq!(on_gpu, on_cpu, "{name}: feature lists differ");
        assert_eq!(
            mask.download_gray(&ctx).unwrap(),
            cpu_mask,
            "{name}: masks differ"
        );
        // The frame pipeline's binding: the same list, no mask written.
        let list_only = stage
            .bind_list_only(&ctx, &src, &config, MAX_FEATURE_POINTS as u32)
            .unwrap();
        ctx.run_pass("lane_features list only", |pass| {
            stage.record(pass, &list_only)
        });
        let only = list_only.points().expect("a list-only binding lists");
        assert_eq!(only.download(&ctx).unwrap(), on_cpu, "{name}: list only");
        eprintln!("{name}: {count} points, {} bytes read back", 4 + 4 * count);
        let mut a = LaneFinder::new(LaneFinderConfig::default(), geometry).unwrap();
        let mut b = a.clone();
        let (from_gpu, from_cpu) = (a.process(&on_gpu).unwrap(), b.process(&on_cpu).unwrap());
        assert!(
            from_gpu.left.is_some() && from_gpu.right.is_some(),
            "{name}"
        );
        assert_eq!(from_gpu, from_cpu);
    }
}

#[test]
fn gpu_feature_list_counts_every_feature_and_stores_up_to_its_capacity() {
    use birdseye::gpu::{GpuImage, PixelFormat};
    use birdseye::stages::edge_list;

    let ctx = common::gpu();
    // Unthinned: whole stripes, several features in most words of the mask that have one.
    let unthinned = LaneFeatureConfig {
        thin: false,
        ..LaneFeatureConfig::default()
    };
    let bev = wide(&udacity_bev("test5.jpg"), 1283);
    let expected =
        edge_list::cpu::edge_points(&cpu::lane_features(&bev, &unthinned).unwrap(), None).unwrap();
    assert!(expected.len() > 5000, "{} features", expected.len());
    let stage = gpu::LaneFeatureStage::new(&ctx);
    let src = GpuImage::upload_rgba(&ctx, "bev", &bev).unwrap();
    let mask = GpuImage::new(&ctx, "mask", PixelFormat::Gray8, bev.width, bev.height).unwrap();
    let room = expected.len() as u32 + 10;
    for capacity in [room, 1000] {
        let binding = stage
            .bind_listing(&ctx, &src, &mask, &unthinned, capacity)
            .unwrap();
        let list = binding.points().unwrap();
        // Twice through the same binding, the count cleared in between (as the pipeline does).
        for _ in 0..2 {
            let mut encoder = ctx.encoder("lane features twice");
            list.reset(&mut encoder);
            {
                let mut pass = encoder.begin_compute_pass(&Default::default());
                stage.record(&mut pass, &binding);
            }
            ctx.queue.submit([encoder.finish()]);
            assert_eq!(list.read_count(&ctx).unwrap() as usize, expected.len());
            let stored = list.download(&ctx).unwrap();
            if capacity == room {
                assert_eq!(stored, expected);
            } else {
                // Which 1000 are stored depends on the order the device appends in.
                assert_eq!(stored.len(), 1000);
                assert!(stored.iter().all(|p| expected
                    .binary_search_by_key(&(p >> 16, p & 0xffff), |q| (q >> 16, q & 0xffff))
                    .is_ok()));
            }
        }
    }
    // A binding without a list leaves no points behind.
    assert!(stage
        .bind(&ctx, &src, &mask, &unthinned)
        .unwrap()
        .points()
        .is_none());
}

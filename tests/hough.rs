mod common;

use birdseye::frame::Gray8;
use birdseye::gpu::GpuImage;
use birdseye::stages::hough::{self, HoughConfig};
use birdseye::stages::segments::{self, Segment, SegmentConfig};

fn pipeline() -> serde_json::Value {
    let path = common::opencv_ref("straight_lines1_pipeline.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn edges() -> Gray8 {
    Gray8::load(&common::opencv_ref("straight_lines1_canny_50_150.png")).unwrap()
}

#[test]
fn cpu_hough_lines_equal_opencv() {
    let reference = pipeline();
    let expected: Vec<[f32; 2]> =
        serde_json::from_value(reference["HoughLines_full"]["lines_rho_theta"].clone()).unwrap();
    let ours = hough::cpu::hough_lines(&edges(), &HoughConfig::default()).unwrap();
    eprintln!("ours {}, opencv {}", ours.len(), expected.len());
    let same = ours
        .iter()
        .zip(&expected)
        .filter(|(a, b)| a.rho == b[0] && a.theta == b[1])
        .count();
    eprintln!("identical in order: {same}");
    assert_eq!(ours.len(), expected.len());
    assert_eq!(same, expected.len());
}

#[test]
fn cpu_segments_match_opencv_longest() {
    let reference = pipeline();
    let expected: Vec<[f32; 4]> =
        serde_json::from_value(reference["HoughLinesP_full"]["segments_x1y1x2y2"].clone()).unwrap();
    let mut expected: Vec<Segment> = expected
        .iter()
        .map(|s| Segment {
            x1: s[0],
            y1: s[1],
            x2: s[2],
            y2: s[3],
        })
        .collect();
    expected.sort_by(|a, b| b.length().total_cmp(&a.length()));
    let ours = segments::cpu::segments(&edges(), &SegmentConfig::default()).unwrap();
    eprintln!("ours {}, opencv {}", ours.len(), expected.len());
    let close = |a: &Segment, b: &Segment| {
        let d = |x1: f32, y1: f32, x2: f32, y2: f32| (x1 - x2).hypot(y1 - y2);
        let same = d(a.x1, a.y1, b.x1, b.y1).max(d(a.x2, a.y2, b.x2, b.y2));
        let flip = d(a.x1, a.y1, b.x2, b.y2).max(d(a.x2, a.y2, b.x1, b.y1));
        same.min(flip)
    };
    let mut worst = 0.0f32;
    for cv in &expected[..10] {
        let best = ours
            .iter()
            .map(|o| close(o, cv))
            .fold(f32::INFINITY, f32::min);
        let near = ours
            .iter()
            .min_by(|a, b| close(a, cv).total_cmp(&close(b, cv)));
        eprintln!(
            "opencv {cv:?} len {:.0}: best end distance {best:.2} {near:?}",
            cv.length()
        );
        worst = worst.max(best);
    }
    assert!(worst <= 3.0, "worst {worst}");
}

#[test]
fn cpu_segments_identical_to_opencv() {
    let reference = pipeline();
    let expected: Vec<[f32; 4]> =
        serde_json::from_value(reference["HoughLinesP_full"]["segments_x1y1x2y2"].clone()).unwrap();
    let ours: Vec<[f32; 4]> = segments::cpu::segments(&edges(), &SegmentConfig::default())
        .unwrap()
        .iter()
        .map(|s| [s.x1, s.y1, s.x2, s.y2])
        .collect();
    assert_eq!(ours.len(), 85);
    assert_eq!(ours, expected);
}

#[test]
fn gpu_edge_list_accumulator_and_peaks_equal_cpu() {
    use birdseye::stages::edge_list;
    let ctx = common::gpu();
    let edges = edges();
    let params = HoughConfig::default();
    let run = hough::gpu::HoughRun::new(&ctx, &edges, &params, None).unwrap();
    run.run(&ctx);
    let cpu_points = edge_list::cpu::edge_points(&edges, None).unwrap();
    assert_eq!(cpu_points.len(), 18433);
    assert_eq!(run.list.list.download(&ctx).unwrap(), cpu_points);
    let grid = hough::HoughGrid::new(edges.width, edges.height, &params).unwrap();
    let cpu_accum = hough::cpu::accumulate(&grid, &cpu_points);
    assert_eq!(run.hough.download_accumulator(&ctx).unwrap(), cpu_accum);
    let cpu_peaks = hough::cpu::peaks(&grid, &cpu_accum, params.threshold);
    assert_eq!(run.hough.read_peaks(&ctx).unwrap(), cpu_peaks);
    assert_eq!(
        run.hough.read_lines(&ctx).unwrap(),
        hough::cpu::hough_lines(&edges, &params).unwrap()
    );
}

/// Edges of a few lines across a `width` x `height` image: rows, columns and a diagonal.
fn drawn_lines(width: u32, height: u32) -> Gray8 {
    let mut data = vec![0u8; (width * height) as usize];
    for y in 0..height {
        for x in 0..width {
            let on = y % 17 == 3 || x % 23 == 5 || x * height == y * width;
            if on {
                data[(y * width + x) as usize] = 255;
            }
        }
    }
    Gray8::from_vec(width, height, data).unwrap()
}

/// The first `width` columns of `src`.
fn left_columns(src: &Gray8, width: u32) -> Gray8 {
    let data = (0..src.height)
        .flat_map(|y| &src.row(y)[..width as usize])
        .copied()
        .collect();
    Gray8::from_vec(width, src.height, data).unwrap()
}

#[test]
fn every_vote_kernel_gives_the_cpu_accumulator_and_peaks() {
    use birdseye::stages::edge_list;
    use hough::gpu::HoughVote;
    let ctx = common::gpu();
    let full = edges();
    let cases = [
        // 180 angles: (cos, sin) from the kernel's uniform buffer, an invocation a point
        // (atomics) or an invocation an angle (plain stores).
        (
            full.clone(),
            HoughConfig::default(),
            vec![HoughVote::Points, HoughVote::Rows],
        ),
        // 2200 angles, more than that buffer holds: the products from a table.
        (
            left_columns(&full, 400),
            HoughConfig {
                theta: std::f32::consts::PI / 2200.0,
                threshold: 60,
                ..HoughConfig::default()
            },
            vec![HoughVote::PointsTable],
        ),
        // A list buffer too small for the angle kernel's uniform binding of its first 16384
        // points (100 x 150 pixels): every point from the storage buffer.
        (
            drawn_lines(100, 150),
            HoughConfig::default(),
            vec![HoughVote::Points, HoughVote::Rows],
        ),
        // 181 angles (not a whole SIMD step of the angle kernel's), another threshold.
        (
            left_columns(&full, 700),
            HoughConfig {
                theta: std::f32::consts::PI / 181.0,
                threshold: 70,
                ..HoughConfig::default()
            },
            vec![HoughVote::Points, HoughVote::Rows, HoughVote::PointsTable],
        ),
    ];
    let list_stage = edge_list::gpu::EdgeListStage::new(&ctx);
    let stage = hough::gpu::HoughStage::new(&ctx);
    for (edges, params, votes) in cases {
        let points = edge_list::cpu::edge_points(&edges, None).unwrap();
        assert!(points.len() > 1000, "{} edge points", points.len());
        let grid = hough::HoughGrid::new(edges.width, edges.height, &params).unwrap();
        let cpu_accum = hough::cpu::accumulate(&grid, &points);
        let cpu_peaks = hough::cpu::peaks(&grid, &cpu_accum, params.threshold);
        assert!(!cpu_peaks.is_empty(), "no peak to compare");
        let image = GpuImage::upload_gray(&ctx, "edges", &edges).unwrap();
        let list = list_stage.bind(&ctx, &image, None).unwrap();
        for vote in votes {
            let b = stage
                .bind_with_vote(&ctx, &list, edges.width, edges.height, &params, vote)
                .unwrap();
            // The angle kernel takes the list's first 16384 points from a uniform binding
            // where the list's buffer holds them (the full frame's 18433 points: those and
            // the rest from storage), else all from storage.
            let head = vote == HoughVote::Rows && edges.width * edges.height >= 16384;
            assert_eq!(b.reads_head_from_uniform(), head, "{vote:?}");
            // Twice on one binding: the clear must leave nothing of the first run.
            for _ in 0..2 {
                list_stage.run(&ctx, &list);
                ctx.run_pass("hough", |pass| stage.record(pass, &b));
                let what = format!("{vote:?}, {} angles", grid.numangle);
                assert_eq!(b.download_accumulator(&ctx).unwrap(), cpu_accum, "{what}");
                assert_eq!(b.read_peaks(&ctx).unwrap(), cpu_peaks, "{what}");
            }
        }
    }
    // The adapter's choice: the angle kernel on a software adapter, atomics on a GPU.
    let chosen = hough::gpu::HoughVote::for_adapter(&ctx, 180);
    let expected = if ctx.adapter.software {
        HoughVote::Rows
    } else {
        HoughVote::Points
    };
    assert_eq!(chosen, expected);
    assert_eq!(
        hough::gpu::HoughVote::for_adapter(&ctx, 2200),
        HoughVote::PointsTable
    );
    // A uniform-buffer kernel asked for more angles than the buffer holds is an error.
    let image = GpuImage::upload_gray(&ctx, "edges", &full).unwrap();
    let list = list_stage.bind(&ctx, &image, None).unwrap();
    let many = HoughConfig {
        theta: std::f32::consts::PI / 2200.0,
        ..HoughConfig::default()
    };
    let err = stage
        .bind_with_vote(&ctx, &list, full.width, full.height, &many, HoughVote::Rows)
        .unwrap_err();
    assert!(err.to_string().contains("angles"), "{err}");
}

#[test]
fn hough_on_opencv_roi_edges_equals_opencv_with_votes() {
    let reference = pipeline();
    let expected: Vec<[f32; 3]> =
        serde_json::from_value(reference["HoughLines_roi"]["lines_rho_theta_votes"].clone())
            .unwrap();
    let roi_edges = Gray8::load(&common::opencv_ref("straight_lines1_canny_roi.png")).unwrap();
    let ours: Vec<[f32; 3]> = hough::cpu::hough_lines(&roi_edges, &HoughConfig::default())
        .unwrap()
        .iter()
        .map(|l| [l.rho, l.theta, l.votes as f32])
        .collect();
    assert_eq!(ours, expected);
}

#[test]
fn polygon_roi_limits_voting_like_opencv_mask() {
    use birdseye::stages::edge_list::{self, Roi};
    let reference = pipeline();
    let polygon: Vec<[f64; 2]> =
        serde_json::from_value(reference["roi"]["polygon"].clone()).unwrap();
    let edges = edges();
    let roi = Roi::polygon(edges.width, edges.height, &polygon).unwrap();
    let opencv_roi = Gray8::load(&common::opencv_ref("straight_lines1_canny_roi.png")).unwrap();
    let ours = edge_list::cpu::edge_points(&edges, Some(&roi)).unwrap();
    let theirs = edge_list::cpu::edge_points(&opencv_roi, None).unwrap();
    let common_points = ours
        .iter()
        .filter(|p| theirs.binary_search(p).is_ok())
        .count();
    eprintln!(
        "roi: ours {}, opencv {}, common {common_points}",
        ours.len(),
        theirs.len()
    );
    assert_eq!(theirs.len(), 2699);
    // fillPoly's rasterisation of the slanted sides differs from ours by a pixel at most.
    assert!(common_points as f64 >= 0.99 * theirs.len() as f64);
    assert!(common_points as f64 >= 0.99 * ours.len() as f64);
    // GPU compaction inside the same mask and rectangles agrees exactly with the CPU.
    let ctx = common::gpu();
    assert_eq!(
        edge_list::gpu::edge_points(&ctx, &edges, Some(&roi)).unwrap(),
        ours
    );
    let windows = Roi::rects(vec![
        edge_list::Rect {
            x0: 200,
            y0: 600,
            x1: 400,
            y1: 720,
        },
        edge_list::Rect {
            x0: 900,
            y0: 500,
            x1: 1100,
            y1: 620,
        },
    ])
    .unwrap();
    let cpu_win = edge_list::cpu::edge_points(&edges, Some(&windows)).unwrap();
    assert!(!cpu_win.is_empty());
    assert!(cpu_win.iter().all(|&p| {
        let (x, y) = edge_list::unpack(p);
        (200..400).contains(&x) && (600..720).contains(&y)
            || (900..1100).contains(&x) && (500..620).contains(&y)
    }));
    assert_eq!(
        edge_list::gpu::edge_points(&ctx, &edges, Some(&windows)).unwrap(),
        cpu_win
    );
    // Voting inside the polygon on the GPU equals the CPU on the same points.
    let params = HoughConfig::default();
    let run = hough::gpu::HoughRun::new(&ctx, &edges, &params, Some(&roi)).unwrap();
    run.run(&ctx);
    let grid = hough::HoughGrid::new(edges.width, edges.height, &params).unwrap();
    let accum = hough::cpu::accumulate(&grid, &ours);
    assert_eq!(run.hough.download_accumulator(&ctx).unwrap(), accum);
    assert_eq!(
        run.hough.read_peaks(&ctx).unwrap(),
        hough::cpu::peaks(&grid, &accum, 100)
    );
}

#[test]
fn bad_hough_parameters_are_errors() {
    let img = Gray8::new(64, 48).unwrap();
    let cases = [
        (
            HoughConfig {
                rho: 0.0,
                ..HoughConfig::default()
            },
            "rho",
        ),
        (
            HoughConfig {
                rho: -1.0,
                ..HoughConfig::default()
            },
            "rho",
        ),
        (
            HoughConfig {
                rho: f32::NAN,
                ..HoughConfig::default()
            },
            "rho",
        ),
        (
            HoughConfig {
                theta: 0.0,
                ..HoughConfig::default()
            },
            "theta",
        ),
        (
            HoughConfig {
                theta: -0.1,
                ..HoughConfig::default()
            },
            "theta",
        ),
        (
            HoughConfig {
                min_theta: 2.0,
                max_theta: 1.0,
                ..HoughConfig::default()
            },
            "theta range",
        ),
        (
            HoughConfig {
                max_lines: 0,
                ..HoughConfig::default()
            },
            "max_lines",
        ),
        (
            HoughConfig {
                rho: 1e-6,
                ..HoughConfig::default()
            },
            "rho",
        ),
        (
            HoughConfig {
                theta: 1e-9,
                ..HoughConfig::default()
            },
            "theta",
        ),
    ];
    let ctx = common::gpu();
    for (params, what) in cases {
        let err = hough::cpu::hough_lines(&img, &params)
            .unwrap_err()
            .to_string();
        assert!(err.contains(what), "{params:?}: {err}");
        let err = hough::gpu::hough_lines(&ctx, &img, &params)
            .unwrap_err()
            .to_string();
        assert!(err.contains(what), "{params:?}: {err}");
        let sp = SegmentConfig {
            hough: params,
            ..SegmentConfig::default()
        };
        if params.max_lines > 0 && params.min_theta <= params.max_theta {
            assert!(segments::cpu::segments(&img, &sp).is_err(), "{params:?}");
        }
    }
    for (min_length, max_gap) in [(-1.0, 10.0), (50.0, -1.0), (f32::NAN, 1.0)] {
        let sp = SegmentConfig {
            min_length,
            max_gap,
            ..SegmentConfig::default()
        };
        assert!(segments::cpu::segments(&img, &sp).is_err());
    }
}

#[test]
fn accumulator_larger_than_the_device_allows_is_an_error() {
    let ctx = common::gpu();
    let limit = ctx
        .limits
        .max_storage_buffer_binding_size
        .min(ctx.limits.max_buffer_size)
        .min(u32::MAX as u64);
    // An accumulator just over the device's buffer limit (within the CPU's own bound when the
    // device is the smaller one).
    let img = Gray8::new(640, 480).unwrap();
    let cells_wanted = limit / 4 + 1024;
    let rows = 182.0f64; // 180 angles and the border
    let rho = (2.0 * 1120.0 + 1.0) * rows / cells_wanted as f64;
    let params = HoughConfig {
        rho: rho as f32,
        ..HoughConfig::default()
    };
    let err = hough::gpu::hough_lines(&ctx, &img, &params)
        .unwrap_err()
        .to_string();
    eprintln!("limit {limit}: {err}");
    assert!(err.contains("accumulator"), "{err}");
}

#[test]
fn empty_edge_map_gives_empty_results() {
    let img = Gray8::new(320, 240).unwrap();
    let ctx = common::gpu();
    assert!(hough::cpu::hough_lines(&img, &HoughConfig::default())
        .unwrap()
        .is_empty());
    assert!(hough::gpu::hough_lines(&ctx, &img, &HoughConfig::default())
        .unwrap()
        .is_empty());
    assert!(segments::cpu::segments(&img, &SegmentConfig::default())
        .unwrap()
        .is_empty());
    assert!(
        segments::gpu::segments(&ctx, &img, &SegmentConfig::default())
            .unwrap()
            .is_empty()
    );
}

#[test]
fn gpu_segments_equal_cpu() {
    let ctx = common::gpu();
    let edges = edges();
    let p = SegmentConfig::default();
    assert_eq!(
        segments::gpu::segments(&ctx, &edges, &p).unwrap(),
        segments::cpu::segments(&edges, &p).unwrap()
    );
}

#[test]
fn angle_bands_on_the_pool_give_the_one_thread_votes() {
    use birdseye::stages::bands::Threads;
    use birdseye::stages::edge_list;
    // Five workers: twenty bands, the last one short, for 180 and for 7 angles.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(5)
        .build()
        .unwrap();
    let edges = edges();
    let points = edge_list::cpu::edge_points(&edges, None).unwrap();
    let few = HoughConfig {
        theta: std::f32::consts::PI / 7.0,
        ..HoughConfig::default()
    };
    let mut scratch = hough::cpu::HoughScratch::default();
    for params in [HoughConfig::default(), few] {
        let grid = hough::HoughGrid::new(edges.width, edges.height, &params).unwrap();
        let one = hough::cpu::accumulate(&grid, &points);
        let banded = pool.install(|| {
            hough::cpu::accumulate_with(&grid, &points, &mut scratch, Threads::Pool).to_vec()
        });
        assert_eq!(banded, one, "{} angles", grid.numangle);
        let lines = pool.install(|| {
            hough::cpu::hough_lines_with(&edges, &params, &mut scratch, Threads::Pool).unwrap()
        });
        assert_eq!(lines, hough::cpu::hough_lines(&edges, &params).unwrap());
        assert!(!lines.is_empty());
    }
}

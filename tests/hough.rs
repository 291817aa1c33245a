mod common;

use birdseye::frame::Gray8;
use birdseye::stages::hough::{self, HoughParams};
use birdseye::stages::segments::{self, Segment, SegmentParams};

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
    let ours = hough::cpu::hough_lines(&edges(), &HoughParams::default()).unwrap();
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
    let ours = segments::cpu::segments(&edges(), &SegmentParams::default()).unwrap();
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
    let ours: Vec<[f32; 4]> = segments::cpu::segments(&edges(), &SegmentParams::default())
        .unwrap()
        .iter()
        .map(|s| [s.x1, s.y1, s.x2, s.y2])
        .collect();
    assert_eq!(ours.len(), 85);
    assert_eq!(ours, expected);
}

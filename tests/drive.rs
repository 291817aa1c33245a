//! The built-in drive is self-consistent: the rendered paint is where the truth's lane lines
//! are, the departure tracker fed with the true lines reproduces the truth, the IMU-corrected
//! bird's-eye homography maps the true lines onto themselves (the uncorrected one does not),
//! and the vehicle boxes measure the truth's distances.

use std::path::PathBuf;

use birdseye::departure::{DepartureOptions, DepartureTracker, LaneLines, Warning};
use birdseye::frame::Rgba8;
use birdseye::imu::{ImuCorrection, ImuOptions, ImuTimeline};
use birdseye::scene::drive::{Drive, DriveTruth};
use birdseye::scene::pose::{apply_homography, RoadRect};
use birdseye::scene::RoadCamera;
use birdseye::vehicles::{self, VehicleBoxes};
use nalgebra::Vector3;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("birdseye-drive-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn luma(img: &Rgba8, u: f64, v: f64) -> f64 {
    let (x, y) = (u.round() as usize, v.round() as usize);
    let i = 4 * (y * img.width as usize + x);
    (img.data[i] as f64 + img.data[i + 1] as f64 + img.data[i + 2] as f64) / 3.0
}

fn line_x(fit: &[f64; 3], y: f64) -> f64 {
    fit[0] * y * y + fit[1] * y + fit[2]
}

#[test]
fn the_paint_and_the_vehicle_are_where_the_truth_says() {
    let drive = Drive::builtin().unwrap();
    let mut frames = drive.frames();
    let (t0, first) = frames.next().unwrap().unwrap();
    assert_eq!((t0, first.width, first.height), (0.0, 1280, 720));
    drop(frames);
    for k in [0, 45] {
        let img = if k == 0 {
            first.clone()
        } else {
            drive.render_frame(k).unwrap()
        };
        let tr = &drive.truth[k];
        let cam = drive.true_camera(k).unwrap();
        let travelled = drive.spec.speed_mps * tr.t;
        for y in [6.0, 9.0, 14.0, 22.0] {
            let (u, v) = cam.project_road(line_x(&tr.left_line_m, y), y).unwrap();
            assert!(luma(&img, u, v) > 170.0, "frame {k}: left line at {y} m");
            let (u, v) = cam
                .project_road(line_x(&tr.left_line_m, y) + 0.6, y)
                .unwrap();
            assert!(luma(&img, u, v) < 130.0, "frame {k}: asphalt at {y} m");
            // The dashed right line: paint in the middle of a dash, none mid-gap.
            let phase = (y + travelled).rem_euclid(9.0);
            if (0.5..2.5).contains(&phase) || (4.0..8.0).contains(&phase) {
                let (u, v) = cam.project_road(line_x(&tr.right_line_m, y), y).unwrap();
                assert_eq!(
                    luma(&img, u, v) > 170.0,
                    phase < 3.0,
                    "frame {k}: dash at {y} m"
                );
            }
        }
        let b = tr.vehicle.as_ref().unwrap().bbox;
        let i = 4 * ((b[1] + 0.5 * b[3]) as usize * 1280 + (b[0] + 0.5 * b[2]) as usize);
        assert!(
            img.data[i] as f64 > 2.0 * img.data[i + 1] as f64,
            "frame {k}: vehicle"
        );
    }
    assert!(drive.render_frame(drive.frame_count()).is_err());
    // Deterministic.
    assert!(drive.render_frame(0).unwrap() == first);
}

fn intervals(flags: &[bool]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    for (k, &f) in flags.iter().chain([false].iter()).enumerate() {
        match (f, start) {
            (true, None) => start = Some(k),
            (false, Some(s)) => {
                out.push((s, k));
                start = None;
            }
            _ => {}
        }
    }
    out
}

#[test]
fn the_tracker_on_the_true_lines_reproduces_the_truth() {
    let drive = Drive::builtin().unwrap();
    let mut tracker = DepartureTracker::new(DepartureOptions::default()).unwrap();
    let mut warned = Vec::new();
    let mut records = Vec::new();
    let mut curved = 0;
    for tr in &drive.truth {
        let rec = tracker
            .update(
                tr.t,
                LaneLines {
                    left: Some(tr.left_line_m),
                    right: Some(tr.right_line_m),
                },
            )
            .unwrap();
        assert!((rec.lateral_offset_m.unwrap() - tr.lateral_offset_m).abs() < 0.01);
        assert!((rec.left_m.unwrap() - tr.left_m).abs() < 0.01);
        assert!((rec.right_m.unwrap() - tr.right_m).abs() < 0.01);
        assert!((rec.lane_width_m.unwrap() - tr.lane_width_m).abs() < 0.01);
        if let Some(r) = tr.curvature_radius_m.filter(|r| *r < 2000.0) {
            curved += 1;
            let got = rec.curvature_radius_m.unwrap();
            assert!(
                (got - r).abs() < 0.01 * r,
                "frame {}: {got} vs {r}",
                tr.index
            );
        }
        warned.push(rec.warning);
        records.push(Some(rec));
    }
    let score = drive.score(&records);
    assert!(score.pass, "{score:?}");
    assert!(score.max_offset_error_m < 1e-9 && score.warning_errors == 0);
    assert_eq!(score.true_crossings.len(), 1);
    // The score catches an offset 6 cm off, a missing frame and a missed warning.
    let mut off = records.clone();
    if let Some(r) = off[10].as_mut() {
        r.lateral_offset_m = r.lateral_offset_m.map(|x| x + 0.06);
    }
    assert!(!drive.score(&off).pass);
    let mut lost = records.clone();
    lost[3] = None;
    assert!(!drive.score(&lost).pass);
    // A run over part of the drive (`--frames 16`, `--start 20 --every 3`) is scored on the
    // frames it covered: the others are not missing, and a covered frame that failed is.
    let first: Vec<usize> = (0..16).collect();
    let part: Vec<_> = records.iter().take(16).cloned().collect();
    let s = drive.score_frames(&part, &first);
    assert!(
        s.pass && s.frames == 16 && s.true_crossings.is_empty(),
        "{s:?}"
    );
    assert!(!drive.score(&part).pass);
    let sparse: Vec<usize> = (20..drive.frame_count()).step_by(3).collect();
    let mut thinned: Vec<_> = vec![None; drive.frame_count()];
    for &k in &sparse {
        thinned[k] = records[k].clone();
    }
    let s = drive.score_frames(&thinned, &sparse);
    assert!(s.pass && s.frames == sparse.len(), "{s:?}");
    assert_eq!(
        s.true_crossings, score.true_crossings,
        "the crossing lies inside frames 20.."
    );
    thinned[sparse[4]] = None;
    assert!(!drive.score_frames(&thinned, &sparse).pass);
    let mut quiet = records.clone();
    for r in quiet.iter_mut().flatten() {
        r.warning = Warning::None;
    }
    let s = drive.score(&quiet);
    assert!(!s.pass && s.warning_errors > 10, "{s:?}");
    assert!(curved > 20, "only {curved} frames under 2 km");
    let truth: Vec<bool> = drive
        .truth
        .iter()
        .map(|t| t.crossing == Warning::Right)
        .collect();
    let got: Vec<bool> = warned.iter().map(|w| *w == Warning::Right).collect();
    assert!(warned.iter().all(|w| *w != Warning::Left));
    let (ti, gi) = (intervals(&truth), intervals(&got));
    eprintln!("true crossing frames {ti:?}, warning frames {gi:?}");
    assert_eq!(ti.len(), 1, "{ti:?}");
    assert_eq!(gi.len(), 1, "{gi:?}");
    // The crossing starts and ends inside the drive, and the warning follows within 2 frames.
    assert!(ti[0].0 > 0 && ti[0].1 < drive.frame_count(), "{ti:?}");
    assert!(ti[0].0.abs_diff(gi[0].0) <= 2, "{ti:?} {gi:?}");
    assert!(ti[0].1.abs_diff(gi[0].1) <= 2, "{ti:?} {gi:?}");
}

const RECT: RoadRect = RoadRect {
    x0: -6.0,
    x1: 6.0,
    y0: 5.0,
    y1: 41.0,
};
const BEV: (u32, u32) = (480, 1440);

/// Maps the true lines through `cam`'s bird's-eye view of the frame recorded by `truth_cam`
/// and returns the largest lateral error (m) and the lane width at the near and far end.
fn birds_eye_errors(truth_cam: &RoadCamera, cam: &RoadCamera, tr: &DriveTruth) -> (f64, f64, f64) {
    let h = cam.birds_eye_homography(RECT, BEV.0, BEV.1).unwrap();
    let sx = (RECT.x1 - RECT.x0) / BEV.0 as f64;
    let sy = (RECT.y1 - RECT.y0) / BEV.1 as f64;
    let mut worst = 0.0f64;
    let mut widths = Vec::new();
    for y in [6.0, 40.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0] {
        let mut xs = Vec::new();
        for fit in [&tr.left_line_m, &tr.right_line_m] {
            let p = Vector3::new(line_x(fit, y), y, 0.0);
            let (u, v) = truth_cam.project_ideal(p).unwrap();
            let (i, j) = apply_homography(&h, u, v).unwrap();
            let (x_m, y_m) = (RECT.x0 + (i + 0.5) * sx, RECT.y1 - (j + 0.5) * sy);
            worst = worst.max((x_m - line_x(fit, y_m)).abs());
            xs.push(x_m);
        }
        widths.push(xs[1] - xs[0]);
    }
    (worst, widths[0], widths[1])
}

#[test]
fn the_imu_corrected_birds_eye_view_maps_the_true_lines_onto_themselves() {
    let drive = Drive::builtin().unwrap();
    let dir = temp("imu");
    let path = dir.join("imu.csv");
    drive.write_imu_csv(&path).unwrap();
    // The mount is at rest at t = 0, so the first sample is the calibrated attitude.
    let mut tl = ImuTimeline::open(&path, ImuOptions::default()).unwrap();
    let correction = ImuCorrection::new(drive.camera);
    let (mut worst_corrected, mut worst_plain, mut splay_plain) = (0.0f64, 0.0f64, 0.0f64);
    for (k, tr) in drive.truth.iter().enumerate() {
        let at = tl.attitude_at(tr.t).unwrap();
        assert!(
            !at.held && at.warnings.is_empty(),
            "frame {k}: {:?}",
            at.warnings
        );
        let view = correction.view(&at.delta, RECT, BEV.0, BEV.1).unwrap();
        let truth_cam = drive.true_camera(k).unwrap();
        let (e, near, far) = birds_eye_errors(&truth_cam, &view.camera, tr);
        worst_corrected = worst_corrected.max(e);
        // Parallel: the same lane width near and far.
        assert!(
            (near - far).abs() < 0.01,
            "frame {k}: width {near} vs {far}"
        );
        assert!(
            (near - tr.lane_width_m).abs() < 0.01,
            "frame {k}: width {near}"
        );
        let h = truth_cam.birds_eye_homography(RECT, BEV.0, BEV.1).unwrap();
        assert!((view.homography / h[(2, 2)] - h / h[(2, 2)]).abs().max() < 1e-3 * h.abs().max());
        let (e, near, far) = birds_eye_errors(&truth_cam, &drive.camera, tr);
        worst_plain = worst_plain.max(e);
        splay_plain = splay_plain.max((near - far).abs());
    }
    eprintln!(
        "true lines in the bird's-eye view: worst lateral error IMU {worst_corrected:.5} m, \
         uncorrected {worst_plain:.3} m (lane width change near to far {splay_plain:.3} m)"
    );
    assert!(worst_corrected < 0.01, "corrected: {worst_corrected} m");
    assert!(worst_plain > 0.2, "uncorrected: {worst_plain} m");
    assert!(
        splay_plain > 0.2,
        "uncorrected lane width change {splay_plain} m"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_vehicle_boxes_measure_the_truths_distance() {
    let drive = Drive::builtin().unwrap();
    let dir = temp("vehicles");
    let path = dir.join("boxes.jsonl");
    drive.write_vehicles_jsonl(&path).unwrap();
    let boxes = VehicleBoxes::load(&path).unwrap();
    boxes.check_frames(drive.frame_count() as u64).unwrap();
    assert!(boxes.check_frames(10).is_err());
    let (mut worst, mut worst_plain) = (0.0f64, 0.0f64);
    for (k, tr) in drive.truth.iter().enumerate() {
        let v = tr.vehicle.as_ref().unwrap();
        let read = boxes.boxes(k as u64);
        assert_eq!(read.len(), 1);
        assert!(read[0]
            .iter()
            .zip(v.bbox)
            .all(|(a, b)| (a - b).abs() < 1e-9));
        let cam = drive.true_camera(k).unwrap();
        let rec = &vehicles::measure(&cam, boxes.boxes(k as u64), (1280, 720), 0.0)[0];
        let d = rec.distance_m.unwrap();
        worst = worst.max((d - v.range_m).abs() / v.range_m);
        let plain = &vehicles::measure(&drive.camera, boxes.boxes(k as u64), (1280, 720), 0.0)[0];
        worst_plain = worst_plain.max((plain.distance_m.unwrap() - v.range_m).abs() / v.range_m);
    }
    eprintln!("vehicle distance, relative error: IMU {worst:.5}, uncorrected {worst_plain:.5}");
    assert!(worst < 0.02, "relative error {worst}");
    assert!(
        worst_plain > 2.0 * worst,
        "uncorrected {worst_plain} vs {worst}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn video_out_encodes_frames_that_decode_and_names_a_missing_ffmpeg() {
    use birdseye::pipeline::drive_video::VideoWriter;
    use birdseye::source::FrameSource;
    let dir = temp("video");
    let path = dir.join("out.mp4");
    // An odd width: padded to even for yuv420p.
    let (w, h) = (65u32, 48u32);
    let mut writer = VideoWriter::create(&path, w, h, 25.0).unwrap();
    for k in 0..5u8 {
        let mut data = vec![0u8; (4 * w * h) as usize];
        for px in data.chunks_exact_mut(4) {
            px.copy_from_slice(&[200, 40 * k, 30, 255]);
        }
        writer.write(&Rgba8::from_vec(w, h, data).unwrap()).unwrap();
    }
    let wrong = Rgba8::from_vec(4, 4, vec![0; 64]).unwrap();
    assert!(writer.write(&wrong).is_err());
    assert_eq!(writer.finish().unwrap(), 5);
    let frames: Vec<_> = FrameSource::open(std::slice::from_ref(&path))
        .unwrap()
        .map(|f| f.unwrap_or_else(|f| panic!("{}", f.error)).image)
        .collect();
    assert_eq!(frames.len(), 5);
    for (k, f) in frames.iter().enumerate() {
        assert_eq!((f.width, f.height), (66, 48));
        let i = 4 * (24 * 66 + 30);
        let (r, g) = (f.data[i] as i32, f.data[i + 1] as i32);
        assert!(
            (r - 200).abs() < 12 && (g - 40 * k as i32).abs() < 12,
            "{k}: {r} {g}"
        );
    }
    let err = VideoWriter::with_program("/nonexistent/ffmpeg", &path, w, h, 25.0).unwrap_err();
    assert!(matches!(err, birdseye::Error::Program { .. }), "{err}");
    assert!(err.to_string().contains("installed"), "{err}");
    // ffmpeg starts but cannot write: its exit and its words come back.
    let bad = dir.join("no/such/dir/out.mp4");
    let mut writer = VideoWriter::create(&bad, w, h, 25.0).unwrap();
    let frame = Rgba8::from_vec(w, h, vec![0; (4 * w * h) as usize]).unwrap();
    let failed = (0..50).try_for_each(|_| writer.write(&frame)).err();
    let err = match failed {
        Some(e) => e,
        None => writer.finish().unwrap_err(),
    };
    assert!(err.to_string().contains("ffmpeg"), "{err}");
    assert!(VideoWriter::create(&path, w, h, 0.0).is_err());
    std::fs::remove_dir_all(&dir).ok();
}

/// The whole job on the built-in drive (CPU twins, frames across cores, IMU on): every bound of
/// the issue against the truth. Then the same drive with the IMU ignored must miss them (what
/// the correction buys), and a prefix on one thread gives the same result lines byte for byte.
#[test]
fn the_builtin_drive_meets_every_bound_with_the_imu_and_not_without() {
    use birdseye::pipeline::drive::{run_drive, DriveOptions};
    use birdseye::pipeline::Backend;
    use std::sync::atomic::AtomicBool;
    let dir = temp("bounds");
    let stop = AtomicBool::new(false);
    let run = |name: &str, options: DriveOptions| {
        let results = dir.join(format!("{name}.jsonl"));
        let options = DriveOptions {
            results: Some(results.clone()),
            edges: false,
            ..options
        };
        let summary = run_drive(&options, &Backend::Cpu, &stop, &mut |_| {}).unwrap();
        (summary, std::fs::read_to_string(&results).unwrap())
    };
    let (with_imu, lines) = run("imu", DriveOptions::default());
    let score = with_imu.builtin_score.clone().unwrap();
    eprintln!("IMU on: {score:?}");
    assert_eq!(score.frames_measured, 75);
    assert!(score.max_offset_error_m <= 0.05, "{score:?}");
    assert!(score.max_departure_error_m <= 0.05, "{score:?}");
    assert!(
        score.frames_curved > 40 && score.max_curvature_error <= 0.10,
        "{score:?}"
    );
    assert_eq!(score.true_crossings.len(), 1);
    assert_eq!(score.warnings.len(), 1, "{score:?}");
    assert_eq!(score.warning_errors, 0, "{score:?}");
    assert!(score.pass);
    assert_eq!(with_imu.frames_with_both_lines, 75);

    let (without, _) = run(
        "no_imu",
        DriveOptions {
            ignore_imu: true,
            ..DriveOptions::default()
        },
    );
    let plain = without.builtin_score.unwrap();
    eprintln!("IMU ignored: {plain:?}");
    assert!(!plain.pass, "{plain:?}");
    assert!(plain.max_offset_error_m > 2.0 * score.max_offset_error_m);

    let (_, one_thread) = run(
        "one_thread",
        DriveOptions {
            threads: 1,
            frames: Some(12),
            ..DriveOptions::default()
        },
    );
    let first: Vec<&str> = lines.lines().take(12).collect();
    assert_eq!(one_thread.lines().collect::<Vec<_>>(), first);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_run_over_part_of_the_builtin_drive_is_scored_on_the_frames_it_ran() {
    use birdseye::pipeline::drive::{run_drive, DriveOptions};
    use birdseye::pipeline::Backend;
    use std::sync::atomic::AtomicBool;
    let dir = temp("part");
    let options = DriveOptions {
        results: Some(dir.join("part.jsonl")),
        edges: false,
        start: 2,
        frames: Some(8),
        ..DriveOptions::default()
    };
    let summary = run_drive(
        &options,
        &Backend::Cpu,
        &AtomicBool::new(false),
        &mut |_| {},
    )
    .unwrap();
    let score = summary.builtin_score.unwrap();
    assert_eq!(
        (score.frames, score.frames_in_drive, score.frames_measured),
        (8, 75, 8),
        "{score:?}"
    );
    assert!(score.true_crossings.is_empty() && score.pass, "{score:?}");
}

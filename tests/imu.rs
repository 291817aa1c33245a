//! The IMU reader and timeline: what the synthetic writer writes reads back to the poses it
//! rendered, both CSV layouts agree, a rotated IMU is undone by the IMU-to-camera rotation,
//! and every policy case (outside the span, gaps, out of order) holds with a warning or fails
//! in strict mode.

mod common;

use std::path::{Path, PathBuf};

use birdseye::camera::{Distortion, Lens};
use birdseye::imu::{
    self, attitude_to_euler, attitude_to_file_quaternion, euler_attitude, ImuCorrection,
    ImuCsvReader, ImuFormat, ImuOptions, ImuReference, ImuTimeline,
};
use birdseye::scene::synth::{self, Oscillation, RenderConfig, Scene, SequenceConfig, Truth};
use birdseye::scene::{Pose, RoadCamera};
use birdseye::Error;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("birdseye-imu-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn timeline(text: &str, options: ImuOptions) -> birdseye::Result<ImuTimeline<&[u8]>> {
    ImuTimeline::new(
        ImuCsvReader::new(text.as_bytes(), Path::new("imu.csv"))?,
        options,
    )
}

fn camera() -> RoadCamera {
    let lens = Lens::new(
        [[400.0, 0.0, 159.5], [0.0, 400.0, 89.5], [0.0, 0.0, 1.0]],
        Distortion {
            k1: -0.2,
            ..Default::default()
        },
    )
    .unwrap();
    RoadCamera::new(lens, Pose::from_degrees(0.7, 5.0, -1.2, 1.35)).unwrap()
}

#[test]
fn the_synthetic_writer_reads_back_to_the_rendered_poses() {
    let dir = temp("roundtrip");
    let cam = camera();
    let seq = SequenceConfig {
        frames: 6,
        fps: 25.0,
        oscillation: Oscillation::default(),
        imu_hz: Some(100.0),
    };
    let params = RenderConfig {
        supersample: 1,
        ..RenderConfig::new(64, 36)
    };
    synth::write_sequence(&dir, &cam, &Scene::highway(), &params, &seq).unwrap();
    // The camera was calibrated at its rest pose, which the IMU reads as these angles.
    let [r, t, p] = cam.pose.degrees();
    let options = ImuOptions {
        reference: ImuReference::Attitude(euler_attitude(r, t, p)),
        ..Default::default()
    };
    let mut tl = ImuTimeline::open(&dir.join("imu.csv"), options).unwrap();
    assert_eq!(tl.format(), ImuFormat::Euler);
    let correction = ImuCorrection::new(cam);
    for k in 0..seq.frames {
        let truth: Truth =
            birdseye::json::read_json(&dir.join(format!("truth_{k:04}.json"))).unwrap();
        let time = truth.t.unwrap();
        let at = tl.attitude_at(time).unwrap();
        assert!(!at.held && at.warnings.is_empty(), "{:?}", at.warnings);
        let frame_cam = correction.camera(&at.delta).unwrap();
        let got = frame_cam.pose.degrees();
        let want = RoadCamera::from_camera_file(&truth.camera)
            .unwrap()
            .pose
            .degrees();
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "frame {k}: {got:?} vs {want:?}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A 100 Hz log of the oscillation about `base`, in both layouts, with an IMU whose axes are
/// turned by `c` relative to the camera (`M_imu = C⁻¹ M_cam`).
fn logs(base: &Pose, c: [f64; 3]) -> (String, String) {
    let osc = Oscillation::default();
    let cq = euler_attitude(c[0], c[1], c[2]);
    let mut euler = String::from("t,roll,pitch,yaw\n");
    let mut quat = String::from("qx,t,qw,qy,qz,temperature\n");
    for k in 0..=40 {
        let t = k as f64 / 100.0;
        let [r, p, y] = osc.pose_at(base, t).degrees();
        let m_imu = cq.inverse() * euler_attitude(r, p, y);
        let [er, ep, ey] = attitude_to_euler(&m_imu);
        euler.push_str(&format!("{t},{er:.12},{ep:.12},{ey:.12}\n"));
        let [w, x, yq, z] = attitude_to_file_quaternion(&m_imu);
        quat.push_str(&format!("{x:.15},{t},{w:.15},{yq:.15},{z:.15},21.5\n"));
    }
    (euler, quat)
}

#[test]
fn both_layouts_and_a_rotated_imu_give_the_camera_pose() {
    let cam = camera();
    let c = [3.0, -20.0, 90.0];
    let (euler, quat) = logs(&cam.pose, c);
    let osc = Oscillation::default();
    let [r, t, p] = cam.pose.degrees();
    let cq = euler_attitude(c[0], c[1], c[2]);
    let options = ImuOptions {
        reference: ImuReference::Attitude(cq.inverse() * euler_attitude(r, t, p)),
        imu_to_camera_deg: c,
        ..Default::default()
    };
    let mut a = timeline(&euler, options).unwrap();
    let mut b = timeline(&quat, options).unwrap();
    assert_eq!(b.format(), ImuFormat::Quaternion);
    let correction = ImuCorrection::new(cam);
    for k in 0..10 {
        let time = k as f64 * 0.037;
        let want = osc.pose_at(&cam.pose, time).degrees();
        for tl in [&mut a, &mut b] {
            let at = tl.attitude_at(time).unwrap();
            let got = correction.camera(&at.delta).unwrap().pose.degrees();
            // Slerp between 100 Hz samples of a 1.3 Hz oscillation: under 1e-3 degrees.
            for (g, w) in got.iter().zip(want) {
                assert!((g - w).abs() < 1e-3, "t = {time}: {got:?} vs {want:?}");
            }
        }
    }
    // Without the IMU-to-camera rotation the same log gives a wrong pose.
    let mut wrong = timeline(
        &euler,
        ImuOptions {
            imu_to_camera_deg: [0.0; 3],
            ..options
        },
    )
    .unwrap();
    let at = wrong.attitude_at(0.2).unwrap();
    let got = correction.camera(&at.delta).unwrap().pose.degrees();
    let want = osc.pose_at(&cam.pose, 0.2).degrees();
    assert!(
        (got[0] - want[0]).abs() + (got[1] - want[1]).abs() > 0.3,
        "{got:?}"
    );
}

#[test]
fn yaw_is_ignored_unless_asked_for() {
    let cam = camera();
    let log = "t,roll,pitch,yaw\n0,0,0,0\n1,0,0,10\n";
    let options = ImuOptions {
        max_gap_s: 2.0,
        ..Default::default()
    };
    let mut tl = timeline(log, options).unwrap();
    let at = tl.attitude_at(0.5).unwrap();
    assert!(!at.held);
    let mut corr = ImuCorrection::new(cam);
    let pan0 = cam.pose.degrees()[2];
    // Yaw turns the IMU (here aligned with the camera) about its own y axis, which the 5 degree
    // tilt leans forward: mostly pan, a little roll, no tilt to first order.
    let kept = corr.camera(&at.delta).unwrap().pose.degrees();
    assert!(
        (kept[2] - pan0).abs() < 1e-9 && (kept[1] - 5.0).abs() < 0.05,
        "{kept:?}"
    );
    corr.apply_yaw = true;
    let turned = corr.camera(&at.delta).unwrap().pose.degrees();
    assert!((turned[2] - (pan0 + 5.0)).abs() < 0.1, "{turned:?}");
}

fn err(text: &str) -> String {
    match timeline(text, ImuOptions::default()) {
        Ok(_) => panic!("{text:?} was accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn malformed_files_name_the_file_line_and_column() {
    let e = err("t,roll,pitch,yaw\n0,0,0,0\n0.01,0,abc,0\n");
    // Opening reads the first two samples, so the bad second one fails at once.
    assert!(
        e.contains("imu.csv, line 3") && e.contains("`pitch`"),
        "{e}"
    );
    let e = err("t,roll,pitch\n0,0,0\n");
    assert!(e.contains("line 1") && e.contains("names neither"), "{e}");
    let e = err("t,roll,pitch,yaw\n0,0,0\n");
    assert!(e.contains("line 2") && e.contains("3 fields"), "{e}");
    let e = err("t,qw,qx,qy,qz\n0,0.5,0,0,0\n");
    assert!(e.contains("line 2") && e.contains("norm"), "{e}");
    let e = err("t,roll,pitch,yaw\n0,NaN,0,0\n");
    assert!(e.contains("`roll`") && e.contains("not finite"), "{e}");
    let e = err("t,roll,pitch,yaw\n");
    assert!(e.contains("no samples"), "{e}");
    let e = err("");
    assert!(e.contains("empty"), "{e}");
    let e = err("t,t,roll,pitch,yaw\n");
    assert!(e.contains("twice"), "{e}");
    let long = format!("t,roll,pitch,yaw\n0,0,0,{}\n", "1".repeat(5000));
    assert!(err(&long).contains("longer than"), "{}", err(&long));
    let missing = ImuTimeline::open(Path::new("/nonexistent/imu.csv"), ImuOptions::default());
    assert!(matches!(missing, Err(Error::Io { .. })));
}

const LOG: &str = "t,roll,pitch,yaw\n1.0,0,1,0\n1.1,0,2,0\n1.2,0,3,0\n2.0,0,4,0\n2.1,0,5,0\n";

fn pitch(at: &imu::FrameAttitude) -> f64 {
    attitude_to_euler(&at.attitude)[1]
}

#[test]
fn frames_outside_the_span_in_gaps_or_out_of_order_hold_the_attitude_with_a_warning() {
    let mut tl = timeline(LOG, ImuOptions::default()).unwrap();
    let before = tl.attitude_at(0.5).unwrap();
    assert!(before.held && (pitch(&before) - 1.0).abs() < 1e-9);
    assert!(before.warnings[0].contains("before the IMU's first sample"));
    let inside = tl.attitude_at(1.15).unwrap();
    assert!(!inside.held && (pitch(&inside) - 2.5).abs() < 1e-9);
    // 1.2 .. 2.0 is a 0.8 s gap, longer than the default 0.2 s.
    let gap = tl.attitude_at(1.5).unwrap();
    assert!(gap.held && (pitch(&gap) - 3.0).abs() < 1e-9);
    assert!(gap.warnings[0].contains("gap"), "{:?}", gap.warnings);
    let late = tl.attitude_at(1.4).unwrap();
    assert!(late.held && late.warnings[0].contains("out of order"));
    assert!((pitch(&late) - 3.0).abs() < 1e-9);
    let after = tl.attitude_at(2.5).unwrap();
    assert!(after.held && (pitch(&after) - 5.0).abs() < 1e-9);
    assert!(after.warnings[0].contains("after the IMU's last sample"));
    // A sample exactly at the last time is inside the span.
    let mut tl = timeline(LOG, ImuOptions::default()).unwrap();
    let end = tl.attitude_at(2.1).unwrap();
    assert!(!end.held && (pitch(&end) - 5.0).abs() < 1e-9);
    // A longer max gap interpolates across it.
    let mut tl = timeline(
        LOG,
        ImuOptions {
            max_gap_s: 1.0,
            ..Default::default()
        },
    )
    .unwrap();
    assert!((pitch(&tl.attitude_at(1.6).unwrap()) - 3.5).abs() < 1e-9);
}

#[test]
fn strict_mode_fails_on_each_policy_case() {
    let strict = ImuOptions {
        strict: true,
        ..Default::default()
    };
    for (times, what) in [
        (&[0.5][..], "before the IMU's first sample"),
        (&[1.5][..], "gap"),
        (&[2.5][..], "after the IMU's last sample"),
        (&[1.1, 1.05][..], "out of order"),
    ] {
        let mut tl = timeline(LOG, strict).unwrap();
        let mut result = Ok(());
        for &t in times {
            result = tl.attitude_at(t).map(|_| ());
        }
        let e = result.unwrap_err().to_string();
        assert!(e.contains(what), "{times:?}: {e}");
    }
    let e = match timeline("t,roll,pitch,yaw\n0,0,0,0\n0.1,0,0,0\n0.1,0,0,0\n", strict) {
        Ok(mut tl) => tl.attitude_at(0.2).unwrap_err().to_string(),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("line 4") && e.contains("not after"), "{e}");
}

#[test]
fn imu_samples_out_of_order_are_dropped_with_a_warning() {
    let log = "t,roll,pitch,yaw\n0,0,0,0\n0.1,0,1,0\n0.05,0,9,0\n0.1,0,9,0\n0.2,0,2,0\n";
    let mut tl = timeline(log, ImuOptions::default()).unwrap();
    let at = tl.attitude_at(0.15).unwrap();
    assert!((pitch(&at) - 1.5).abs() < 1e-9, "{}", pitch(&at));
    assert_eq!(at.warnings.len(), 2, "{:?}", at.warnings);
    assert!(at.warnings[0].contains("line 4") && at.warnings[1].contains("line 5"));
    assert!(tl.attitude_at(0.2).unwrap().warnings.is_empty());
}

#[test]
fn video_timestamps_come_from_ffprobe() {
    let video = common::data_dir().join("udacity_lane_lines_p1/solidWhiteRight.mp4");
    let times = imu::timestamps::from_video(&video).unwrap();
    assert_eq!(times.len(), 221);
    assert_eq!(times[0], 0.0);
    for w in times.windows(2) {
        assert!((w[1] - w[0] - 0.04).abs() < 1e-6, "{w:?}");
    }
    let e = imu::timestamps::from_video(Path::new("/nonexistent.mp4")).unwrap_err();
    assert!(matches!(e, Error::Io { .. }), "{e}");
    let dir = temp("ts");
    let bad = dir.join("not_a_video.mp4");
    std::fs::write(&bad, b"garbage").unwrap();
    let e = imu::timestamps::from_video(&bad).unwrap_err().to_string();
    assert!(e.contains("not_a_video.mp4"), "{e}");
    let file = dir.join("times.txt");
    std::fs::write(&file, "0\n0.04\n\n0.08\n").unwrap();
    assert_eq!(
        imu::timestamps::read_file(&file).unwrap(),
        vec![0.0, 0.04, 0.08]
    );
    std::fs::write(&file, "0\n0.04x\n").unwrap();
    let e = imu::timestamps::read_file(&file).unwrap_err().to_string();
    assert!(e.contains("times.txt, line 2"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

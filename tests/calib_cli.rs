//! The calibrate and homography commands end to end, and their answers to bad input: a clear
//! error naming the image or field, never a panic.

mod common;

use std::path::PathBuf;
use std::process::{Command, Output};

use birdseye::Gray8;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_birdseye"))
}

fn cal(n: u32) -> String {
    common::data_dir()
        .join(format!(
            "udacity_advanced_lane_lines/camera_cal/calibration{n}.jpg"
        ))
        .display()
        .to_string()
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("birdseye_calib_cli_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn run(args: &[&str]) -> (Output, String, String) {
    let out = bin().args(args).output().unwrap();
    let so = String::from_utf8_lossy(&out.stdout).into_owned();
    let se = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!se.contains("panicked"), "panic: {se}");
    (out, so, se)
}

#[test]
fn chessboard_writes_camera_files_and_reports_rejections() {
    let json = tmp("cam.json");
    let yml = tmp("cam.yml");
    let ov = tmp("overlays");
    let road =
        common::data_dir().join("udacity_advanced_lane_lines/test_images/straight_lines1.jpg");
    let imgs = [
        cal(2),
        cal(3),
        cal(4),
        cal(6),
        cal(7),
        cal(8),
        road.display().to_string(),
    ];
    let mut args = vec![
        "calibrate",
        "chessboard",
        "--pattern",
        "9x6",
        "--square",
        "0.025",
    ];
    args.extend(imgs.iter().map(|s| s.as_str()));
    args.extend([
        "-o",
        json.to_str().unwrap(),
        "--yaml",
        yml.to_str().unwrap(),
        "--overlays",
        ov.to_str().unwrap(),
    ]);
    let (out, so, se) = run(&args);
    assert!(out.status.success(), "{so}\n{se}");
    assert!(so.contains("used 5 of 7 images"), "{so}");
    assert!(
        so.contains("rejected calibration4.jpg") && so.contains("not visible"),
        "{so}"
    );
    assert!(
        so.contains("rejected straight_lines1.jpg: no chessboard found"),
        "{so}"
    );
    assert!(
        so.contains("calibration7.jpg (1281x721) used as 1280x720"),
        "{so}"
    );
    let (lens, size) = birdseye::calib::files::load_camera(&json).unwrap();
    assert_eq!(size, Some([1280, 720]));
    let (ly, _) = birdseye::calib::files::load_camera(&yml).unwrap();
    assert!((lens.fx() - ly.fx()).abs() < 1e-9);
    assert!(ov.join("calibration2_corners.png").is_file());
}

#[test]
fn fewer_than_three_usable_views_is_an_error() {
    let out_path = tmp("few.json");
    let (out, _, se) = run(&[
        "calibrate",
        "chessboard",
        "--pattern",
        "9x6",
        &cal(1),
        &cal(4),
        &cal(2),
        "-o",
        out_path.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(se.contains("only 1 usable view"), "{se}");
    assert!(!out_path.exists());
}

#[test]
fn mixed_image_sizes_name_the_image() {
    let full = Gray8::load(std::path::Path::new(&cal(2))).unwrap();
    let w = 640;
    let small: Vec<u8> = (0..480).flat_map(|y| full.row(y)[..w].to_vec()).collect();
    let odd = tmp("small_640x480.png");
    Gray8::from_vec(640, 480, small)
        .unwrap()
        .save(&odd)
        .unwrap();
    let (out, _, se) = run(&[
        "calibrate",
        "chessboard",
        "--pattern",
        "9x6",
        &cal(2),
        &cal(3),
        &cal(6),
        odd.to_str().unwrap(),
        "-o",
        tmp("mixed.json").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(
        se.contains("small_640x480.png") && se.contains("640x480") && se.contains("1280x720"),
        "{se}"
    );
}

#[test]
fn stereo_lists_of_different_lengths() {
    let (out, _, se) = run(&[
        "calibrate",
        "stereo",
        "--pattern",
        "9x6",
        "--left",
        &cal(2),
        &cal(3),
        "--right",
        &cal(6),
        "-o",
        tmp("st.json").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(se.contains("2 left image(s) but 1 right image(s)"), "{se}");
}

#[test]
fn stereo_with_a_malformed_camera_file_names_the_field() {
    let bad = tmp("bad_left.json");
    std::fs::write(
        &bad,
        r#"{"camera_matrix": [[1000, 0, 640], [0, 1000, 360], [0, 0, 1]], "dist_coeffs": ["x"]}"#,
    )
    .unwrap();
    let good = tmp("good_right.json");
    std::fs::write(&good, r#"{"camera_matrix": [[1000, 0, 640], [0, 1000, 360], [0, 0, 1]], "dist_coeffs": [0, 0, 0, 0, 0]}"#).unwrap();
    let (out, _, se) = run(&[
        "calibrate",
        "stereo",
        "--pattern",
        "9x6",
        "--left",
        &cal(2),
        &cal(3),
        &cal(6),
        "--right",
        &cal(2),
        &cal(3),
        &cal(6),
        "--left-camera",
        bad.to_str().unwrap(),
        "--right-camera",
        good.to_str().unwrap(),
        "-o",
        tmp("st2.json").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(
        se.contains("bad_left.json") && se.contains("dist_coeffs"),
        "{se}"
    );
}

#[test]
fn homography_from_points_and_degenerate_points() {
    let h = tmp("H.json");
    let (out, so, se) = run(&[
        "homography",
        "--src",
        "0,0",
        "100,0",
        "100,100",
        "0,100",
        "--dst",
        "10,10",
        "210,20",
        "200,220",
        "5,200",
        "-o",
        h.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{so}{se}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&h).unwrap()).unwrap();
    let hm: Vec<Vec<f64>> = serde_json::from_value(v["H"].clone()).unwrap();
    let p = birdseye::calib::homography::apply(
        &[
            [hm[0][0], hm[0][1], hm[0][2]],
            [hm[1][0], hm[1][1], hm[1][2]],
            [hm[2][0], hm[2][1], hm[2][2]],
        ],
        [100.0, 100.0],
    )
    .unwrap();
    assert!((p[0] - 200.0).abs() < 1e-6 && (p[1] - 220.0).abs() < 1e-6);

    let (out, _, se) = run(&[
        "homography",
        "--src",
        "0,0",
        "1,1",
        "2,2",
        "3,3",
        "--dst",
        "0,0",
        "1,0",
        "1,1",
        "0,1",
        "-o",
        tmp("H2.json").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(se.contains("collinear"), "{se}");
    let (out, _, se) = run(&[
        "homography",
        "--src",
        "0,0",
        "0,0",
        "1,1",
        "1,1",
        "--dst",
        "0,0",
        "1,0",
        "1,1",
        "0,1",
        "-o",
        tmp("H3.json").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(se.contains("distinct"), "{se}");
    let (out, _, se) = run(&[
        "homography",
        "--src",
        "0,0",
        "1,0",
        "1,1",
        "0,1",
        "--dst",
        "0,0",
        "1,0",
        "1,1",
        "-o",
        tmp("H4.json").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(
        se.contains("4 source points but 3 destination points"),
        "{se}"
    );
}

#[test]
fn homography_from_two_photos_names_the_photo_without_a_board() {
    let road =
        common::data_dir().join("udacity_advanced_lane_lines/test_images/straight_lines1.jpg");
    let (out, _, se) = run(&[
        "homography",
        "--src-image",
        &cal(2),
        "--dst-image",
        road.to_str().unwrap(),
        "--pattern",
        "9x6",
        "-o",
        tmp("H5.json").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(se.contains("straight_lines1.jpg"), "{se}");
}

#[path = "calib_ref/synth.rs"]
mod synth;

#[test]
fn stereo_end_to_end_on_rendered_pairs() {
    use birdseye::calib::model::{rodrigues, Pose};
    use birdseye::calib::Pattern;
    use birdseye::camera::{CameraFile, Distortion, Lens};
    use nalgebra::Vector3;

    let size = [640u32, 480u32];
    let pattern = Pattern::new(9, 6).unwrap();
    let square = 0.03;
    let ll = Lens::new(
        [[560.0, 0.0, 322.0], [0.0, 559.0, 238.0], [0.0, 0.0, 1.0]],
        Distortion {
            k1: -0.15,
            k2: 0.02,
            ..Default::default()
        },
    )
    .unwrap();
    let rl = Lens::new(
        [[550.0, 0.0, 318.0], [0.0, 551.0, 243.0], [0.0, 0.0, 1.0]],
        Distortion {
            k1: -0.12,
            k2: 0.01,
            ..Default::default()
        },
    )
    .unwrap();
    let r = rodrigues(&[0.01, -0.03, 0.005]);
    let t = Vector3::new(-0.1, 0.002, 0.001);
    let (mut left, mut right) = (Vec::new(), Vec::new());
    for (i, rv) in [
        [0.3, 0.1, 0.0],
        [-0.3, 0.2, 0.1],
        [0.1, -0.35, -0.1],
        [-0.2, -0.2, 0.2],
        [0.35, 0.3, -0.2],
    ]
    .iter()
    .enumerate()
    {
        let rb = rodrigues(rv);
        let c = rb * Vector3::new(4.0 * square, 2.5 * square, 0.0);
        let tb = Vector3::new(-0.05, 0.0, 0.75) - c;
        let pl = Pose {
            rvec: *rv,
            t: [tb.x, tb.y, tb.z],
        };
        let pr = Pose::from_rt(&(r * pl.rotation()), &(r * tb + t));
        let (lp, rp) = (tmp(&format!("left{i}.png")), tmp(&format!("right{i}.png")));
        synth::render_board(&ll, &pl, pattern, square, size, 3 + i as u64)
            .save(&lp)
            .unwrap();
        synth::render_board(&rl, &pr, pattern, square, size, 30 + i as u64)
            .save(&rp)
            .unwrap();
        left.push(lp.display().to_string());
        right.push(rp.display().to_string());
    }
    let (lc, rc) = (tmp("left_cam.json"), tmp("right_cam.yml"));
    CameraFile::from_lens(&ll, Some(size)).save(&lc).unwrap();
    birdseye::calib::files::write_camera_yaml(&rc, &rl, Some(size), None).unwrap();
    let (out_json, out_yml) = (tmp("stereo.json"), tmp("stereo.yml"));
    let mut args = vec![
        "calibrate",
        "stereo",
        "--pattern",
        "9x6",
        "--square",
        "0.03",
        "--alpha",
        "0",
        "--left",
    ];
    args.extend(left.iter().map(|s| s.as_str()));
    args.push("--right");
    args.extend(right.iter().map(|s| s.as_str()));
    args.extend([
        "--left-camera",
        lc.to_str().unwrap(),
        "--right-camera",
        rc.to_str().unwrap(),
    ]);
    args.extend([
        "-o",
        out_json.to_str().unwrap(),
        "--yaml",
        out_yml.to_str().unwrap(),
    ]);
    let (out, so, se) = run(&args);
    assert!(out.status.success(), "{so}\n{se}");
    assert!(so.contains("used 5 of 5 pairs"), "{so}");
    let f = birdseye::calib::files::StereoFile::load(&out_json).unwrap();
    let t_err = ((f.T[0] - t.x).powi(2) + (f.T[1] - t.y).powi(2) + (f.T[2] - t.z).powi(2)).sqrt()
        / t.norm();
    assert!(t_err < 0.005, "T {:?}", f.T);
    let rf = nalgebra::Matrix3::from_fn(|i, j| f.R[i][j]);
    let ang = (((rf * r.transpose()).trace() - 1.0) / 2.0)
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    assert!(ang < 0.05, "R off by {ang} deg");
    // alpha 0: valid pixels only, so the valid region is (nearly) the whole image.
    assert!(f.roi1[2] >= 638 && f.roi1[3] >= 478, "{:?}", f.roi1);
    let (l2, r2, r_yaml, t_yaml) = birdseye::calib::files::read_stereo_yaml(&out_yml).unwrap();
    assert_eq!(l2.k, ll.k);
    assert!((r2.fx() - rl.fx()).abs() < 1e-9);
    assert!((r_yaml[0][1] - f.R[0][1]).abs() < 1e-12 && (t_yaml[0] - f.T[0]).abs() < 1e-12);
}

#[test]
fn stereo_camera_file_of_another_size_names_the_field() {
    let cam = tmp("cam_800x600.json");
    std::fs::write(&cam, r#"{"camera_matrix": [[1000, 0, 400], [0, 1000, 300], [0, 0, 1]], "dist_coeffs": [0, 0, 0, 0, 0], "image_size": [800, 600]}"#).unwrap();
    let (out, _, se) = run(&[
        "calibrate",
        "stereo",
        "--pattern",
        "9x6",
        "--left",
        &cal(2),
        &cal(3),
        &cal(6),
        "--right",
        &cal(2),
        &cal(3),
        &cal(6),
        "--left-camera",
        cam.to_str().unwrap(),
        "--right-camera",
        cam.to_str().unwrap(),
        "-o",
        tmp("st3.json").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(
        se.contains("cam_800x600.json") && se.contains("image_size") && se.contains("1280x720"),
        "{se}"
    );
}

//! `calibrate vanishing`, `measure` and `synth`: calibration
//! from the scene, metric measurements on the road, and synthetic scenes with ground truth.

use std::path::PathBuf;

use birdseye::camera::{CameraFile, Distortion, Lens};
use birdseye::frame::Gray8;
use birdseye::scene::auto::{self, AutoParams};
use birdseye::scene::measure;
use birdseye::scene::synth::{self, Oscillation, RenderParams, Scene};
use birdseye::scene::vp_calibration::{self, Calibration, Estimator, LineSet};
use birdseye::scene::{Pose, RoadCamera};
use birdseye::{Error, Result};

use super::common::{parse_point, parse_quad};

#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["lines", "auto"])))]
pub struct VanishingArgs {
    /// Hand-marked lines: {"image_size":[w,h], "road":[[x1,y1,x2,y2],...], "vertical":[...]}
    /// in undistorted pixels.
    #[arg(long)]
    pub lines: Option<PathBuf>,
    /// Detect the lines automatically in these frames (a fixed camera: the lines of all frames
    /// are pooled, and the per-frame spread is reported).
    #[arg(long, num_args = 1..)]
    pub auto: Vec<PathBuf>,
    /// Principal point `cx,cy` (default: from --intrinsics, else the image centre).
    #[arg(long, value_parser = parse_point)]
    pub principal_point: Option<[f64; 2]>,
    /// Camera height above the road, metres.
    #[arg(long)]
    pub height: f64,
    /// A checkerboard camera.json: its distortion is kept (auto mode undistorts the detected
    /// segments with it) and its principal point is used.
    #[arg(long)]
    pub intrinsics: Option<PathBuf>,
    /// Take the focal length as known (from --intrinsics, or this value in pixels) and use the
    /// vertical vanishing point only for its direction: far better when the camera is nearly
    /// level and the vertical point is very far away.
    #[arg(long)]
    pub focal: Option<f64>,
    /// With --intrinsics: keep its focal length (see --focal).
    #[arg(long)]
    pub known_focal: bool,
    /// Output camera file.
    #[arg(short = 'o', long)]
    pub output: PathBuf,
}

pub fn calibrate_vanishing(a: VanishingArgs) -> Result<()> {
    let intr = a.intrinsics.as_deref().map(CameraFile::load).transpose()?;
    let intr_lens = intr.as_ref().map(|f| f.lens()).transpose()?;
    let known_focal = match (a.focal, a.known_focal, &intr_lens) {
        (Some(f), _, _) => Some(f),
        (None, true, Some(l)) => Some(0.5 * (l.fx() + l.fy())),
        (None, true, None) => return Err(Error::param("--known-focal", "needs --intrinsics")),
        (None, false, _) => None,
    };
    let pp = a
        .principal_point
        .map(|p| (p[0], p[1]))
        .or(intr_lens.as_ref().map(|l| (l.cx(), l.cy())));
    let dist = intr_lens.as_ref().map(|l| l.dist).unwrap_or_default();

    let (cal, size, report) = if let Some(path) = &a.lines {
        let lines: LineSet = birdseye::json::read_json(path)?;
        let cal = vp_calibration::calibrate_lines(
            &lines,
            pp,
            a.height,
            known_focal,
            &Estimator::LeastSquares,
        )?;
        (
            cal,
            lines.image_size,
            serde_json::json!({"source": path, "road_lines": lines.road.len(), "vertical_lines": lines.vertical.len()}),
        )
    } else {
        let params = AutoParams::default();
        let mut frames = Vec::new();
        let mut size = None;
        for p in &a.auto {
            let g = Gray8::load(p)?;
            if size.is_some_and(|s| s != [g.width, g.height]) {
                return Err(Error::param(
                    "--auto",
                    format!("{} differs in size from the first frame", p.display()),
                ));
            }
            size = Some([g.width, g.height]);
            let segs = auto::detect_segments(&g, intr_lens.as_ref())?;
            frames.push((segs, [g.width, g.height]));
        }
        let size = size.ok_or_else(|| Error::param("--auto", "no images given"))?;
        let seq = auto::calibrate_sequence(&frames, pp, a.height, known_focal, &params)?;
        println!(
            "lines used: {} lane-like, {} near-vertical (over {} frames)",
            seq.road_lines,
            seq.vertical_lines,
            frames.len()
        );
        for (k, why) in &seq.failed {
            eprintln!("note: {}: {why}", a.auto[*k].display());
        }
        let s = &seq.stats;
        println!(
            "per frame ({} of {}): f {:.2} +/- {:.2} px, roll {:.4} +/- {:.4}, tilt {:.4} +/- {:.4}, pan {:.4} +/- {:.4} deg",
            s.frames, frames.len(), s.focal.mean, s.focal.std, s.roll_deg.mean, s.roll_deg.std, s.tilt_deg.mean, s.tilt_deg.std, s.pan_deg.mean, s.pan_deg.std
        );
        (
            seq.pooled,
            size,
            serde_json::json!({"source": "auto", "frames": a.auto, "per_frame": seq.stats, "failed": seq.failed}),
        )
    };
    print_calibration(&cal);
    let [cx, cy] = cal.principal_point;
    let lens = Lens::new(
        [[cal.focal, 0.0, cx], [0.0, cal.focal, cy], [0.0, 0.0, 1.0]],
        dist,
    )?;
    let cam = RoadCamera::new(lens, cal.pose)?;
    let mut file = cam.to_camera_file(Some(size));
    file.extra.insert(
        "vanishing".into(),
        serde_json::json!({"road_vp": cal.road_vp, "vertical_vp": cal.vertical_vp, "focal_known": known_focal.is_some(), "input": report}),
    );
    file.save(&a.output)
}

fn print_calibration(c: &Calibration) {
    let [r, t, p] = c.pose.degrees();
    println!(
        "f = {:.2} px, roll = {r:.4} deg, tilt = {t:.4} deg, pan = {p:.4} deg, height = {} m",
        c.focal, c.pose.height
    );
    println!(
        "road vanishing point ({:.2}, {:.2}), vertical ({:.1}, {:.1})",
        c.road_vp[0], c.road_vp[1], c.vertical_vp[0], c.vertical_vp[1]
    );
}

#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("what").required(true).args(["lane", "vehicle_box"])))]
pub struct MeasureArgs {
    /// camera.json with roll_deg, tilt_deg, pan_deg and height_m.
    #[arg(long)]
    pub camera: PathBuf,
    /// Two points on the lane marking's inner edge, recorded pixels: x1,y1,x2,y2.
    #[arg(long, value_parser = parse_quad)]
    pub lane: Option<[f64; 4]>,
    /// Half the car's width, metres.
    #[arg(long, default_value_t = 0.9)]
    pub half_width: f64,
    /// How far the camera sits right of the car's centre line, metres.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub lateral_offset: f64,
    /// Bounding box of the vehicle ahead, recorded pixels: x,y,w,h.
    #[arg(long, value_parser = parse_quad)]
    pub vehicle_box: Option<[f64; 4]>,
    /// Distance from the camera to the host car's front bumper, metres.
    #[arg(long, default_value_t = 0.0)]
    pub front_offset: f64,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn measure(a: MeasureArgs) -> Result<()> {
    let cam = RoadCamera::from_camera_file(&CameraFile::load(&a.camera)?)?;
    if let Some(l) = a.lane {
        let r = measure::lane_departure(
            &cam,
            (l[0], l[1]),
            (l[2], l[3]),
            a.half_width,
            a.lateral_offset,
        )?;
        if a.json {
            println!("{}", serde_json::to_string_pretty(&r).unwrap_or_default());
        } else {
            println!(
                "lane departure: {:.3} m from the car's {} side to the marking ({:.3} m from its centre line)",
                r.distance_m,
                match r.side {
                    measure::Side::Left => "left",
                    measure::Side::Right => "right",
                },
                r.centre_distance_m
            );
        }
    }
    if let Some(b) = a.vehicle_box {
        let r = measure::vehicle_distance(&cam, b, a.front_offset)?;
        if a.json {
            println!("{}", serde_json::to_string_pretty(&r).unwrap_or_default());
        } else {
            println!(
                "vehicle ahead: {:.3} m from the front bumper (road point {:.3}, {:.3} m)",
                r.distance_m, r.road_point[0], r.road_point[1]
            );
        }
    }
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct SynthArgs {
    /// Output folder: image.png, truth.json, lines.json (the truth's marking edges and pole
    /// axes, undistorted pixels) and camera.json; with --frames, frame_NNNN.png and
    /// truth_NNNN.json (and imu.csv).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = 1280)]
    pub width: u32,
    #[arg(long, default_value_t = 720)]
    pub height: u32,
    /// Focal length, pixels (square pixels, principal point at the image centre).
    #[arg(long, default_value_t = 1000.0)]
    pub focal: f64,
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub roll_deg: f64,
    #[arg(long, default_value_t = 4.0, allow_hyphen_values = true)]
    pub tilt_deg: f64,
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub pan_deg: f64,
    /// Camera height above the road, metres.
    #[arg(long, default_value_t = 1.28)]
    pub height_m: f64,
    /// Radial distortion k1, k2 (OpenCV's model).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub k1: f64,
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub k2: f64,
    /// Road curvature, 1/m (positive bends right).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub curvature: f64,
    /// Distance to the vehicle ahead, metres (0: no vehicle).
    #[arg(long, default_value_t = 20.0)]
    pub vehicle_distance: f64,
    /// Sensor noise, grey levels.
    #[arg(long, default_value_t = 3.0)]
    pub noise: f64,
    /// Rays per pixel along each axis.
    #[arg(long, default_value_t = 3)]
    pub supersample: u32,
    /// Render a sequence of N frames with a pitch and roll oscillation.
    #[arg(long)]
    pub frames: Option<usize>,
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// With --frames: also write imu.csv (t,roll,pitch,yaw in degrees) at --imu-hz.
    #[arg(long)]
    pub imu: bool,
    #[arg(long, default_value_t = 200.0)]
    pub imu_hz: f64,
}

pub fn synth(a: SynthArgs) -> Result<()> {
    let (w, h) = (a.width, a.height);
    birdseye::frame::check_size(w, h)?;
    let lens = Lens::new(
        [
            [a.focal, 0.0, (w as f64 - 1.0) / 2.0],
            [0.0, a.focal, (h as f64 - 1.0) / 2.0],
            [0.0, 0.0, 1.0],
        ],
        Distortion {
            k1: a.k1,
            k2: a.k2,
            ..Default::default()
        },
    )?;
    let cam = RoadCamera::new(
        lens,
        Pose::from_degrees(a.roll_deg, a.tilt_deg, a.pan_deg, a.height_m),
    )?;
    let mut scene = Scene::highway();
    scene.curvature = a.curvature;
    if a.vehicle_distance > 0.0 {
        if let Some(v) = scene.vehicle.as_mut() {
            v.distance = a.vehicle_distance;
        }
    } else {
        scene.vehicle = None;
    }
    let params = RenderParams {
        supersample: a.supersample,
        noise_sigma: a.noise,
        ..RenderParams::new(w, h)
    };
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    match a.frames {
        None => {
            if a.imu {
                return Err(Error::param("--imu", "needs --frames"));
            }
            synth::render(&cam, &scene, &params)?.save_rgb(&a.out.join("image.png"))?;
            let truth = synth::truth(&cam, &scene, w, h)?;
            birdseye::json::write_json(&a.out.join("truth.json"), &truth)?;
            // The lines a user would mark, ready for `calibrate vanishing --lines`.
            birdseye::json::write_json(&a.out.join("lines.json"), &truth.line_set())?;
            cam.to_camera_file(Some([w, h]))
                .save(&a.out.join("camera.json"))?;
            println!(
                "wrote {}/image.png, truth.json, lines.json, camera.json",
                a.out.display()
            );
        }
        Some(n) => {
            synth::write_sequence(
                &a.out,
                &cam,
                &scene,
                &params,
                &synth::SequenceSpec {
                    frames: n,
                    fps: a.fps,
                    oscillation: Oscillation::default(),
                    imu_hz: a.imu.then_some(a.imu_hz),
                },
            )?;
            cam.to_camera_file(Some([w, h]))
                .save(&a.out.join("camera.json"))?;
            println!("wrote {n} frames to {}", a.out.display());
        }
    }
    Ok(())
}

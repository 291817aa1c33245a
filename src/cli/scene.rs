//! `calibrate vanishing`, `measure` and `synth`: calibration
//! from the scene, metric measurements on the road, and synthetic scenes with ground truth.

use std::path::{Path, PathBuf};

use birdseye::camera::{CameraFile, Distortion, Lens};
use birdseye::scene::auto::{self, AutoConfig, DriveSettings};
use birdseye::scene::measure;
use birdseye::scene::synth::{self, Oscillation, RenderConfig, Scene};
use birdseye::scene::vp_calibration::{
    self, Calibration, LaneSpacing, LineSet, Plausibility, Provenance, RollChoice, Source,
};
use birdseye::scene::{Pose, RoadCamera};
use birdseye::source::FrameSource;
use birdseye::{Error, Result};

use super::common::{in_file, number_in, parse_point, parse_quad, positive_up_to};

/// Largest focal length a flag takes, pixels (the camera files' limit).
const MAX_FOCAL_PX: f64 = birdseye::camera::limits::FOCAL_PX.1;
/// Largest camera height, metres (the camera files' limit).
const MAX_HEIGHT_M: f64 = birdseye::camera::limits::HEIGHT_M.1;
/// Longest distance on the road a flag takes, metres.
const MAX_DISTANCE_M: f64 = 1_000.0;
/// Largest half width of a car or lateral offset, metres.
const MAX_HALF_WIDTH_M: f64 = 10.0;
/// Most frames `--every` may skip.
const MAX_EVERY: u64 = 1_000_000;

#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["lines", "auto"])))]
#[command(group(clap::ArgGroup::new("focal_from").args(["focal", "hfov_deg"])))]
pub struct VanishingArgs {
    /// Hand-marked lines: {"image_size":[w,h], "road":[[x1,y1,x2,y2],...], "vertical":[...]}
    /// in undistorted pixels.
    #[arg(long)]
    pub lines: Option<PathBuf>,
    /// Detect the lines automatically in these images, folders of images or videos (a fixed
    /// camera: the frames are pooled, and the per-frame spread is reported).
    #[arg(long, num_args = 1..)]
    pub auto: Vec<PathBuf>,
    /// Principal point `cx,cy` (default: from --intrinsics, else the image centre).
    #[arg(long, value_parser = parse_point)]
    pub principal_point: Option<[f64; 2]>,
    /// Camera height above the road, metres (default: measured from --lane-width).
    #[arg(long, value_parser = positive_up_to(MAX_HEIGHT_M))]
    pub height: Option<f64>,
    /// Width of the ego lane, metres, centre to centre of its two markings, from which the
    /// height is measured when --height is not given (3.7: US interstate lanes are 12 ft =
    /// 3.66 m, European motorway lanes 3.5 to 3.75 m).
    #[arg(long, default_value_t = birdseye::scene::auto::DEFAULT_LANE_WIDTH, value_parser = positive_up_to(MAX_HALF_WIDTH_M))]
    pub lane_width: f64,
    /// A checkerboard camera.json: its focal length, principal point and distortion are used
    /// (auto mode undistorts the detected segments with it).
    #[arg(long)]
    pub intrinsics: Option<PathBuf>,
    /// The focal length in pixels (road-only mode: the road's vanishing point gives tilt and
    /// pan, the vertical one only the roll).
    #[arg(long, value_parser = positive_up_to(MAX_FOCAL_PX))]
    pub focal: Option<f64>,
    /// The horizontal field of view in degrees (from the camera's data sheet), instead of
    /// --focal.
    #[arg(long, value_parser = number_in(0.1, 179.9))]
    pub hfov_deg: Option<f64>,
    /// Kept for old scripts: with --intrinsics the focal length is now known by default.
    #[arg(long, hide = true)]
    pub known_focal: bool,
    /// With --intrinsics: measure the focal length from the two vanishing points instead of
    /// keeping the checkerboard's (needs real vertical edges: poles, buildings).
    #[arg(long)]
    pub measure_focal: bool,
    /// The camera's roll in degrees (0: level). Default: measured from near-vertical edges when
    /// there are enough, else assumed 0 (said in the output).
    #[arg(long, value_parser = number_in(-180.0, 180.0))]
    pub roll_deg: Option<f64>,
    /// Take the roll from the spacing of the ego lane and ONE neighbour lane, trusting that
    /// they are equally wide (by default the spacing is used only when both neighbours are seen
    /// and agree: a neighbour 10 % wider shifts the roll by about 2.5 degrees).
    #[arg(long, conflicts_with = "roll_deg")]
    pub roll_from_lanes: bool,
    /// With --auto: use every N-th frame.
    #[arg(long, default_value_t = 1, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=MAX_EVERY))]
    pub every: usize,
    /// With --auto: use at most this many frames.
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub max_frames: Option<usize>,
    /// With --auto and a known focal length: a frame is used when its lane markings' near and
    /// far vanishing points are within this angle (degrees), i.e. the road is straight.
    #[arg(long, default_value_t = 0.5, value_parser = positive_up_to(45.0))]
    pub straight_tol_deg: f64,
    /// Keep a calibration the plausibility checks refuse (roll beyond 10 deg, a field of view
    /// outside 10..150 deg, a road direction 30 deg off axis, frames that disagree by 2 deg).
    #[arg(long)]
    pub accept: bool,
    /// Output camera file.
    #[arg(short = 'o', long)]
    pub output: PathBuf,
}

pub fn calibrate_vanishing(a: VanishingArgs) -> Result<()> {
    let intr_lens = a
        .intrinsics
        .as_deref()
        .map(|path| CameraFile::load(path)?.checked_lens(path))
        .transpose()?;
    if a.measure_focal && (a.focal.is_some() || a.hfov_deg.is_some()) {
        return Err(Error::param(
            "--measure-focal",
            "conflicts with --focal and --hfov-deg",
        ));
    }
    if a.known_focal && intr_lens.is_none() && a.focal.is_none() {
        return Err(Error::param("--known-focal", "needs --intrinsics"));
    }
    let pp = a
        .principal_point
        .map(|p| (p[0], p[1]))
        .or(intr_lens.as_ref().map(|l| (l.cx(), l.cy())));
    let dist = intr_lens.as_ref().map(|l| l.dist).unwrap_or_default();
    let roll = match a.roll_deg {
        Some(r) => RollChoice::Given(r.to_radians()),
        None if a.roll_from_lanes => RollChoice::FromVerticals {
            min_vertical_lines: 4,
            lane_spacing: LaneSpacing::OneNeighbour,
            assumed: 0.0,
        },
        None => RollChoice::default(),
    };
    let lines: Option<LineSet> = a
        .lines
        .as_deref()
        .map(birdseye::calib::files::load_line_set)
        .transpose()?;
    // The image size, for --hfov-deg, the plausibility of the field of view and the file.
    let image_size = match &lines {
        Some(l) => l.image_size,
        None => first_frame_size(&a.auto)?,
    };
    let image_width = image_size[0];
    let focal: Option<(f64, String)> = match (a.focal, a.hfov_deg, &intr_lens) {
        (Some(f), _, _) => Some((f, format!("given: --focal {f}"))),
        (None, Some(h), _) => Some((
            vp_calibration::focal_from_hfov(h, image_width)?,
            format!("from --hfov-deg {h} across {image_width} px"),
        )),
        (None, None, Some(l)) if !a.measure_focal => Some((
            0.5 * (l.fx() + l.fy()),
            format!(
                "from {}",
                a.intrinsics.as_deref().unwrap_or(Path::new("")).display()
            ),
        )),
        _ => None,
    };
    // No focal length: it is measured from the road's and the vertical vanishing points, and
    // the vertical one fixes the roll with it; a roll given or taken from the lanes would be
    // ignored, so it is an error rather than silently unused.
    if focal.is_none() && (a.roll_deg.is_some() || a.roll_from_lanes) {
        let flag = if a.roll_deg.is_some() {
            "--roll-deg"
        } else {
            "--roll-from-lanes"
        };
        return Err(Error::param(
            flag,
            "needs a known focal length (--focal PX, --hfov-deg DEG or --intrinsics \
             camera.json): without one the focal length is measured from the vertical \
             vanishing point, which fixes the roll too",
        ));
    }

    let (cal, prov, size, per_frame, report) = if let Some(lines) = &lines {
        let (cal, prov) = vp_calibration::calibrate_line_set(
            lines,
            pp,
            focal.clone(),
            roll,
            a.height,
            a.lane_width,
        )?;
        (
            cal,
            prov,
            lines.image_size,
            None,
            serde_json::json!({"source": a.lines, "road_lines": lines.road.len(), "vertical_lines": lines.vertical.len()}),
        )
    } else if let Some((f, note)) = &focal {
        let mut s = DriveSettings::new(*f);
        s.principal_point = pp;
        s.roll = roll;
        s.height = a.height;
        s.lane_width = a.lane_width;
        s.every = a.every;
        s.max_frames = a.max_frames;
        s.frame.straight_tol_deg = a.straight_tol_deg;
        let frames = auto::gray_frames(FrameSource::open(&a.auto)?);
        let mut d = auto::calibrate_drive(frames, intr_lens.as_ref(), &s)?;
        d.provenance.focal_note = note.clone();
        for (name, why) in &d.rejected {
            eprintln!("note: {name} not used: {why}");
        }
        println!(
            "lines used: {} lane-like, {} near-vertical (over {} of {} frames)",
            d.road_lines,
            d.vertical_lines,
            d.used.len(),
            d.frames_read
        );
        print_spread(&d.per_frame, d.provenance.roll == Source::Measured);
        (
            d.calibration,
            d.provenance.clone(),
            image_size,
            Some(d.per_frame),
            serde_json::json!({"source": "auto", "inputs": a.auto, "frames_read": d.frames_read, "frames_used": d.used, "per_frame": d.per_frame, "rejected": d.rejected, "height": d.height}),
        )
    } else {
        let params = AutoConfig::default();
        let mut frames = Vec::new();
        let mut names = Vec::new();
        let source = FrameSource::open(&a.auto)?;
        let every = a.every.max(1);
        for (name, g) in auto::gray_frames(source)
            .step_by(every)
            .take(a.max_frames.unwrap_or(usize::MAX))
        {
            let g = g?;
            let segs = auto::detect_segments(&g, intr_lens.as_ref())?;
            frames.push((segs, [g.width, g.height]));
            names.push(name);
        }
        let size = frames
            .first()
            .map(|f| f.1)
            .ok_or_else(|| Error::param("--auto", "no frames"))?;
        let seq = auto::calibrate_sequence(&frames, pp, 1.0, None, &params)?;
        println!(
            "lines used: {} lane-like, {} near-vertical (over {} frames)",
            seq.road_lines,
            seq.vertical_lines,
            frames.len()
        );
        for (k, why) in &seq.failed {
            eprintln!("note: {}: {why}", names[*k]);
        }
        print_spread(&seq.stats, true);
        let (h, hs, hn) =
            vp_calibration::resolve_height(&seq.frame_lines, &seq.pooled, a.height, a.lane_width)?;
        let pose = Pose {
            height: h,
            ..seq.pooled.pose
        };
        pose.validate()?;
        let prov = Provenance {
            focal: Source::Measured,
            focal_note: format!(
                "from the road and vertical vanishing points ({} vertical lines)",
                seq.vertical_lines
            ),
            roll: Source::Measured,
            roll_note: format!(
                "from the vertical vanishing point of {} lines",
                seq.vertical_lines
            ),
            height: hs,
            height_note: hn,
        };
        (
            Calibration { pose, ..seq.pooled },
            prov,
            size,
            Some(seq.stats),
            serde_json::json!({"source": "auto", "frames": names, "per_frame": seq.stats, "failed": seq.failed}),
        )
    };
    print_calibration(&cal, &prov);
    if let Err(e) = vp_calibration::check_plausible(
        &cal,
        size[0],
        &prov,
        per_frame.as_ref(),
        &Plausibility::default(),
    ) {
        if !a.accept {
            return Err(e);
        }
        eprintln!("warning: kept with --accept: {e}");
    }
    let [cx, cy] = cal.principal_point;
    let lens = Lens::new(
        [[cal.focal, 0.0, cx], [0.0, cal.focal, cy], [0.0, 0.0, 1.0]],
        dist,
    )?;
    let cam = RoadCamera::new(lens, cal.pose)?;
    let mut file = cam.to_camera_file(Some(size));
    file.extra.insert(
        "calibration_sources".into(),
        serde_json::to_value(&prov).unwrap_or_default(),
    );
    file.extra.insert(
        "vanishing".into(),
        serde_json::json!({"road_vp": cal.road_vp, "vertical_vp": cal.vertical_vp, "focal_known": prov.focal == Source::Given, "input": report}),
    );
    file.save(&a.output)
}

/// The width and height of the first frame of the inputs (for --hfov-deg).
fn first_frame_size(inputs: &[PathBuf]) -> Result<[u32; 2]> {
    let first = FrameSource::open(inputs)?
        .next()
        .ok_or_else(|| Error::param("--auto", "no frames in the inputs"))?;
    match first {
        Ok(f) => Ok([f.image.width, f.image.height]),
        Err(e) => Err(e.error),
    }
}

fn print_spread(s: &vp_calibration::CalibrationStats, roll_measured: bool) {
    if s.frames == 1 {
        println!(
            "per frame: 1 frame (no spread): roll {:.4}, tilt {:.4}, pan {:.4} deg",
            s.roll_deg.mean, s.tilt_deg.mean, s.pan_deg.mean
        );
        return;
    }
    let roll = if roll_measured {
        format!("{:.4} +/- {:.4}", s.roll_deg.mean, s.roll_deg.std)
    } else {
        format!("{:.4} (not measured per frame)", s.roll_deg.mean)
    };
    println!(
        "per frame ({} frames): f {:.2} +/- {:.2} px, roll {roll}, tilt {:.4} +/- {:.4}, pan {:.4} +/- {:.4} deg",
        s.frames, s.focal.mean, s.focal.std, s.tilt_deg.mean, s.tilt_deg.std, s.pan_deg.mean, s.pan_deg.std
    );
}

fn print_calibration(c: &Calibration, p: &Provenance) {
    let [r, t, pa] = c.pose.degrees();
    println!(
        "f = {:.2} px, roll = {r:.4} deg, tilt = {t:.4} deg, pan = {pa:.4} deg, height = {} m",
        c.focal, c.pose.height
    );
    println!(
        "road vanishing point ({:.2}, {:.2}), vertical ({:.1}, {:.1})",
        c.road_vp[0], c.road_vp[1], c.vertical_vp[0], c.vertical_vp[1]
    );
    let word = |s: Source| match s {
        Source::Measured => "measured",
        Source::Given => "given",
        Source::Assumed => "ASSUMED",
    };
    println!("focal length {}: {}", word(p.focal), p.focal_note);
    println!("roll {}: {}", word(p.roll), p.roll_note);
    println!("height {}: {}", word(p.height), p.height_note);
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
    #[arg(long, default_value_t = 0.9, value_parser = positive_up_to(MAX_HALF_WIDTH_M))]
    pub half_width: f64,
    /// How far the camera sits right of the car's centre line, metres.
    #[arg(long, default_value_t = 0.0, value_parser = number_in(-MAX_HALF_WIDTH_M, MAX_HALF_WIDTH_M))]
    pub lateral_offset: f64,
    /// Bounding box of the vehicle ahead, recorded pixels: x,y,w,h.
    #[arg(long, value_parser = parse_quad)]
    pub vehicle_box: Option<[f64; 4]>,
    /// Distance from the camera to the host car's front bumper, metres.
    #[arg(long, default_value_t = 0.0, value_parser = number_in(0.0, MAX_DISTANCE_M))]
    pub front_offset: f64,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn measure(a: MeasureArgs) -> Result<()> {
    let cam =
        RoadCamera::from_camera_file(&CameraFile::load(&a.camera)?).map_err(in_file(&a.camera))?;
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
    #[arg(long, default_value_t = 1280, value_parser = clap::value_parser!(u32).range(1..=birdseye::frame::MAX_SIDE as i64))]
    pub width: u32,
    #[arg(long, default_value_t = 720, value_parser = clap::value_parser!(u32).range(1..=birdseye::frame::MAX_SIDE as i64))]
    pub height: u32,
    /// Focal length, pixels (square pixels, principal point at the image centre).
    #[arg(long, default_value_t = 1000.0, value_parser = positive_up_to(MAX_FOCAL_PX))]
    pub focal: f64,
    #[arg(long, default_value_t = 0.0, value_parser = number_in(-180.0, 180.0))]
    pub roll_deg: f64,
    #[arg(long, default_value_t = 4.0, value_parser = number_in(-180.0, 180.0))]
    pub tilt_deg: f64,
    #[arg(long, default_value_t = 0.0, value_parser = number_in(-180.0, 180.0))]
    pub pan_deg: f64,
    /// Camera height above the road, metres.
    #[arg(long, default_value_t = 1.28, value_parser = positive_up_to(MAX_HEIGHT_M))]
    pub height_m: f64,
    /// Radial distortion k1, k2 (OpenCV's model; the camera files' limits).
    #[arg(long, default_value_t = 0.0, value_parser = number_in(-birdseye::camera::limits::K1, birdseye::camera::limits::K1))]
    pub k1: f64,
    #[arg(long, default_value_t = 0.0, value_parser = number_in(-birdseye::camera::limits::K2, birdseye::camera::limits::K2))]
    pub k2: f64,
    /// Road curvature, 1/m (positive bends right; 1 is a 1 m radius).
    #[arg(long, default_value_t = 0.0, value_parser = number_in(-1.0, 1.0))]
    pub curvature: f64,
    /// Distance to the vehicle ahead, metres (0: no vehicle).
    #[arg(long, default_value_t = 20.0, value_parser = number_in(0.0, MAX_DISTANCE_M))]
    pub vehicle_distance: f64,
    /// Sensor noise, grey levels.
    #[arg(long, default_value_t = 3.0, value_parser = number_in(0.0, 255.0))]
    pub noise: f64,
    /// Rays per pixel along each axis.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=16))]
    pub supersample: u32,
    /// Render a sequence of N frames with a pitch and roll oscillation (at most 100000).
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=synth::MAX_SEQUENCE_FRAMES as u64))]
    pub frames: Option<usize>,
    #[arg(long, default_value_t = 30.0, value_parser = positive_up_to(synth::MAX_FPS))]
    pub fps: f64,
    /// With --frames: also write imu.csv (t,roll,pitch,yaw in degrees) at --imu-hz.
    #[arg(long)]
    pub imu: bool,
    /// IMU rate, Hz (at most 10000, and at most 2^22 samples over the sequence).
    #[arg(long, default_value_t = 200.0, value_parser = positive_up_to(synth::MAX_IMU_HZ))]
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
    let params = RenderConfig {
        supersample: a.supersample,
        noise_sigma: a.noise,
        ..RenderConfig::new(w, h)
    };
    let sequence = a.frames.map(|frames| synth::SequenceConfig {
        frames,
        fps: a.fps,
        oscillation: Oscillation::default(),
        imu_hz: a.imu.then_some(a.imu_hz),
    });
    // Before the output folder exists: `--frames` x `--imu-hz` may be too many samples.
    if let Some(s) = &sequence {
        s.check()?;
    }
    std::fs::create_dir_all(&a.out).map_err(|e| Error::write(&a.out, e))?;
    match sequence {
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
        Some(sequence) => {
            synth::write_sequence(&a.out, &cam, &scene, &params, &sequence)?;
            cam.to_camera_file(Some([w, h]))
                .save(&a.out.join("camera.json"))?;
            println!("wrote {} frames to {}", sequence.frames, a.out.display());
        }
    }
    Ok(())
}

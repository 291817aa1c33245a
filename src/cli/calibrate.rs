//! `calibrate chessboard`, `calibrate stereo` and `homography`.

use std::path::{Path, PathBuf};

use birdseye::calib::chessboard::{homography_between, ChessboardConfig};
use birdseye::calib::dataset::{calibrate_detections, detect_images, ImageDetection};
use birdseye::calib::files::{camera_file, load_camera, write_camera_yaml, StereoFile};
use birdseye::calib::homography::find_homography;
use birdseye::calib::intrinsics::Options;
use birdseye::calib::overlay::draw_corners;
use birdseye::calib::stereo_set::{calibrate_stereo_detections, StereoLenses};
use birdseye::calib::{CalibError, Pattern};
use birdseye::frame::{Gray8, Rgba8};
use birdseye::{Error, Result};
use indicatif::{ProgressBar, ProgressStyle};

use super::common::parse_point;

fn parse_pattern(s: &str) -> std::result::Result<Pattern, String> {
    Pattern::parse(s).map_err(|e| e.to_string())
}

#[derive(clap::Args, Debug)]
pub struct CalibrateArgs {
    #[command(subcommand)]
    pub command: CalibrateCommand,
}

#[derive(clap::Subcommand, Debug)]
pub enum CalibrateCommand {
    /// Intrinsics and lens distortion from photos of a chessboard (like cv2.calibrateCamera).
    Chessboard(ChessboardArgs),
    /// Stereo calibration and rectification from paired photos (like cv2.stereoCalibrate and
    /// cv2.stereoRectify with CALIB_ZERO_DISPARITY).
    Stereo(StereoArgs),
    /// Focal length, roll, tilt and pan from the vanishing points of lane markings and
    /// vertical edges, plus the camera height (Xu & Wang 2012); manual lines or automatic.
    Vanishing(super::scene::VanishingArgs),
}

#[derive(clap::Args, Debug)]
pub struct BoardArgs {
    /// Inner corners per row x per column, e.g. 9x6.
    #[arg(long, value_parser = parse_pattern)]
    pub pattern: Pattern,
    /// Side of one square, in the unit wanted for translations (e.g. metres).
    #[arg(long, default_value_t = 1.0)]
    pub square: f64,
    /// Detect on one thread only (the default uses every core).
    #[arg(long)]
    pub single_thread: bool,
}

#[derive(clap::Args, Debug)]
pub struct LensOptions {
    /// Hold fx/fy at this ratio (CALIB_FIX_ASPECT_RATIO; 1 when given without a value).
    #[arg(long, num_args = 0..=1, default_missing_value = "1", value_parser = super::common::number_in(0.1, 10.0))]
    pub fix_aspect_ratio: Option<f64>,
    /// Hold the principal point at the image centre (CALIB_FIX_PRINCIPAL_POINT).
    #[arg(long)]
    pub fix_principal_point: bool,
    /// k3 = 0 (CALIB_FIX_K3).
    #[arg(long)]
    pub fix_k3: bool,
    /// p1 = p2 = 0 (CALIB_ZERO_TANGENT_DIST).
    #[arg(long)]
    pub zero_tangent: bool,
}

impl LensOptions {
    fn options(&self) -> Options {
        Options {
            fix_aspect_ratio: self.fix_aspect_ratio,
            fix_principal_point: self.fix_principal_point,
            fix_k3: self.fix_k3,
            zero_tangent: self.zero_tangent,
            ..Default::default()
        }
    }
}

#[derive(clap::Args, Debug)]
pub struct ChessboardArgs {
    #[command(flatten)]
    pub board: BoardArgs,
    #[command(flatten)]
    pub lens: LensOptions,
    /// The photos.
    #[arg(required = true, num_args = 1..)]
    pub images: Vec<PathBuf>,
    /// camera.json to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write OpenCV FileStorage YAML.
    #[arg(long)]
    pub yaml: Option<PathBuf>,
    /// Write each photo with its detected corners drawn into this folder.
    #[arg(long)]
    pub overlays: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
pub struct StereoArgs {
    #[command(flatten)]
    pub board: BoardArgs,
    #[command(flatten)]
    pub lens: LensOptions,
    /// Left photos, in pair order.
    #[arg(long, required = true, num_args = 1..)]
    pub left: Vec<PathBuf>,
    /// Right photos, in pair order.
    #[arg(long, required = true, num_args = 1..)]
    pub right: Vec<PathBuf>,
    /// Left camera file (camera.json or .yml); without it the left camera is calibrated first.
    #[arg(long, requires = "right_camera")]
    pub left_camera: Option<PathBuf>,
    #[arg(long, requires = "left_camera")]
    pub right_camera: Option<PathBuf>,
    /// Refine both cameras' intrinsics jointly with R and T (otherwise they stay fixed).
    #[arg(long)]
    pub refine_intrinsics: bool,
    /// Rectification scaling: -1 OpenCV's default, 0 valid pixels only, 1 all source pixels.
    #[arg(long, default_value_t = -1.0, value_parser = super::common::number_in(-1.0, 1.0))]
    pub alpha: f64,
    /// stereo.json to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write OpenCV FileStorage YAML.
    #[arg(long)]
    pub yaml: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
pub struct HomographyArgs {
    /// Photo of the board in the source view (e.g. the camera's perspective view).
    #[arg(long, requires_all = ["dst_image", "pattern"], conflicts_with_all = ["src", "dst"])]
    pub src_image: Option<PathBuf>,
    /// Photo of the same board in the destination view (e.g. top-down).
    #[arg(long, requires = "src_image")]
    pub dst_image: Option<PathBuf>,
    #[arg(long, value_parser = parse_pattern)]
    pub pattern: Option<Pattern>,
    /// Source points x,y ... (negative coordinates in the plain form: `--src -5,3 ...`).
    #[arg(long, num_args = 1.., value_parser = parse_point, requires = "dst")]
    pub src: Vec<[f64; 2]>,
    /// Destination points x,y ... (same count and order).
    #[arg(long, num_args = 1.., value_parser = parse_point, requires = "src")]
    pub dst: Vec<[f64; 2]>,
    /// RANSAC inlier threshold in pixels; 0 fits all pairs by least squares.
    #[arg(long, default_value_t = 3.0, value_parser = super::common::number_in(0.0, 10_000.0))]
    pub ransac_threshold: f64,
    /// H.json to write: {"H": [[...], [...], [...]]}, source pixel to destination pixel.
    #[arg(short, long)]
    pub output: PathBuf,
}

pub fn calibrate(args: CalibrateArgs) -> Result<()> {
    match args.command {
        CalibrateCommand::Chessboard(a) => chessboard(a),
        CalibrateCommand::Stereo(a) => stereo(a),
        CalibrateCommand::Vanishing(a) => super::scene::calibrate_vanishing(a),
    }
}

fn check_square(square: f64) -> Result<()> {
    if square > 0.0 && square.is_finite() {
        Ok(())
    } else {
        Err(Error::param(
            "square",
            format!("{square}: must be a positive length"),
        ))
    }
}

fn detect_with_progress(paths: &[PathBuf], board: &BoardArgs) -> Result<Vec<ImageDetection>> {
    let pb = ProgressBar::new(paths.len() as u64);
    pb.set_style(
        ProgressStyle::with_template("detecting {bar:30} {pos}/{len} images {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let tick = || pb.inc(1);
    let out = detect_images(
        paths,
        board.pattern,
        &ChessboardConfig::default(),
        !board.single_thread,
        &tick,
    );
    pb.finish_and_clear();
    out
}

fn short(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

fn print_lens(label: &str, lens: &birdseye::camera::Lens) {
    println!(
        "{label}fx {:.3}  fy {:.3}  cx {:.3}  cy {:.3}",
        lens.fx(),
        lens.fy(),
        lens.cx(),
        lens.cy()
    );
    let d = lens.dist;
    println!(
        "{label}k1 {:.6}  k2 {:.6}  p1 {:.6}  p2 {:.6}  k3 {:.6}",
        d.k1, d.k2, d.p1, d.p2, d.k3
    );
}

fn write_overlays(dir: &Path, detections: &[ImageDetection], pattern: Pattern) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::write(dir, e))?;
    for d in detections {
        if let Ok(c) = &d.corners {
            let mut img = Rgba8::load(&d.path)?;
            draw_corners(&mut img, c, pattern);
            let stem = d
                .path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            img.save_rgb(&dir.join(format!("{stem}_corners.png")))?;
        }
    }
    Ok(())
}

fn chessboard(a: ChessboardArgs) -> Result<()> {
    check_square(a.board.square)?;
    let detections = detect_with_progress(&a.images, &a.board)?;
    let set = calibrate_detections(
        &detections,
        a.board.pattern,
        a.board.square,
        &a.lens.options(),
    )?;
    let c = &set.calibration;
    println!(
        "used {} of {} images ({}x{} pattern), image size {}x{}",
        set.used.len(),
        detections.len(),
        a.board.pattern.cols,
        a.board.pattern.rows,
        c.image_size[0],
        c.image_size[1]
    );
    for s in &set.size_adjusted {
        println!(
            "  size: {s} used as {}x{} (crop-equivalent)",
            c.image_size[0], c.image_size[1]
        );
    }
    for (p, r) in &set.rejected {
        println!("  rejected {}: {r}", short(p));
    }
    println!("RMS reprojection error {:.4} px", c.rms);
    for (p, r) in set.used.iter().zip(&c.per_view_rms) {
        println!("  {:<24} {r:.4} px", short(p));
    }
    print_lens("", &c.lens);
    camera_file(&set, a.board.pattern, a.board.square).save(&a.output)?;
    println!("wrote {}", a.output.display());
    if let Some(y) = &a.yaml {
        write_camera_yaml(y, &c.lens, Some(c.image_size), Some(c.rms))?;
        println!("wrote {}", y.display());
    }
    if let Some(dir) = &a.overlays {
        write_overlays(dir, &detections, a.board.pattern)?;
        println!("wrote overlays to {}", dir.display());
    }
    Ok(())
}

fn stereo(a: StereoArgs) -> Result<()> {
    check_square(a.board.square)?;
    if a.left.len() != a.right.len() {
        return Err(CalibError::StereoListLength {
            left: a.left.len(),
            right: a.right.len(),
        }
        .into());
    }
    let lenses = match (&a.left_camera, &a.right_camera) {
        (Some(lp), Some(rp)) => {
            let (l, ls) = load_camera(lp)?;
            let (r, rs) = load_camera(rp)?;
            StereoLenses::Given([(lp.clone(), l, ls), (rp.clone(), r, rs)])
        }
        _ => StereoLenses::Calibrate(a.lens.options()),
    };
    let all: Vec<PathBuf> = a.left.iter().chain(&a.right).cloned().collect();
    let det = detect_with_progress(&all, &a.board)?;
    let (left_det, right_det) = det.split_at(a.left.len());
    let set = calibrate_stereo_detections(
        left_det,
        right_det,
        a.board.pattern,
        a.board.square,
        &lenses,
        a.refine_intrinsics,
        a.alpha,
    )?;
    for s in &set.size_adjusted {
        println!(
            "  size: {s} used as {}x{} (crop-equivalent)",
            set.image_size[0], set.image_size[1]
        );
    }
    for (l, r, reason) in &set.rejected {
        println!("  rejected pair {} / {}: {reason}", short(l), short(r));
    }
    if let Some([l, r]) = set.camera_rms {
        println!("left camera RMS {l:.4} px, right camera RMS {r:.4} px");
    }
    let s = &set.stereo;
    let rect = &set.rectification;
    println!(
        "used {} of {} pairs; stereo RMS {:.4} px",
        set.pairs_used,
        a.left.len(),
        s.rms
    );
    print_lens("left  ", &s.left);
    print_lens("right ", &s.right);
    println!(
        "T [{:.6}, {:.6}, {:.6}] (baseline {:.6})",
        s.t[0],
        s.t[1],
        s.t[2],
        (s.t[0] * s.t[0] + s.t[1] * s.t[1] + s.t[2] * s.t[2]).sqrt()
    );
    println!("valid regions: left {:?}, right {:?}", rect.roi1, rect.roi2);
    let file = StereoFile::new(s, rect, a.alpha)?;
    file.save(&a.output)?;
    println!("wrote {}", a.output.display());
    if let Some(y) = &a.yaml {
        file.save_yaml(y)?;
        println!("wrote {}", y.display());
    }
    Ok(())
}

pub fn homography(a: HomographyArgs) -> Result<()> {
    let thr = if a.ransac_threshold > 0.0 {
        Some(a.ransac_threshold)
    } else if a.ransac_threshold == 0.0 {
        None
    } else {
        return Err(Error::param(
            "ransac-threshold",
            format!(
                "{}: must be positive (or 0 for least squares)",
                a.ransac_threshold
            ),
        ));
    };
    let fit = match (&a.src_image, &a.dst_image, a.pattern) {
        (Some(s), Some(d), Some(p)) => {
            let (gs, gd) = (Gray8::load(s)?, Gray8::load(d)?);
            // Only the corners matter here: the outer squares may leave either photo.
            let params = ChessboardConfig {
                outer_square_fraction: 0.0,
                ..Default::default()
            };
            homography_between(&gs, &gd, p, thr, &params).map_err(|e| match e {
                CalibError::Board { image, reason } => CalibError::Board {
                    image: if image.starts_with("source") {
                        s.display().to_string()
                    } else {
                        d.display().to_string()
                    },
                    reason,
                },
                other => other,
            })?
        }
        _ if !a.src.is_empty() => {
            if a.src.len() != a.dst.len() {
                return Err(Error::param(
                    "dst",
                    format!(
                        "{} source points but {} destination points",
                        a.src.len(),
                        a.dst.len()
                    ),
                ));
            }
            find_homography(&a.src, &a.dst, thr)?
        }
        _ => {
            return Err(Error::param(
                "homography",
                "give --src-image, --dst-image and --pattern, or --src and --dst points",
            ))
        }
    };
    println!(
        "{} of {} pairs inliers, RMS {:.4} px",
        fit.n_inliers,
        fit.inliers.len(),
        fit.rms
    );
    for row in &fit.h {
        println!("  [{:.9}, {:.9}, {:.9}]", row[0], row[1], row[2]);
    }
    let out = serde_json::json!({
        "H": fit.h,
        "n_inliers": fit.n_inliers,
        "rms": fit.rms,
        "inliers": fit.inliers,
    });
    birdseye::json::write_json(&a.output, &out)?;
    println!("wrote {}", a.output.display());
    Ok(())
}

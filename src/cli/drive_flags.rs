//! The flags a drive runs with, shared by `run` (one drive) and `batch` (every drive of a
//! manifest): one definition, so both commands parse, check and document them alike.

use birdseye::pipeline::drive::{DriveInput, DriveOptions};
use birdseye::scene::pose::RoadRect;

use super::common::{parse_numbers, parse_point, parse_quad, parse_size};

#[derive(clap::Args, Debug)]
pub struct DriveFlags {
    /// Road rectangle x0,x1,y0,y1 in metres (x right, y ahead) of the metric bird's-eye view.
    #[arg(long, value_parser = parse_road)]
    pub road: Option<RoadRect>,
    /// Bird's-eye size WxH (default: 2.5 cm a pixel over the road rectangle, or the input
    /// frame's size with a plain homography).
    #[arg(long, value_parser = parse_size)]
    pub size: Option<[u32; 2]>,
    /// With a plain homography: metres a bird's-eye pixel across and ahead (default 3.7/640 and
    /// 30/720, the Udacity trapezoid's, said in one line).
    #[arg(long, value_parser = parse_point)]
    pub metres_per_pixel: Option<[f64; 2]>,
    /// Gaussian blur of the gray bird's-eye frame before Canny (odd; 1 disables).
    #[arg(long, default_value_t = 5)]
    pub blur: u32,
    /// Fixed IMU-to-camera rotation roll,pitch,yaw in degrees.
    #[arg(long, value_parser = parse_triple)]
    pub imu_to_camera: Option<[f64; 3]>,
    /// Frame rate for frame times (default: the video's timestamps, via ffprobe, with an IMU).
    #[arg(long, value_parser = super::common::positive_up_to(1000.0))]
    pub fps: Option<f64>,
    /// Half the car's width, metres (departure distances are from the car's sides).
    #[arg(long, default_value_t = birdseye::departure::DEFAULT_HALF_WIDTH_M, value_parser = super::common::positive_up_to(10.0))]
    pub half_width: f64,
    /// From the camera to the car's front, metres (vehicle distances).
    #[arg(long, default_value_t = 1.5, value_parser = super::common::number_in(0.0, 1000.0))]
    pub front_offset: f64,
    /// Skip the first N frames (of each drive).
    #[arg(long, default_value_t = 0)]
    pub start: u64,
    /// Run at most N frames (of each drive).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub frames: Option<u64>,
    /// Take every Nth frame.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub every: u64,
    /// Skip Canny and Hough of the gray bird's-eye frame (the lanes use the colour features).
    #[arg(long)]
    pub no_edges: bool,
    /// Fail (non-zero exit; in a batch, the drive) when any frame failed, and on IMU gaps
    /// instead of holding the last attitude.
    #[arg(long)]
    pub strict: bool,
}

impl DriveFlags {
    /// These flags as drive options (no input yet; every other option at its default).
    pub fn options(&self) -> DriveOptions {
        DriveOptions {
            input: DriveInput::Files(Vec::new()),
            road: self.road,
            size: self.size,
            metres_per_pixel: self.metres_per_pixel,
            blur: self.blur,
            imu_to_camera_deg: self.imu_to_camera,
            fps: self.fps,
            half_width_m: self.half_width,
            front_offset_m: self.front_offset,
            start: self.start,
            frames: self.frames,
            every: self.every,
            edges: !self.no_edges,
            strict: self.strict,
            ..DriveOptions::default()
        }
    }
}

fn parse_road(s: &str) -> std::result::Result<RoadRect, String> {
    let [x0, x1, y0, y1] = parse_quad(s)?;
    Ok(RoadRect { x0, x1, y0, y1 })
}

fn parse_triple(s: &str) -> std::result::Result<[f64; 3], String> {
    parse_numbers::<3>(s)
}

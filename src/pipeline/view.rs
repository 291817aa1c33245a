//! Which bird's-eye homography a run uses: the one given, or the metric view of a camera file
//! that holds a pose (from `calibrate vanishing`), or the built-in scene's.

use crate::camera::CameraFile;
use crate::error::{Error, Result};
use crate::scene::pose::{to_rows, RoadCamera, RoadRect};

/// The pose fields a camera file needs for a metric bird's-eye view.
pub const POSE_FIELDS: [&str; 4] = ["roll_deg", "tilt_deg", "pan_deg", "height_m"];

/// The road camera of a camera file, `None` when it holds no pose field at all (a
/// checkerboard-only calibration); a file with some pose fields but not all is an error naming
/// the missing one.
pub fn posed_camera(file: &CameraFile) -> Result<Option<RoadCamera>> {
    if POSE_FIELDS.iter().all(|k| !file.extra.contains_key(*k)) {
        return Ok(None);
    }
    RoadCamera::from_camera_file(file).map(Some)
}

/// The homography of a run: `given` if any; else the metric view of `road` from a posed
/// camera file at `size`; otherwise an error that says what is missing.
pub fn birds_eye_homography(
    given: Option<[[f64; 3]; 3]>,
    camera: Option<&CameraFile>,
    road: RoadRect,
    size: Option<[u32; 2]>,
) -> Result<[[f64; 3]; 3]> {
    if let Some(h) = given {
        return Ok(h);
    }
    let Some(file) = camera else {
        return Err(Error::param(
            "homography",
            "give --homography H.json, --src x,y x,y x,y x,y --dst x,y x,y x,y x,y, or --camera \
             camera.json with a pose (`birdseye calibrate vanishing --auto FOOTAGE --hfov-deg \
             DEG -o camera.json` makes one from the footage itself)",
        ));
    };
    let Some(camera) = posed_camera(file)? else {
        return Err(Error::param(
            "camera",
            "the metric bird's-eye view needs the camera's pose (roll_deg, tilt_deg, pan_deg, height_m: run `birdseye calibrate vanishing`), or give --homography / --src --dst",
        ));
    };
    let [w, h] = size.or(file.image_size).ok_or_else(|| {
        Error::param(
            "size",
            "give the bird's-eye size (the camera file has no image_size)",
        )
    })?;
    Ok(to_rows(&camera.birds_eye_homography(road, w, h)?))
}

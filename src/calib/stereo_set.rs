//! Stereo calibration of a set of photo pairs, the twin of `dataset::calibrate_detections` for
//! one camera: pairs both of whose boards were found, each camera's lens (given, or calibrated
//! from all of its own views), then `stereo_calibrate` and `stereo_rectify`.

use std::path::PathBuf;

use super::dataset::{set_image_size, ImageDetection, SIZE_SLACK};
use super::intrinsics::{calibrate_camera, Options, View};
use super::stereo::{stereo_calibrate, stereo_rectify, Rectification, StereoCalibration};
use super::{CalibError, Pattern, Result};
use crate::camera::Lens;

/// Where each camera's lens comes from.
#[derive(Clone, Debug)]
pub enum StereoLenses {
    /// From camera files (path, lens, the file's image size if it has one), kept fixed unless
    /// `refine_intrinsics`.
    Given([(PathBuf, Lens, Option<[u32; 2]>); 2]),
    /// Each camera calibrated from all of its own views with these options.
    Calibrate(Options),
}

/// The result, with what was used and why the rest was not.
#[derive(Clone, Debug)]
pub struct StereoSet {
    pub stereo: StereoCalibration,
    pub rectification: Rectification,
    pub image_size: [u32; 2],
    /// Photos of a slightly different size used as crop-equivalent.
    pub size_adjusted: Vec<String>,
    pub pairs_used: usize,
    /// `(left, right, reason)` of each pair left out.
    pub rejected: Vec<(PathBuf, PathBuf, String)>,
    /// Each camera's RMS when it was calibrated here.
    pub camera_rms: Option<[f64; 2]>,
}

#[allow(clippy::too_many_arguments)]
pub fn calibrate_stereo_detections(
    left: &[ImageDetection],
    right: &[ImageDetection],
    pattern: Pattern,
    square: f64,
    lenses: &StereoLenses,
    refine_intrinsics: bool,
    alpha: f64,
) -> Result<StereoSet> {
    if left.len() != right.len() {
        return Err(CalibError::StereoListLength {
            left: left.len(),
            right: right.len(),
        });
    }
    let sizes: Vec<(String, [u32; 2])> = left
        .iter()
        .chain(right)
        .map(|d| (d.name(), d.size))
        .collect();
    let (size, size_adjusted) = set_image_size(&sizes)?;
    let object = pattern.object_points(square);
    let view = |c: &Vec<[f64; 2]>| View {
        object: object.clone(),
        image: c.clone(),
    };
    let (mut lv, mut rv, mut rejected) = (Vec::new(), Vec::new(), Vec::new());
    for (l, r) in left.iter().zip(right) {
        match (&l.corners, &r.corners) {
            (Ok(cl), Ok(cr)) => {
                lv.push(view(cl));
                rv.push(view(cr));
            }
            (Err(e), _) => rejected.push((l.path.clone(), r.path.clone(), format!("left: {e}"))),
            (_, Err(e)) => rejected.push((l.path.clone(), r.path.clone(), format!("right: {e}"))),
        }
    }
    if lv.len() < 3 {
        return Err(CalibError::TooFewViews {
            usable: lv.len(),
            needed: 3,
        });
    }
    let (left_lens, right_lens, camera_rms) = match lenses {
        StereoLenses::Given(given) => {
            for (path, _, file_size) in given {
                if let Some(cs) = file_size {
                    if cs[0].abs_diff(size[0]) > SIZE_SLACK || cs[1].abs_diff(size[1]) > SIZE_SLACK
                    {
                        return Err(CalibError::File {
                            path: path.display().to_string(),
                            field: "image_size".into(),
                            reason: format!(
                                "{}x{} but the photos are {}x{}",
                                cs[0], cs[1], size[0], size[1]
                            ),
                        });
                    }
                }
            }
            (given[0].1, given[1].1, None)
        }
        StereoLenses::Calibrate(opts) => {
            let own = |d: &[ImageDetection]| -> Vec<View> {
                d.iter()
                    .filter_map(|x| x.corners.as_ref().ok().map(view))
                    .collect()
            };
            let cl = calibrate_camera(&own(left), size, opts)?;
            let cr = calibrate_camera(&own(right), size, opts)?;
            (cl.lens, cr.lens, Some([cl.rms, cr.rms]))
        }
    };
    let stereo = stereo_calibrate(&lv, &rv, &left_lens, &right_lens, size, !refine_intrinsics)?;
    let rectification = stereo_rectify(&stereo, alpha)?;
    Ok(StereoSet {
        stereo,
        rectification,
        image_size: size,
        size_adjusted,
        pairs_used: lv.len(),
        rejected,
        camera_rms,
    })
}

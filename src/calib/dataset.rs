//! A set of chessboard photos: detection of each (rejections kept with their reason), the
//! set's image size, and calibration from the views found.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::chessboard::{find_chessboard, ChessboardConfig};
use super::intrinsics::{
    calibrate_camera, view_distance, Calibration, Options, View, DUPLICATE_VIEW_RMS_PX,
};
use super::{CalibError, Pattern, Result};
use crate::frame::Gray8;

/// Images whose width and height differ from the set's by at most this many pixels are taken
/// as the same camera: the Udacity set holds two 1281x721 photos among 1280x720 ones. Pixel
/// coordinates count from the top-left pixel, so an extra (or missing) last row or column does
/// not move any corner: such an image is crop-equivalent to the set's size.
pub const SIZE_SLACK: u32 = 2;

#[derive(Clone, Debug)]
pub struct ImageDetection {
    pub path: PathBuf,
    pub size: [u32; 2],
    /// The ordered, refined corners, or why the image was rejected.
    pub corners: std::result::Result<Vec<[f64; 2]>, String>,
}

impl ImageDetection {
    pub fn name(&self) -> String {
        self.path.display().to_string()
    }
}

/// Loads one photo and finds the pattern in it.
pub fn detect_image(
    path: &Path,
    pattern: Pattern,
    params: &ChessboardConfig,
) -> crate::Result<ImageDetection> {
    let img = Gray8::load(path)?;
    let corners = find_chessboard(&img, pattern, params).map_err(|r| r.to_string());
    Ok(ImageDetection {
        path: path.to_path_buf(),
        size: [img.width, img.height],
        corners,
    })
}

/// Detects the pattern in every photo (in parallel when `parallel`), calling `tick` after each.
pub fn detect_images(
    paths: &[PathBuf],
    pattern: Pattern,
    params: &ChessboardConfig,
    parallel: bool,
    tick: &(dyn Fn() + Sync),
) -> crate::Result<Vec<ImageDetection>> {
    let one = |p: &PathBuf| {
        let r = detect_image(p, pattern, params);
        tick();
        r
    };
    if parallel {
        paths.par_iter().map(one).collect()
    } else {
        paths.iter().map(one).collect()
    }
}

/// The set's image size: the most common one. Sizes within [`SIZE_SLACK`] of it are accepted
/// (and returned in the second list, to be reported); any other size is an error naming the
/// image.
pub fn set_image_size(images: &[(String, [u32; 2])]) -> Result<([u32; 2], Vec<String>)> {
    let mut counts: Vec<([u32; 2], usize)> = Vec::new();
    for (_, s) in images {
        match counts.iter_mut().find(|(c, _)| c == s) {
            Some(e) => e.1 += 1,
            None => counts.push((*s, 1)),
        }
    }
    let Some(&(size, _)) = counts.iter().max_by(|a, b| {
        a.1.cmp(&b.1)
            .then((b.0[0] * b.0[1]).cmp(&(a.0[0] * a.0[1])))
    }) else {
        return Err(CalibError::TooFewViews {
            usable: 0,
            needed: 3,
        });
    };
    let mut near = Vec::new();
    for (name, s) in images {
        if *s == size {
            continue;
        }
        if s[0].abs_diff(size[0]) <= SIZE_SLACK && s[1].abs_diff(size[1]) <= SIZE_SLACK {
            near.push(format!("{name} ({}x{})", s[0], s[1]));
        } else {
            return Err(CalibError::ImageSize {
                image: name.clone(),
                width: s[0],
                height: s[1],
                expected_width: size[0],
                expected_height: size[1],
            });
        }
    }
    Ok((size, near))
}

/// Calibration of a photo set with the bookkeeping a summary needs.
#[derive(Clone, Debug)]
pub struct SetCalibration {
    pub calibration: Calibration,
    /// Paths of the views used, in the order of `calibration.poses`.
    pub used: Vec<PathBuf>,
    pub rejected: Vec<(PathBuf, String)>,
    /// Images a pixel or two off the set's size, used as crop-equivalent.
    pub size_adjusted: Vec<String>,
}

/// Calibrates from detections; rejects mixed sizes and fewer than three usable views.
pub fn calibrate_detections(
    detections: &[ImageDetection],
    pattern: Pattern,
    square: f64,
    opts: &Options,
) -> Result<SetCalibration> {
    if !(square > 0.0 && square.is_finite()) {
        return Err(CalibError::Parameter {
            name: "square",
            reason: format!("{square}: must be a positive length"),
        });
    }
    let sizes: Vec<(String, [u32; 2])> = detections.iter().map(|d| (d.name(), d.size)).collect();
    let (image_size, size_adjusted) = set_image_size(&sizes)?;
    let object = pattern.object_points(square);
    let mut views = Vec::new();
    let mut used = Vec::new();
    let mut rejected = Vec::new();
    let mut duplicates = Vec::new();
    for d in detections {
        match &d.corners {
            Ok(c) => {
                let view = View {
                    object: object.clone(),
                    image: c.clone(),
                };
                let same = views
                    .iter()
                    .zip(&used)
                    .find_map(|(v, p): (&View, &PathBuf)| {
                        view_distance(v, &view)
                            .filter(|&r| r < DUPLICATE_VIEW_RMS_PX)
                            .map(|r| (p.clone(), r))
                    });
                if let Some((first, rms)) = same {
                    let reason = format!(
                        "same view as {} (corners {rms:.3} px apart RMS): a duplicate adds no constraint",
                        first.display()
                    );
                    duplicates.push(format!("{}: {reason}", d.name()));
                    rejected.push((d.path.clone(), reason));
                    continue;
                }
                views.push(view);
                used.push(d.path.clone());
            }
            Err(reason) => rejected.push((d.path.clone(), reason.clone())),
        }
    }
    if views.len() < 3 && !duplicates.is_empty() {
        return Err(CalibError::Degenerate(format!(
            "only {} distinct view(s), calibration needs at least 3; duplicates rejected: {}",
            views.len(),
            duplicates.join("; ")
        )));
    }
    if views.len() < 3 {
        return Err(CalibError::TooFewViews {
            usable: views.len(),
            needed: 3,
        });
    }
    let calibration = calibrate_camera(&views, image_size, opts)?;
    Ok(SetCalibration {
        calibration,
        used,
        rejected,
        size_adjusted,
    })
}

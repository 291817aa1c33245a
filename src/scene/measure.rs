//! Measurements on the road for a lane departure warning system (Xu & Wang 2012, eqs. 19, 20).
//!
//! Inputs are recorded (distorted) pixels; they are undistorted with the camera's lens first.
//! The car's centre line is `lateral_offset` metres to the *left* of the camera (a camera
//! mounted right of the car's centre has a positive offset), at road X = -lateral_offset.

use serde::{Deserialize, Serialize};

use super::pose::RoadCamera;
use super::{finite, SceneError};
use crate::error::Result;

/// Which side of the car a marking is on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Left,
    Right,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LaneDeparture {
    /// Distance from the car's side to the marking, metres (negative: the car is over it).
    pub distance_m: f64,
    /// Distance from the car's centre line to the marking, metres.
    pub centre_distance_m: f64,
    pub side: Side,
    /// The marking as the road line A X + B Y + C = 0 (A² + B² = 1).
    pub road_line: [f64; 3],
}

/// Lane departure (eq. 19) from two recorded pixels on a lane marking's inner edge.
pub fn lane_departure(
    cam: &RoadCamera,
    p1: (f64, f64),
    p2: (f64, f64),
    half_width: f64,
    lateral_offset: f64,
) -> Result<LaneDeparture> {
    finite("half width", half_width)?;
    finite("lateral offset", lateral_offset)?;
    if half_width < 0.0 {
        return Err(SceneError::param("half width", "must not be negative").into());
    }
    let (x1, y1) = cam.unproject(p1.0, p1.1)?;
    let (x2, y2) = cam.unproject(p2.0, p2.1)?;
    // Line through the two road points: A X + B Y + C = 0.
    let (a, b) = (y2 - y1, x1 - x2);
    let n = a.hypot(b);
    if n < 1e-9 {
        return Err(
            SceneError::param("lane points", "the two points map to the same road point").into(),
        );
    }
    let (a, b) = (a / n, b / n);
    let c = -(a * x1 + b * y1);
    // Distance from the car's centre foot point (-offset, 0) to the line.
    let signed = a * -lateral_offset + c;
    let centre = signed.abs();
    // Side: where the line crosses Y = 0 relative to the car's centre (when it is not
    // parallel to the X axis, which a lane marking never is).
    let x_at_0 = if a.abs() > 1e-12 {
        -c / a
    } else {
        f64::INFINITY
    };
    let side = if x_at_0 < -lateral_offset {
        Side::Left
    } else {
        Side::Right
    };
    Ok(LaneDeparture {
        distance_m: centre - half_width,
        centre_distance_m: centre,
        side,
        road_line: [a, b, c],
    })
}

/// Lane departure from a lane fit `x = a v² + b v + c` (image column as a function of the
/// row, the form the lane pipeline fits) evaluated at two rows.
pub fn lane_departure_from_fit(
    cam: &RoadCamera,
    fit: [f64; 3],
    rows: (f64, f64),
    half_width: f64,
    lateral_offset: f64,
) -> Result<LaneDeparture> {
    let x = |v: f64| fit[0] * v * v + fit[1] * v + fit[2];
    lane_departure(
        cam,
        (x(rows.0), rows.0),
        (x(rows.1), rows.1),
        half_width,
        lateral_offset,
    )
}

/// Lane departure from a lane fitted in a bird's-eye image (`x = a y² + b y + c` in that
/// image's pixels, the form the usual lane pipeline fits), given the road rectangle and size the
/// bird's-eye image covers (see [`RoadCamera::birds_eye_homography`]). The marking's lateral
/// position is taken at the car (road Y = 0, the fit extended down to it), so a curved lane
/// gives the distance where the car is; `road_line` is the tangent there.
pub fn lane_departure_from_birds_eye_fit(
    rect: super::pose::RoadRect,
    size: (u32, u32),
    fit: [f64; 3],
    half_width: f64,
    lateral_offset: f64,
) -> Result<LaneDeparture> {
    rect.validate()?;
    crate::frame::check_size(size.0, size.1)?;
    for v in fit {
        finite("lane fit", v)?;
    }
    finite("half width", half_width)?;
    finite("lateral offset", lateral_offset)?;
    if half_width < 0.0 {
        return Err(SceneError::param("half width", "must not be negative").into());
    }
    let sx = (rect.x1 - rect.x0) / size.0 as f64;
    let sy = (rect.y1 - rect.y0) / size.1 as f64;
    // Bird's-eye row of road Y = 0, and the fit's column and slope there.
    let j = rect.y1 / sy - 0.5;
    let i = fit[0] * j * j + fit[1] * j + fit[2];
    let di_dj = 2.0 * fit[0] * j + fit[1];
    let x = rect.x0 + (i + 0.5) * sx;
    // dX/dY = (di/dj) sx / (-sy): the tangent's direction on the road.
    let (tx, ty) = (-di_dj * sx / sy, 1.0);
    let n = tx.hypot(ty);
    let (a, b) = (ty / n, -tx / n);
    let c = -(a * x);
    let centre = (a * -lateral_offset + c).abs();
    Ok(LaneDeparture {
        distance_m: centre - half_width,
        centre_distance_m: centre,
        side: if x < -lateral_offset {
            Side::Left
        } else {
            Side::Right
        },
        road_line: [a, b, c],
    })
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VehicleDistance {
    /// From the host car's front to the vehicle ahead, metres.
    pub distance_m: f64,
    /// The road point taken for the vehicle's rear (X, Y), metres.
    pub road_point: [f64; 2],
}

/// Distance to the vehicle ahead (eq. 20) from its bounding box (x, y, w, h) in recorded pixels
/// and the camera-to-front-bumper distance: `sqrt(Xv² + Yv²) - d` for the road point (Xv, Yv)
/// under the box's bottom edge.
///
/// A rolled camera tilts the vehicle's rear edge in the image, so the box's bottom row touches
/// only its lower rear corner; the bottom corner on the other side then lies *below* the real
/// edge. Of the bottom-left, bottom-centre and bottom-right points the farthest one on the road
/// is the real contact, so Yv is taken from it (Xv from the bottom centre).
pub fn vehicle_distance(
    cam: &RoadCamera,
    bbox: [f64; 4],
    front_offset: f64,
) -> Result<VehicleDistance> {
    for v in bbox {
        finite("vehicle box", v)?;
    }
    finite("front offset", front_offset)?;
    let [x, y, w, h] = bbox;
    if w <= 0.0 || h <= 0.0 {
        return Err(SceneError::param("vehicle box", "width and height must be positive").into());
    }
    if front_offset < 0.0 {
        return Err(SceneError::param("front offset", "must not be negative").into());
    }
    let bottom = y + h;
    let (xc, yc) = cam.unproject(x + 0.5 * w, bottom)?;
    let mut yv = yc;
    for u in [x, x + w] {
        if let Ok((_, yy)) = cam.unproject(u, bottom) {
            yv = yv.max(yy);
        }
    }
    let d = xc.hypot(yv) - front_offset;
    Ok(VehicleDistance {
        distance_m: d,
        road_point: [xc, yv],
    })
}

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
    let distance_m = centre - half_width;
    finite_result("lane departure distance", distance_m, cam)?;
    Ok(LaneDeparture {
        distance_m,
        centre_distance_m: centre,
        side,
        road_line: [a, b, c],
    })
}

/// A measurement that overflowed (an absurd camera height like 1e308 m) is an error, not a
/// `null` in the JSON.
fn finite_result(quantity: &'static str, value: f64, cam: &RoadCamera) -> Result<()> {
    if value.is_finite() {
        return Ok(());
    }
    Err(SceneError::NotFinite {
        quantity,
        value,
        camera: format!(
            "height {} m, roll/tilt/pan {:?} deg",
            cam.pose.height,
            cam.pose.degrees()
        ),
    }
    .into())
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
    finite_result("vehicle distance", d, cam)?;
    Ok(VehicleDistance {
        distance_m: d,
        road_point: [xc, yv],
    })
}

/// The bounding box (x0, y0, x1, y1), recorded pixels, of a vehicle's rear face: the vertical
/// rectangle at road Y = `p[2]` from X = `p[0]` to `p[1]`, Z = 0 to `p[3]`.
fn rear_face_box(cam: &RoadCamera, p: &[f64; 4]) -> Option<[f64; 4]> {
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for (x, z) in [(p[0], 0.0), (p[1], 0.0), (p[0], p[3]), (p[1], p[3])] {
        let (u, v) = cam.project(nalgebra::Vector3::new(x, p[2], z)).ok()?;
        b = [b[0].min(u), b[1].min(v), b[2].max(u), b[3].max(v)];
    }
    Some(b)
}

/// Distance to the vehicle ahead from the bounding box (x, y, w, h) of its **rear face**
/// (recorded pixels), exact for a rolled camera: the box's four sides are four equations in
/// the rear face's four unknowns (its left and right X, its road Y and its top), solved by
/// Newton's method from the [`vehicle_distance`] estimate. No corner is picked by a maximum,
/// so box noise is not amplified: the distance's noise is that of the box's bottom row, as for
/// the plain bottom-centre rule, without its bias of half the rear edge's tilt. Falls back to
/// [`vehicle_distance`] when the fit does not converge (a box no rear face has).
pub fn vehicle_distance_rear_face(
    cam: &RoadCamera,
    bbox: [f64; 4],
    front_offset: f64,
) -> Result<VehicleDistance> {
    let start = vehicle_distance(cam, bbox, front_offset)?;
    let [x, y, w, h] = bbox;
    let target = [x, y, x + w, y + h];
    let yv = start.road_point[1];
    let (xl, _) = cam.unproject(x, y + h)?;
    let (xr, _) = cam.unproject(x + w, y + h)?;
    // The top: where the ray through the box's top centre crosses the plane Y = yv.
    let (ui, vi) = cam.lens.undistort_pixel(x + 0.5 * w, y);
    let ray = cam.ray_ideal(ui, vi);
    let top = if ray.y > 1e-12 {
        (cam.pose.height + yv / ray.y * ray.z).max(0.1)
    } else {
        1.0
    };
    let mut p = [xl, xr, yv, top];
    let residual = |p: &[f64; 4]| -> Option<nalgebra::Vector4<f64>> {
        let b = rear_face_box(cam, p)?;
        Some(nalgebra::Vector4::new(
            b[0] - target[0],
            b[1] - target[1],
            b[2] - target[2],
            b[3] - target[3],
        ))
    };
    let mut converged = false;
    for _ in 0..30 {
        let Some(r) = residual(&p) else { break };
        if r.amax() < 1e-9 {
            converged = true;
            break;
        }
        let mut jac = nalgebra::Matrix4::zeros();
        for (k, pk) in p.iter().enumerate() {
            let step = 1e-6 * pk.abs().max(1.0);
            let mut q = p;
            q[k] += step;
            let Some(rq) = residual(&q) else { break };
            jac.set_column(k, &((rq - r) / step));
        }
        let Some(delta) = jac.lu().solve(&(-r)) else {
            break;
        };
        // Halve the step until the box stays in front of the camera.
        let mut t = 1.0;
        let mut next = p;
        while t > 1e-3 {
            next = [
                p[0] + t * delta[0],
                p[1] + t * delta[1],
                p[2] + t * delta[2],
                p[3] + t * delta[3],
            ];
            if next[2] > 0.0 && residual(&next).is_some() {
                break;
            }
            t *= 0.5;
        }
        p = next;
    }
    if !converged || p[2] <= 0.0 || p[1] <= p[0] {
        return Ok(start);
    }
    let xc = 0.5 * (p[0] + p[1]);
    let d = xc.hypot(p[2]) - front_offset;
    finite_result("vehicle distance", d, cam)?;
    Ok(VehicleDistance {
        distance_m: d,
        road_point: [xc, p[2]],
    })
}

/// The plain rule for comparison: the road point under the box's bottom centre.
pub fn vehicle_distance_bottom_centre(
    cam: &RoadCamera,
    bbox: [f64; 4],
    front_offset: f64,
) -> Result<VehicleDistance> {
    vehicle_distance(cam, bbox, front_offset)?;
    let [x, y, w, h] = bbox;
    let (xc, yc) = cam.unproject(x + 0.5 * w, y + h)?;
    let d = xc.hypot(yc) - front_offset;
    finite_result("vehicle distance", d, cam)?;
    Ok(VehicleDistance {
        distance_m: d,
        road_point: [xc, yc],
    })
}

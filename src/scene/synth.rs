//! Synthetic road scenes with ground truth: a ray-cast renderer for a given camera (K,
//! distortion, roll/tilt/pan, height, resolution) that draws textured, noisy asphalt, solid
//! and dashed markings at known lateral positions (optionally on a curve), vertical poles and a
//! box-shaped vehicle ahead, plus the truth the tests and users check against.
//!
//! Each recorded pixel is supersampled (`supersample²` rays on a regular grid inside the pixel);
//! the rays come from undistorting the pixel's corners (bilinear inside the pixel, where the
//! distortion map is smooth), so lens distortion is applied exactly as a real lens records it.

use std::path::Path;

use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::pose::{to_rows, Pose, RoadCamera};
use super::rng::{hash2, Rng};
use super::vanishing::Segment;
use super::SceneError;
use crate::error::{Error, Result};
use crate::frame::{check_size, Rgba8};

/// A lane marking, parallel to the road (to its curve when the road curves).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Marking {
    /// Lateral position of the marking's centre, metres (road X at the car).
    pub x: f64,
    pub width: f64,
    /// `[dash length, gap length]` in metres, or `None` for a solid line.
    pub dash: Option<[f64; 2]>,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pole {
    pub x: f64,
    pub y: f64,
    pub radius: f64,
    pub height: f64,
}

/// A box-shaped vehicle ahead, its rear face at Y = `distance`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Vehicle {
    /// Lateral position of its centre, metres.
    pub x: f64,
    /// Road Y of its rear face, metres.
    pub distance: f64,
    pub width: f64,
    pub height: f64,
    pub length: f64,
    pub color: [u8; 3],
}

/// What is on the road.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    pub markings: Vec<Marking>,
    pub poles: Vec<Pole>,
    pub vehicle: Option<Vehicle>,
    /// Road curvature (1/m): the lane is displaced laterally by `curvature * Y² / 2`.
    pub curvature: f64,
    /// Seed of the asphalt texture.
    pub texture_seed: u64,
    /// Distance the car has travelled along the lane, metres: in a sequence it moves the dashes
    /// and the asphalt texture under the car (0 for a single frame).
    #[serde(default)]
    pub travelled: f64,
}

impl Scene {
    /// A three-lane road: solid left edge, dashed right boundary, solid far-right edge; poles on
    /// both sides every 8 m (staggered); a car 20 m ahead in the lane.
    pub fn highway() -> Self {
        let mut poles = Vec::new();
        for k in 1..=15 {
            let y = 8.0 * k as f64;
            poles.push(Pole {
                x: -4.5,
                y,
                radius: 0.08,
                height: 6.0,
            });
            poles.push(Pole {
                x: 8.0,
                y: y + 4.0,
                radius: 0.08,
                height: 6.0,
            });
        }
        Self {
            markings: vec![
                Marking {
                    x: -1.8,
                    width: 0.15,
                    dash: None,
                },
                Marking {
                    x: 1.8,
                    width: 0.15,
                    dash: Some([3.0, 6.0]),
                },
                Marking {
                    x: 5.4,
                    width: 0.15,
                    dash: None,
                },
            ],
            poles,
            vehicle: Some(Vehicle {
                x: 0.0,
                distance: 20.0,
                width: 1.8,
                height: 1.5,
                length: 4.5,
                color: [150, 30, 35],
            }),
            curvature: 0.0,
            texture_seed: 7,
            travelled: 0.0,
        }
    }

    /// The same scene with no poles (a highway with no vertical structure but the vehicle).
    pub fn without_poles(mut self) -> Self {
        self.poles.clear();
        self
    }

    pub fn validate(&self) -> Result<()> {
        let bad =
            |what: &'static str, why: &str| Err(SceneError::param(what, why.to_string()).into());
        if !self.curvature.is_finite() {
            return bad("curvature", "not finite");
        }
        if !self.travelled.is_finite() {
            return bad("travelled distance", "not finite");
        }
        for m in &self.markings {
            if !(m.x.is_finite() && m.width.is_finite() && m.width > 0.0) {
                return bad("marking", "needs a finite position and a positive width");
            }
            if let Some([d, g]) = m.dash {
                if !(d.is_finite() && g.is_finite() && d > 0.0 && g >= 0.0) {
                    return bad("marking dash", "needs dash > 0 and gap >= 0");
                }
            }
        }
        for p in &self.poles {
            if ![p.x, p.y, p.radius, p.height].iter().all(|v| v.is_finite())
                || p.radius <= 0.0
                || p.height <= 0.0
            {
                return bad(
                    "pole",
                    "needs finite values and a positive radius and height",
                );
            }
        }
        if let Some(v) = &self.vehicle {
            if ![v.x, v.distance, v.width, v.height, v.length]
                .iter()
                .all(|a| a.is_finite())
                || v.width <= 0.0
                || v.height <= 0.0
                || v.length <= 0.0
                || v.distance <= 0.0
            {
                return bad(
                    "vehicle",
                    "needs finite values, positive sizes and a positive distance",
                );
            }
        }
        Ok(())
    }

    /// Lateral shift of the lane at distance Y.
    #[inline]
    pub fn lane_shift(&self, y: f64) -> f64 {
        0.5 * self.curvature * y * y
    }
}

/// How to render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderConfig {
    pub width: u32,
    pub height: u32,
    /// Rays per pixel along each axis (1 = no anti-aliasing).
    pub supersample: u32,
    /// Standard deviation of the per-pixel sensor noise, grey levels.
    pub noise_sigma: f64,
    pub noise_seed: u64,
}

impl RenderConfig {
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            supersample: 3,
            noise_sigma: 3.0,
            noise_seed: 1,
        }
    }
}

const ASPHALT: f64 = 88.0;
const PAINT: [f64; 3] = [225.0, 225.0, 218.0];
const POLE: [f64; 3] = [120.0, 124.0, 130.0];

/// The undistorted normalized coordinates of every pixel corner (u - 0.5 .. u + 0.5) of a
/// lens's image: where every ray of a render starts. They depend on the lens and the image size
/// alone, so a camera that only moves (the built-in drive pitching and rolling on its mount)
/// computes them once: done per frame, inverting the distortion at the 923,521 corners of a
/// 1280x720 frame was a quarter of the built-in `run`'s CPU time (`perf record`, 20 frames).
#[derive(Clone)]
pub struct PixelCorners {
    lens: crate::camera::Lens,
    width: u32,
    height: u32,
    /// Row-major, (width + 1) x (height + 1).
    corners: Vec<(f64, f64)>,
}

impl std::fmt::Debug for PixelCorners {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PixelCorners")
            .field("lens", &self.lens)
            .field("width", &self.width)
            .field("height", &self.height)
            .finish_non_exhaustive()
    }
}

impl PixelCorners {
    pub fn new(lens: &crate::camera::Lens, width: u32, height: u32) -> Result<Self> {
        check_size(width, height)?;
        let (w, h) = (width as usize, height as usize);
        let l = *lens;
        let corners = (0..=h)
            .into_par_iter()
            .flat_map_iter(|j| {
                let mut prev: Option<(f64, f64)> = None;
                (0..=w).map(move |i| {
                    let (u, v) = (i as f64 - 0.5, j as f64 - 0.5);
                    let yd = (v - l.cy()) / l.fy();
                    let xd = (u - l.cx() - l.skew() * yd) / l.fx();
                    let p = undistort_from(&l.dist, xd, yd, prev);
                    prev = Some(p);
                    p
                })
            })
            .collect();
        Ok(Self {
            lens: l,
            width,
            height,
            corners,
        })
    }

    /// Whether these are the corners of `lens` at `width` x `height`.
    pub fn fits(&self, lens: &crate::camera::Lens, width: u32, height: u32) -> bool {
        self.lens == *lens && self.width == width && self.height == height
    }
}

/// Renders the scene as the camera records it (distorted, noisy), RGBA.
pub fn render(cam: &RoadCamera, scene: &Scene, params: &RenderConfig) -> Result<Rgba8> {
    check_render(scene, params)?;
    let corners = PixelCorners::new(&cam.lens, params.width, params.height)?;
    render_impl(cam, scene, params, true, &corners)
}

/// [`render`] from pixel corners computed before, for this camera's lens and the render's size
/// (the same bytes as `render`); other corners are an error.
pub fn render_with_corners(
    cam: &RoadCamera,
    scene: &Scene,
    params: &RenderConfig,
    corners: &PixelCorners,
) -> Result<Rgba8> {
    check_render(scene, params)?;
    if !corners.fits(&cam.lens, params.width, params.height) {
        return Err(Error::param(
            "pixel corners",
            "were computed for another lens or image size than the render's",
        ));
    }
    render_impl(cam, scene, params, true, corners)
}

fn check_render(scene: &Scene, params: &RenderConfig) -> Result<()> {
    check_size(params.width, params.height)?;
    scene.validate()?;
    if params.supersample == 0 || params.supersample > 16 {
        return Err(Error::param("supersample", "must be 1 to 16"));
    }
    if !(params.noise_sigma.is_finite() && params.noise_sigma >= 0.0) {
        return Err(Error::param("noise sigma", "must be finite and >= 0"));
    }
    Ok(())
}

/// Renders with the corners of `cam.lens` at the render's size (checked by the callers).
fn render_impl(
    cam: &RoadCamera,
    scene: &Scene,
    params: &RenderConfig,
    cull: bool,
    corners: &PixelCorners,
) -> Result<Rgba8> {
    let (w, h) = (params.width as usize, params.height as usize);
    let corners = &corners.corners;
    let rt = cam.rotation.transpose();
    let mut boxes = object_boxes(cam, scene);
    if !cull {
        for b in boxes.iter_mut() {
            (b.u0, b.u1, b.v0, b.v1) = (
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
            );
        }
    }
    let ss = params.supersample as usize;
    let inv = 1.0 / (ss * ss) as f64;
    let mut data = vec![0u8; 4 * w * h];
    data.par_chunks_mut(4 * w).enumerate().for_each(|(j, row)| {
        // Objects whose image box meets this row; per pixel only those whose columns do too.
        let row_objects: Vec<&ObjectBox> = boxes
            .iter()
            .filter(|b| b.v0 <= j as f64 && j as f64 <= b.v1)
            .collect();
        let mut here: Vec<Object> = Vec::with_capacity(row_objects.len());
        let mut rng = Rng::new(
            params
                .noise_seed
                .wrapping_mul(0x1000_0001)
                .wrapping_add(j as u64),
        );
        for i in 0..w {
            let c00 = corners[j * (w + 1) + i];
            let c10 = corners[j * (w + 1) + i + 1];
            let c01 = corners[(j + 1) * (w + 1) + i];
            let c11 = corners[(j + 1) * (w + 1) + i + 1];
            here.clear();
            here.extend(
                row_objects
                    .iter()
                    .filter(|b| b.u0 <= i as f64 && i as f64 <= b.u1)
                    .map(|b| b.object),
            );
            let mut acc = [0.0f64; 3];
            for sy in 0..ss {
                let fy = (sy as f64 + 0.5) / ss as f64;
                for sx in 0..ss {
                    let fx = (sx as f64 + 0.5) / ss as f64;
                    let x = (1.0 - fy) * ((1.0 - fx) * c00.0 + fx * c10.0)
                        + fy * ((1.0 - fx) * c01.0 + fx * c11.0);
                    let y = (1.0 - fy) * ((1.0 - fx) * c00.1 + fx * c10.1)
                        + fy * ((1.0 - fx) * c01.1 + fx * c11.1);
                    let d = rt * Vector3::new(x, y, 1.0);
                    let c = shade(scene, &here, cam.pose.height, &d);
                    acc[0] += c[0];
                    acc[1] += c[1];
                    acc[2] += c[2];
                }
            }
            let px = &mut row[4 * i..4 * i + 4];
            let noise = if params.noise_sigma > 0.0 {
                let (a, b) = rng.normal_pair();
                let (c, _) = rng.normal_pair();
                [a, b, c].map(|n| params.noise_sigma * n)
            } else {
                [0.0; 3]
            };
            for k in 0..3 {
                px[k] = (acc[k] * inv + noise[k]).round().clamp(0.0, 255.0) as u8;
            }
            px[3] = 255;
        }
    });
    Rgba8::from_vec(params.width, params.height, data)
}

/// Inverts the distortion by Newton's method started from a neighbour's solution (2 or 3
/// steps instead of the 20 fixed-point ones), falling back to the fixed point when it fails.
fn undistort_from(
    d: &crate::camera::Distortion,
    xd: f64,
    yd: f64,
    start: Option<(f64, f64)>,
) -> (f64, f64) {
    if d.is_zero() {
        return (xd, yd);
    }
    let (mut x, mut y) = start.unwrap_or((xd, yd));
    for _ in 0..8 {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
        let dr = d.k1 + r2 * (2.0 * d.k2 + 3.0 * r2 * d.k3);
        let (fx, fy) = d.distort(x, y);
        let (ex, ey) = (fx - xd, fy - yd);
        if ex.abs() < 1e-13 && ey.abs() < 1e-13 {
            return (x, y);
        }
        let a = radial + 2.0 * x * x * dr + 2.0 * d.p1 * y + 6.0 * d.p2 * x;
        let b = 2.0 * x * y * dr + 2.0 * d.p1 * x + 2.0 * d.p2 * y;
        let c = b;
        let e = radial + 2.0 * y * y * dr + 6.0 * d.p1 * y + 2.0 * d.p2 * x;
        let det = a * e - b * c;
        if det.abs() < 1e-12 || !det.is_finite() {
            break;
        }
        x -= (e * ex - b * ey) / det;
        y -= (a * ey - c * ex) / det;
    }
    let (fx, fy) = d.distort(x, y);
    if (fx - xd).abs() < 1e-10 && (fy - yd).abs() < 1e-10 {
        (x, y)
    } else {
        d.undistort(xd, yd)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Object {
    Pole(usize),
    Vehicle,
}

/// Where an object can appear in the recorded image (pixels, with a safety margin), so each
/// ray is tested against the few objects near its pixel only.
#[derive(Clone, Copy, Debug)]
struct ObjectBox {
    object: Object,
    u0: f64,
    u1: f64,
    v0: f64,
    v1: f64,
}

fn bounding_box(cam: &RoadCamera, object: Object, pts: &[Vector3<f64>]) -> ObjectBox {
    let all = ObjectBox {
        object,
        u0: f64::NEG_INFINITY,
        u1: f64::INFINITY,
        v0: f64::NEG_INFINITY,
        v1: f64::INFINITY,
    };
    let mut b = ObjectBox {
        object,
        u0: f64::INFINITY,
        u1: f64::NEG_INFINITY,
        v0: f64::INFINITY,
        v1: f64::NEG_INFINITY,
    };
    for p in pts {
        // A point behind (or beside) the camera can map anywhere: test the object everywhere.
        let Ok((ui, vi)) = cam.project_ideal(*p) else {
            return all;
        };
        let (u, v) = cam.lens.distort_pixel(ui, vi);
        if !(u.is_finite() && v.is_finite()) {
            return all;
        }
        b.u0 = b.u0.min(u);
        b.u1 = b.u1.max(u);
        b.v0 = b.v0.min(v);
        b.v1 = b.v1.max(v);
    }
    let m = 3.0;
    ObjectBox {
        u0: b.u0 - m,
        u1: b.u1 + m,
        v0: b.v0 - m,
        v1: b.v1 + m,
        ..b
    }
}

fn object_boxes(cam: &RoadCamera, scene: &Scene) -> Vec<ObjectBox> {
    let mut out = Vec::new();
    for (k, p) in scene.poles.iter().enumerate() {
        let mut pts = Vec::new();
        for s in 0..=32 {
            let z = p.height * s as f64 / 32.0;
            for (dx, dy) in [(-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0)] {
                pts.push(Vector3::new(p.x + dx * p.radius, p.y + dy * p.radius, z));
            }
        }
        out.push(bounding_box(cam, Object::Pole(k), &pts));
    }
    if let Some(v) = &scene.vehicle {
        let mut pts = Vec::new();
        for a in 0..=8 {
            for b in 0..=8 {
                for c in 0..=8 {
                    // The box's surface (a lattice over it is enough with the margin).
                    if a % 8 != 0 && b % 8 != 0 && c % 8 != 0 {
                        continue;
                    }
                    pts.push(Vector3::new(
                        v.x - 0.5 * v.width + v.width * a as f64 / 8.0,
                        v.distance + v.length * b as f64 / 8.0,
                        v.height * c as f64 / 8.0,
                    ));
                }
            }
        }
        out.push(bounding_box(cam, Object::Vehicle, &pts));
    }
    out
}

/// Colour seen along the road-frame ray `d` from the camera at (0, 0, h), testing only the
/// given objects.
fn shade(scene: &Scene, objects: &[Object], h: f64, d: &Vector3<f64>) -> [f64; 3] {
    let mut best_t = f64::INFINITY;
    let mut colour = sky(d);
    if d.z < 0.0 {
        let t = -h / d.z;
        best_t = t;
        colour = ground(scene, t * d.x, t * d.y, t);
    }
    let hd2 = d.x * d.x + d.y * d.y;
    let poles = objects.iter().filter_map(|o| match o {
        Object::Pole(k) => scene.poles.get(*k),
        Object::Vehicle => None,
    });
    for p in poles {
        // Ray (t dx, t dy) against the circle |q - p| = r in the road plane.
        let b = d.x * p.x + d.y * p.y;
        let c = p.x * p.x + p.y * p.y - p.radius * p.radius;
        let disc = b * b - hd2 * c;
        if disc < 0.0 || b <= 0.0 {
            continue;
        }
        let t = (b - disc.sqrt()) / hd2;
        if t <= 0.0 || t >= best_t {
            continue;
        }
        let z = h + t * d.z;
        if z < 0.0 || z > p.height {
            continue;
        }
        best_t = t;
        // Lambert shading from a light up-left-behind the camera.
        let nx = (t * d.x - p.x) / p.radius;
        let ny = (t * d.y - p.y) / p.radius;
        let lit = 0.35 + 0.65 * (-0.6 * nx - 0.8 * ny).max(0.0);
        colour = [POLE[0] * lit, POLE[1] * lit, POLE[2] * lit];
    }
    let vehicle = scene
        .vehicle
        .as_ref()
        .filter(|_| objects.contains(&Object::Vehicle));
    if let Some(v) = vehicle {
        if let Some((t, face)) = hit_box(v, h, d) {
            if t < best_t {
                let k = match face {
                    Face::Rear => 1.0,
                    Face::Side => 0.7,
                    Face::Top => 1.25,
                    Face::Front => 0.5,
                };
                // Dark band of the bumper and a lighter rear window make the box less uniform.
                let z = h + t * d.z;
                let band = if z < 0.35 * v.height {
                    0.45
                } else if z > 0.65 * v.height && face == Face::Rear {
                    0.6
                } else {
                    1.0
                };
                colour = [
                    v.color[0] as f64 * k * band,
                    v.color[1] as f64 * k * band,
                    v.color[2] as f64 * k * band,
                ];
            }
        }
    }
    colour
}

#[derive(Clone, Copy, PartialEq)]
enum Face {
    Rear,
    Side,
    Top,
    Front,
}

/// Slab test of the ray against the vehicle's box.
fn hit_box(v: &Vehicle, h: f64, d: &Vector3<f64>) -> Option<(f64, Face)> {
    let lo = [v.x - 0.5 * v.width, v.distance, 0.0];
    let hi = [v.x + 0.5 * v.width, v.distance + v.length, v.height];
    let o = [0.0, 0.0, h];
    let dv = [d.x, d.y, d.z];
    let mut t0 = 0.0f64;
    let mut t1 = f64::INFINITY;
    let mut axis = 3;
    for k in 0..3 {
        if dv[k].abs() < 1e-15 {
            if o[k] < lo[k] || o[k] > hi[k] {
                return None;
            }
            continue;
        }
        let a = (lo[k] - o[k]) / dv[k];
        let b = (hi[k] - o[k]) / dv[k];
        let (near, far) = if a < b { (a, b) } else { (b, a) };
        if near > t0 {
            t0 = near;
            axis = k;
        }
        t1 = t1.min(far);
        if t0 > t1 {
            return None;
        }
    }
    let face = match axis {
        0 => Face::Side,
        1 if d.y > 0.0 => Face::Rear,
        1 => Face::Front,
        _ => Face::Top,
    };
    if axis == 3 {
        return None; // camera inside the box
    }
    Some((t0, face))
}

fn sky(d: &Vector3<f64>) -> [f64; 3] {
    let e = (d.z / d.norm()).clamp(0.0, 1.0);
    [170.0 - 60.0 * e, 195.0 - 40.0 * e, 225.0 - 10.0 * e]
}

/// Smooth value noise on a grid of `cell` metres.
fn value_noise(x: f64, y: f64, cell: f64, seed: u64) -> f64 {
    let (gx, gy) = (x / cell, y / cell);
    let (ix, iy) = (gx.floor(), gy.floor());
    let (fx, fy) = (gx - ix, gy - iy);
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    let (ix, iy) = (ix as i64, iy as i64);
    let a = hash2(ix, iy, seed);
    let b = hash2(ix + 1, iy, seed);
    let c = hash2(ix, iy + 1, seed);
    let e = hash2(ix + 1, iy + 1, seed);
    (a + (b - a) * sx) * (1.0 - sy) + (c + (e - c) * sx) * sy
}

fn ground(scene: &Scene, x: f64, y_car: f64, range: f64) -> [f64; 3] {
    let s = scene.texture_seed;
    // Texture and dashes are fixed to the road, which moves under the car.
    let y = y_car + scene.travelled;
    // Fine grain fades with range (a real sensor integrates it away), coarse patches stay.
    let grain = if range < 60.0 {
        14.0 * (hash2((x * 40.0).floor() as i64, (y * 40.0).floor() as i64, s) - 0.5)
    } else {
        0.0
    };
    let patches = 16.0 * (value_noise(x, y, 1.3, s ^ 0xA5) - 0.5);
    let g = ASPHALT + grain + patches;
    let lx = x - scene.lane_shift(y_car);
    for m in &scene.markings {
        if (lx - m.x).abs() <= 0.5 * m.width && y_car > 0.0 {
            let on = match m.dash {
                None => true,
                Some([dash, gap]) => (y.rem_euclid(dash + gap)) < dash,
            };
            if on {
                let wear = 0.92
                    + 0.08
                        * hash2(
                            (x * 25.0).floor() as i64,
                            (y * 25.0).floor() as i64,
                            s ^ 0x5A,
                        );
                return [PAINT[0] * wear, PAINT[1] * wear, PAINT[2] * wear];
            }
        }
    }
    [g, g, g * 1.02]
}

// ---------------------------------------------------------------------------------------------
// Ground truth

/// One edge of a marking: its lateral position and its image line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EdgeTruth {
    /// Lateral position of the edge at the car (Y = 0), metres.
    pub x: f64,
    /// Nearest and farthest visible points of the edge, undistorted pixels.
    pub image_line: Segment,
    /// The visible edge sampled along the road, undistorted pixels (curved roads).
    pub image_points: Vec<[f64; 2]>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarkingTruth {
    pub marking: Marking,
    /// Left (smaller X) and right edge; absent when not visible.
    pub edges: Vec<EdgeTruth>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoleTruth {
    pub pole: Pole,
    /// The visible part of the pole's axis, undistorted pixels.
    pub image_line: Segment,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VehicleTruth {
    pub vehicle: Vehicle,
    /// Bounding box (x, y, w, h) in recorded pixels, clipped to the image.
    pub bbox: [f64; 4],
    /// Ground distance from the camera's foot to the middle of the rear face's bottom edge,
    /// `sqrt(X² + Y²)` (eq. 20 before subtracting the bumper offset).
    pub range_m: f64,
}

/// Everything known about a rendered frame.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Truth {
    /// The camera file (K, distortion, image size, roll/tilt/pan degrees, height).
    pub camera: crate::camera::CameraFile,
    pub curvature: f64,
    /// Road and vertical vanishing points, undistorted pixels.
    pub road_vanishing_point: [f64; 2],
    pub vertical_vanishing_point: [f64; 2],
    pub road_to_image_homography: [[f64; 3]; 3],
    pub markings: Vec<MarkingTruth>,
    pub poles: Vec<PoleTruth>,
    pub vehicle: Option<VehicleTruth>,
    /// Frame time for sequences, seconds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t: Option<f64>,
}

impl Truth {
    /// The lines a user would mark: every visible marking edge and pole axis.
    pub fn line_set(&self) -> super::vp_calibration::LineSet {
        super::vp_calibration::LineSet {
            image_size: self.camera.image_size.unwrap_or([0, 0]),
            road: self
                .markings
                .iter()
                .flat_map(|m| m.edges.iter().map(|e| e.image_line))
                .collect(),
            vertical: self.poles.iter().map(|p| p.image_line).collect(),
        }
    }
}

/// Visible run of a parametrized 3D curve: the samples whose recorded pixel is inside the image,
/// as undistorted pixels (the longest contiguous run).
fn visible_run(
    cam: &RoadCamera,
    w: u32,
    h: u32,
    pts: impl Iterator<Item = Vector3<f64>>,
) -> Vec<[f64; 2]> {
    let mut best: Vec<[f64; 2]> = Vec::new();
    let mut cur: Vec<[f64; 2]> = Vec::new();
    for p in pts {
        let inside = cam.project_ideal(p).ok().and_then(|(ui, vi)| {
            let (u, v) = cam.lens.distort_pixel(ui, vi);
            (u >= 0.0 && v >= 0.0 && u <= (w - 1) as f64 && v <= (h - 1) as f64).then_some([ui, vi])
        });
        match inside {
            Some(q) => cur.push(q),
            None => {
                if cur.len() > best.len() {
                    best = std::mem::take(&mut cur);
                }
                cur.clear();
            }
        }
    }
    if cur.len() > best.len() {
        best = cur;
    }
    best
}

fn run_to_segment(run: &[[f64; 2]]) -> Option<Segment> {
    let (a, b) = (run.first()?, run.last()?);
    let len = (b[0] - a[0]).hypot(b[1] - a[1]);
    (run.len() >= 2 && len >= 10.0).then_some([a[0], a[1], b[0], b[1]])
}

/// The truth of a frame rendered with [`render`].
pub fn truth(cam: &RoadCamera, scene: &Scene, width: u32, height: u32) -> Result<Truth> {
    check_size(width, height)?;
    scene.validate()?;
    let (w, h) = (width, height);
    // Road samples from 0.5 m to 1000 m, denser near the car.
    let ys: Vec<f64> = (0..4000)
        .map(|k| 0.5 * (2000.0f64).powf(k as f64 / 3999.0))
        .collect();
    let mut markings = Vec::new();
    for m in &scene.markings {
        let mut edges = Vec::new();
        for x in [m.x - 0.5 * m.width, m.x + 0.5 * m.width] {
            let run = visible_run(
                cam,
                w,
                h,
                ys.iter()
                    .map(|&y| Vector3::new(x + scene.lane_shift(y), y, 0.0)),
            );
            if let Some(seg) = run_to_segment(&run) {
                let step = (run.len() / 40).max(1);
                let mut pts: Vec<[f64; 2]> = run.iter().step_by(step).copied().collect();
                if pts.last() != run.last() {
                    pts.push(*run.last().unwrap_or(&[0.0, 0.0]));
                }
                edges.push(EdgeTruth {
                    x,
                    image_line: seg,
                    image_points: pts,
                });
            }
        }
        markings.push(MarkingTruth { marking: *m, edges });
    }
    let mut poles = Vec::new();
    for p in &scene.poles {
        let run = visible_run(
            cam,
            w,
            h,
            (0..=600).map(|k| Vector3::new(p.x, p.y, p.height * k as f64 / 600.0)),
        );
        if let Some(seg) = run_to_segment(&run) {
            poles.push(PoleTruth {
                pole: *p,
                image_line: seg,
            });
        }
    }
    let vehicle = match &scene.vehicle {
        None => None,
        Some(v) => vehicle_truth(cam, v, w, h),
    };
    let road_vp = cam
        .project_ideal(Vector3::new(0.0, 1e12, cam.pose.height))
        .map_err(|_| Error::param("camera", "the road's vanishing point is behind the camera"))?;
    let up = cam.k_matrix() * (cam.rotation * Vector3::new(0.0, 0.0, 1.0));
    let vertical_vp = if up.z.abs() > 1e-15 {
        [up.x / up.z, up.y / up.z]
    } else {
        [f64::INFINITY, f64::INFINITY]
    };
    Ok(Truth {
        camera: cam.to_camera_file(Some([width, height])),
        curvature: scene.curvature,
        road_vanishing_point: [road_vp.0, road_vp.1],
        vertical_vanishing_point: vertical_vp,
        road_to_image_homography: to_rows(&cam.ground_homography()),
        markings,
        poles,
        vehicle,
        t: None,
    })
}

fn vehicle_truth(cam: &RoadCamera, v: &Vehicle, w: u32, h: u32) -> Option<VehicleTruth> {
    let xs = [v.x - 0.5 * v.width, v.x + 0.5 * v.width];
    let ys = [v.distance, v.distance + v.length];
    let zs = [0.0, v.height];
    let mut bb = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    // Sample the 12 edges (distortion bends them).
    let mut corners: Vec<Vector3<f64>> = Vec::with_capacity(8);
    for &x in &xs {
        for &y in &ys {
            for &z in &zs {
                corners.push(Vector3::new(x, y, z));
            }
        }
    }
    for a in 0..8 {
        for b in a + 1..8 {
            let diff = corners[a] - corners[b];
            let axes = [diff.x != 0.0, diff.y != 0.0, diff.z != 0.0]
                .iter()
                .filter(|&&k| k)
                .count();
            if axes != 1 {
                continue;
            }
            for k in 0..=32 {
                let p = corners[a] + (corners[b] - corners[a]) * (k as f64 / 32.0);
                if let Ok((u, vv)) = cam.project(p) {
                    bb[0] = bb[0].min(u);
                    bb[1] = bb[1].min(vv);
                    bb[2] = bb[2].max(u);
                    bb[3] = bb[3].max(vv);
                }
            }
        }
    }
    let x0 = bb[0].max(0.0);
    let y0 = bb[1].max(0.0);
    let x1 = bb[2].min((w - 1) as f64);
    let y1 = bb[3].min((h - 1) as f64);
    if !(x1 > x0 && y1 > y0) {
        return None;
    }
    Some(VehicleTruth {
        vehicle: *v,
        bbox: [x0, y0, x1 - x0, y1 - y0],
        range_m: v.x.hypot(v.distance),
    })
}

/// Adds Gaussian noise of `sigma` pixels to every endpoint of a set of segments.
pub fn jitter(segs: &[Segment], sigma: f64, rng: &mut Rng) -> Vec<Segment> {
    segs.iter()
        .map(|s| {
            [
                s[0] + sigma * rng.normal(),
                s[1] + sigma * rng.normal(),
                s[2] + sigma * rng.normal(),
                s[3] + sigma * rng.normal(),
            ]
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Sequences with pitch and roll oscillation, for the IMU work

/// A camera shaking on its mount: tilt and roll oscillate about the base pose.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Oscillation {
    pub pitch_amplitude_deg: f64,
    pub pitch_hz: f64,
    pub roll_amplitude_deg: f64,
    pub roll_hz: f64,
}

impl Default for Oscillation {
    fn default() -> Self {
        Self {
            pitch_amplitude_deg: 1.0,
            pitch_hz: 1.3,
            roll_amplitude_deg: 0.6,
            roll_hz: 0.7,
        }
    }
}

impl Oscillation {
    /// The pose at time t (seconds).
    pub fn pose_at(&self, base: &Pose, t: f64) -> Pose {
        let tau = std::f64::consts::TAU;
        Pose {
            tilt: base.tilt
                + self.pitch_amplitude_deg.to_radians() * (tau * self.pitch_hz * t).sin(),
            roll: base.roll
                + self.roll_amplitude_deg.to_radians() * (tau * self.roll_hz * t + 0.5).sin(),
            ..*base
        }
    }
}

/// A sequence to render: `frames` frames at `fps`, the camera shaking by `oscillation`, and
/// with `imu_hz` an `imu.csv` sampled at that rate over the same time span.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SequenceConfig {
    pub frames: usize,
    pub fps: f64,
    pub oscillation: Oscillation,
    pub imu_hz: Option<f64>,
}

/// Most frames a sequence may have (about an hour at 30 frames a second: a test or demo
/// sequence, not a render farm; `synth --frames 2^64-1` used to render until killed).
pub const MAX_SEQUENCE_FRAMES: usize = 100_000;
/// Highest frame rate of a sequence.
pub const MAX_FPS: f64 = 1_000.0;
/// Highest IMU rate (real automotive IMUs run at 100 Hz to 1 kHz).
pub const MAX_IMU_HZ: f64 = 10_000.0;
/// Most IMU samples a sequence may write: 2^22 (the samples are held in memory, 32 bytes
/// each, and written as about 50 bytes a line: 134 MB of samples, 210 MB of CSV at most;
/// `--imu-hz 1e9` used to take 2.5 GB and write 1.5 GB).
pub const MAX_IMU_SAMPLES: usize = 1 << 22;

impl SequenceConfig {
    /// The number of IMU samples the sequence writes (0 without IMU).
    pub fn imu_samples(&self) -> usize {
        match self.imu_hz {
            Some(hz) => {
                let span = self.frames.saturating_sub(1) as f64 / self.fps;
                // Saturating float-to-int: a huge product is caught by the bound, not wrapped.
                ((span * hz).floor() as usize).saturating_add(1)
            }
            None => 0,
        }
    }

    /// Refuses a sequence outside the limits above, before anything is rendered.
    pub fn check(&self) -> Result<()> {
        if self.frames == 0 || self.frames > MAX_SEQUENCE_FRAMES {
            return Err(Error::param(
                "frames",
                format!("{} (allowed 1..={MAX_SEQUENCE_FRAMES})", self.frames),
            ));
        }
        if !(self.fps.is_finite() && self.fps > 0.0 && self.fps <= MAX_FPS) {
            return Err(Error::param(
                "fps",
                format!("{} (allowed 0 < fps <= {MAX_FPS})", self.fps),
            ));
        }
        if let Some(hz) = self.imu_hz {
            if !(hz.is_finite() && hz > 0.0 && hz <= MAX_IMU_HZ) {
                return Err(Error::param(
                    "imu rate",
                    format!("{hz} Hz (allowed 0 < rate <= {MAX_IMU_HZ})"),
                ));
            }
            let n = self.imu_samples();
            if n > MAX_IMU_SAMPLES {
                return Err(Error::param(
                    "imu rate",
                    format!(
                        "{hz} Hz over {} frames at {} fps is {n} samples (at most {MAX_IMU_SAMPLES}: lower the rate or the frames)",
                        self.frames, self.fps
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Renders a sequence into `dir` (`frame_0000.png`, `truth_0000.json`, optionally `imu.csv`).
pub fn write_sequence(
    dir: &Path,
    cam: &RoadCamera,
    scene: &Scene,
    params: &RenderConfig,
    seq: &SequenceConfig,
) -> Result<()> {
    let SequenceConfig {
        frames,
        fps,
        oscillation: osc,
        imu_hz,
    } = *seq;
    seq.check()?;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    for k in 0..frames {
        let t = k as f64 / fps;
        let pose = osc.pose_at(&cam.pose, t);
        let c = RoadCamera::new(cam.lens, pose)?;
        let p = RenderConfig {
            noise_seed: params.noise_seed.wrapping_add(k as u64),
            ..*params
        };
        render(&c, scene, &p)?.save_rgb(&dir.join(format!("frame_{k:04}.png")))?;
        let mut tr = truth(&c, scene, params.width, params.height)?;
        tr.t = Some(t);
        crate::json::write_json(&dir.join(format!("truth_{k:04}.json")), &tr)?;
    }
    if let Some(hz) = imu_hz {
        let n = seq.imu_samples();
        let samples: Vec<super::imu_csv::ImuSample> = (0..n)
            .map(|k| {
                let t = k as f64 / hz;
                let p = osc.pose_at(&cam.pose, t);
                super::imu_csv::ImuSample {
                    t,
                    roll: p.roll.to_degrees(),
                    pitch: p.tilt.to_degrees(),
                    yaw: p.pan.to_degrees(),
                }
            })
            .collect();
        super::imu_csv::write(&dir.join("imu.csv"), &samples)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{Distortion, Lens};

    fn cam() -> RoadCamera {
        let lens = Lens::new(
            [[160.0, 0.0, 159.5], [0.0, 160.0, 89.5], [0.0, 0.0, 1.0]],
            Distortion {
                k1: -0.3,
                k2: 0.08,
                p1: 0.001,
                p2: -0.0005,
                k3: 0.0,
            },
        )
        .unwrap();
        RoadCamera::new(lens, Pose::from_degrees(1.0, 5.0, -2.0, 1.3)).unwrap()
    }

    #[test]
    fn culling_objects_by_image_box_changes_no_pixel() {
        let p = RenderConfig {
            supersample: 2,
            ..RenderConfig::new(320, 180)
        };
        let corners = PixelCorners::new(&cam().lens, 320, 180).unwrap();
        let a = render_impl(&cam(), &Scene::highway(), &p, true, &corners).unwrap();
        let b = render_impl(&cam(), &Scene::highway(), &p, false, &corners).unwrap();
        assert!(a == b);
    }

    #[test]
    fn pixel_corners_computed_once_render_the_same_bytes() {
        let p = RenderConfig {
            supersample: 2,
            ..RenderConfig::new(320, 180)
        };
        let corners = PixelCorners::new(&cam().lens, 320, 180).unwrap();
        let once = render(&cam(), &Scene::highway(), &p).unwrap();
        let reused = render_with_corners(&cam(), &Scene::highway(), &p, &corners).unwrap();
        assert!(once == reused);
        // Another pose of the same lens reuses them; another size or lens is an error.
        let moved = RoadCamera::new(cam().lens, Pose::from_degrees(0.4, 6.2, -1.5, 1.3)).unwrap();
        assert!(
            render(&moved, &Scene::highway(), &p).unwrap()
                == render_with_corners(&moved, &Scene::highway(), &p, &corners).unwrap()
        );
        let small = RenderConfig::new(160, 90);
        let err = render_with_corners(&cam(), &Scene::highway(), &small, &corners).unwrap_err();
        assert!(err.to_string().contains("pixel corners"), "{err}");
        let mut lens = cam().lens;
        lens.dist.k1 += 0.01;
        let other = RoadCamera::new(lens, cam().pose).unwrap();
        assert!(render_with_corners(&other, &Scene::highway(), &p, &corners).is_err());
    }

    #[test]
    fn newton_undistortion_inverts_the_lens() {
        let d = cam().lens.dist;
        let mut prev = None;
        for k in 0..50 {
            let (x, y) = (-0.9 + 0.036 * k as f64, 0.5 - 0.01 * k as f64);
            let (xd, yd) = d.distort(x, y);
            let (xu, yu) = undistort_from(&d, xd, yd, prev);
            prev = Some((xu, yu));
            assert!((xu - x).abs() < 1e-11 && (yu - y).abs() < 1e-11, "{k}");
        }
    }
}

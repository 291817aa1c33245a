//! Camera pose on the road (roll, tilt, pan, height) and the road camera: project a road point,
//! unproject a pixel to the road, the ground homography and the bird's-eye homography.
//! Angle order and signs: see the [module doc](super).

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use super::{finite, SceneError};
use crate::camera::{CameraFile, Distortion, Lens};
use crate::error::{Error, Result};

/// Orientation and height of the camera above the road. Angles in radians.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub roll: f64,
    pub tilt: f64,
    pub pan: f64,
    /// Camera height above the road, metres (> 0).
    pub height: f64,
}

/// Level camera looking along +Y: camera x = X, camera y = -Z, camera z = Y.
pub const R0: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]];

fn m(a: [[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_row_slice(&[
        a[0][0], a[0][1], a[0][2], a[1][0], a[1][1], a[1][2], a[2][0], a[2][1], a[2][2],
    ])
}

impl Pose {
    pub fn from_degrees(roll_deg: f64, tilt_deg: f64, pan_deg: f64, height: f64) -> Self {
        Self {
            roll: roll_deg.to_radians(),
            tilt: tilt_deg.to_radians(),
            pan: pan_deg.to_radians(),
            height,
        }
    }

    /// The validated pose whose rotation is `rotation` (see [`Pose::angles_from_rotation`]).
    pub fn from_rotation(rotation: &Matrix3<f64>, height: f64) -> Result<Self> {
        let (roll, tilt, pan) = Pose::angles_from_rotation(rotation);
        let pose = Pose {
            roll,
            tilt,
            pan,
            height,
        };
        pose.validate()?;
        Ok(pose)
    }

    pub fn degrees(&self) -> [f64; 3] {
        [
            self.roll.to_degrees(),
            self.tilt.to_degrees(),
            self.pan.to_degrees(),
        ]
    }

    /// Rejects NaN, infinities, a height that is not positive, and tilts at or beyond ±90°.
    pub fn validate(&self) -> Result<()> {
        finite("roll", self.roll)?;
        finite("tilt", self.tilt)?;
        finite("pan", self.pan)?;
        finite("height", self.height)?;
        if self.height <= 0.0 {
            return Err(SceneError::param(
                "height",
                format!("{} m: the camera must be above the road (> 0)", self.height),
            )
            .into());
        }
        if self.tilt.abs() >= std::f64::consts::FRAC_PI_2 {
            return Err(
                SceneError::param("tilt", "must lie strictly between -90 and 90 degrees").into(),
            );
        }
        Ok(())
    }

    /// Road-to-camera rotation `R_roll · R_tilt · R_pan · R0`.
    pub fn rotation(&self) -> Matrix3<f64> {
        let (sr, cr) = self.roll.sin_cos();
        let (st, ct) = self.tilt.sin_cos();
        let (sp, cp) = self.pan.sin_cos();
        let r_roll = m([[cr, sr, 0.0], [-sr, cr, 0.0], [0.0, 0.0, 1.0]]);
        let r_tilt = m([[1.0, 0.0, 0.0], [0.0, ct, -st], [0.0, st, ct]]);
        let r_pan = m([[cp, 0.0, -sp], [0.0, 1.0, 0.0], [sp, 0.0, cp]]);
        r_roll * r_tilt * r_pan * m(R0)
    }

    /// The angles of a road-to-camera rotation (inverse of [`rotation`](Self::rotation)).
    pub fn angles_from_rotation(r: &Matrix3<f64>) -> (f64, f64, f64) {
        // M = R R0^T = R_roll R_tilt R_pan; its last row is [ct sp, st, ct cp] and
        // M[0][1] = sr ct, M[1][1] = cr ct.
        let mm = r * m(R0).transpose();
        let tilt = mm[(2, 1)].clamp(-1.0, 1.0).asin();
        let pan = mm[(2, 0)].atan2(mm[(2, 2)]);
        let roll = mm[(0, 1)].atan2(mm[(1, 1)]);
        (roll, tilt, pan)
    }
}

/// A calibrated camera on the road: lens (K, distortion) and pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoadCamera {
    pub lens: Lens,
    pub pose: Pose,
    /// Road-to-camera rotation, cached from `pose` (or set directly, e.g. R' = dR R).
    pub rotation: Matrix3<f64>,
}

impl RoadCamera {
    pub fn new(lens: Lens, pose: Pose) -> Result<Self> {
        pose.validate()?;
        Ok(Self {
            lens,
            pose,
            rotation: pose.rotation(),
        })
    }

    /// A camera with an arbitrary road-to-camera rotation (e.g. `dR · R` from an IMU); the pose
    /// angles are recomputed from it.
    pub fn with_rotation(lens: Lens, rotation: Matrix3<f64>, height: f64) -> Result<Self> {
        if rotation.iter().any(|v| !v.is_finite()) {
            return Err(Error::matrix("rotation", "NaN or infinite entry"));
        }
        let should_be_identity = rotation * rotation.transpose();
        if (should_be_identity - Matrix3::identity()).abs().max() > 1e-6
            || rotation.determinant() < 0.0
        {
            return Err(Error::matrix("rotation", "not a rotation matrix"));
        }
        let pose = Pose::from_rotation(&rotation, height)?;
        Ok(Self {
            lens,
            pose,
            rotation,
        })
    }

    /// A distortion-free camera with square pixels.
    pub fn pinhole(f: f64, cx: f64, cy: f64, pose: Pose) -> Result<Self> {
        let lens = Lens::new(
            [[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]],
            Distortion::default(),
        )?;
        Self::new(lens, pose)
    }

    /// Reads K, distortion and `roll_deg`, `tilt_deg`, `pan_deg`, `height_m` from a camera file.
    pub fn from_camera_file(file: &CameraFile) -> Result<Self> {
        let lens = file.lens()?;
        let get = |name: &'static str| -> Result<f64> {
            file.extra
                .get(name)
                .and_then(|v| v.as_f64())
                .ok_or_else(|| {
                    Error::param(
                        name,
                        "missing from the camera file (run `birdseye calibrate vanishing` first)",
                    )
                })
        };
        let pose = Pose::from_degrees(
            get("roll_deg")?,
            get("tilt_deg")?,
            get("pan_deg")?,
            get("height_m")?,
        );
        Self::new(lens, pose)
    }

    /// The camera file: K, distortion, image size and the pose fields.
    pub fn to_camera_file(&self, image_size: Option<[u32; 2]>) -> CameraFile {
        let mut file = CameraFile::from_lens(&self.lens, image_size);
        let [r, t, p] = self.pose.degrees();
        for (k, v) in [
            ("roll_deg", r),
            ("tilt_deg", t),
            ("pan_deg", p),
            ("height_m", self.pose.height),
        ] {
            file.extra.insert(k.into(), serde_json::json!(v));
        }
        file
    }

    pub fn k_matrix(&self) -> Matrix3<f64> {
        m(self.lens.k)
    }

    /// Camera centre in road coordinates.
    pub fn centre(&self) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, self.pose.height)
    }

    /// A road-frame point to its undistorted pixel; `BehindCamera` when it is not in front.
    pub fn project_ideal(&self, p: Vector3<f64>) -> Result<(f64, f64)> {
        let c = self.rotation * (p - self.centre());
        if c.z <= 1e-9 {
            return Err(SceneError::BehindCamera.into());
        }
        let x = self.k_matrix() * (c / c.z);
        Ok((x.x, x.y))
    }

    /// A road-frame point to its recorded (distorted) pixel.
    pub fn project(&self, p: Vector3<f64>) -> Result<(f64, f64)> {
        let (u, v) = self.project_ideal(p)?;
        Ok(self.lens.distort_pixel(u, v))
    }

    /// A road point (X, Y, 0) to its recorded pixel.
    pub fn project_road(&self, x: f64, y: f64) -> Result<(f64, f64)> {
        self.project(Vector3::new(x, y, 0.0))
    }

    /// Direction of the ray through an undistorted pixel, in road coordinates.
    pub fn ray_ideal(&self, u: f64, v: f64) -> Vector3<f64> {
        let l = &self.lens;
        let y = (v - l.cy()) / l.fy();
        let x = (u - l.cx() - l.skew() * y) / l.fx();
        self.rotation.transpose() * Vector3::new(x, y, 1.0)
    }

    /// An undistorted pixel to the road point (X, Y) it sees; `AboveHorizon` when its ray does
    /// not go down.
    pub fn unproject_ideal(&self, u: f64, v: f64) -> Result<(f64, f64)> {
        finite("pixel u", u)?;
        finite("pixel v", v)?;
        let d = self.ray_ideal(u, v);
        // A ray that descends less than 1e-9 per unit length meets the road beyond 1e9 heights:
        // treated as the horizon itself.
        if d.z >= -1e-9 * d.norm() {
            return Err(SceneError::AboveHorizon { u, v }.into());
        }
        let t = -self.pose.height / d.z;
        Ok((t * d.x, t * d.y))
    }

    /// A recorded (distorted) pixel to the road point it sees.
    pub fn unproject(&self, u: f64, v: f64) -> Result<(f64, f64)> {
        finite("pixel u", u)?;
        finite("pixel v", v)?;
        let (ui, vi) = self.lens.undistort_pixel(u, v);
        self.unproject_ideal(ui, vi).map_err(|e| match e {
            Error::Scene(SceneError::AboveHorizon { .. }) => {
                SceneError::AboveHorizon { u, v }.into()
            }
            other => other,
        })
    }

    /// Homography from road coordinates (X, Y, 1) to undistorted pixels:
    /// `K [r1 r2 -h r3]` (r_i the columns of R).
    pub fn ground_homography(&self) -> Matrix3<f64> {
        let r = &self.rotation;
        let t = -self.pose.height * r.column(2);
        let mut a = Matrix3::zeros();
        a.set_column(0, &r.column(0));
        a.set_column(1, &r.column(1));
        a.set_column(2, &t);
        self.k_matrix() * a
    }

    /// The bird's-eye view of the road rectangle X in [x0, x1], Y in [y0, y1] as a
    /// `width x height` image (X to the right, far end Y = y1 at the top row, pixel centres at
    /// integer coordinates, each pixel covering an equal road cell).
    /// Returns H mapping **undistorted source pixels to bird's-eye pixels**: the matrix
    /// `cv2.warpPerspective` takes (it samples the source at H^-1 of each output pixel).
    /// For a distorted source, distort the sampled point with the lens before reading it.
    pub fn birds_eye_homography(
        &self,
        rect: RoadRect,
        width: u32,
        height: u32,
    ) -> Result<Matrix3<f64>> {
        let out_to_src = self.birds_eye_to_source(rect, width, height)?;
        out_to_src.try_inverse().ok_or_else(|| {
            Error::matrix(
                "bird's-eye homography",
                "singular (road rectangle seen edge-on)",
            )
        })
    }

    /// The inverse of [`birds_eye_homography`](Self::birds_eye_homography): bird's-eye pixel
    /// to undistorted source pixel (what a warp kernel evaluates per output pixel).
    pub fn birds_eye_to_source(
        &self,
        rect: RoadRect,
        width: u32,
        height: u32,
    ) -> Result<Matrix3<f64>> {
        rect.validate()?;
        crate::frame::check_size(width, height)?;
        let sx = (rect.x1 - rect.x0) / width as f64;
        let sy = (rect.y1 - rect.y0) / height as f64;
        // Output pixel (i, j) -> road (x0 + (i + 0.5) sx, y1 - (j + 0.5) sy).
        let pix_to_road = Matrix3::new(
            sx,
            0.0,
            rect.x0 + 0.5 * sx,
            0.0,
            -sy,
            rect.y1 - 0.5 * sy,
            0.0,
            0.0,
            1.0,
        );
        // The whole rectangle must lie below the horizon, or the warp folds over.
        for (x, y) in [
            (rect.x0, rect.y0),
            (rect.x1, rect.y0),
            (rect.x0, rect.y1),
            (rect.x1, rect.y1),
        ] {
            self.project_ideal(Vector3::new(x, y, 0.0)).map_err(|_| {
                Error::param(
                    "road rectangle",
                    format!("corner ({x}, {y}) m is not in front of the camera"),
                )
            })?;
        }
        Ok(self.ground_homography() * pix_to_road)
    }
}

/// A rectangle on the road, metres.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RoadRect {
    pub x0: f64,
    pub x1: f64,
    pub y0: f64,
    pub y1: f64,
}

impl RoadRect {
    pub fn validate(&self) -> Result<()> {
        for (n, v) in [
            ("x0", self.x0),
            ("x1", self.x1),
            ("y0", self.y0),
            ("y1", self.y1),
        ] {
            if !v.is_finite() {
                return Err(Error::param(
                    "road rectangle",
                    format!("{n} = {v} is not finite"),
                ));
            }
        }
        if self.x1 <= self.x0 || self.y1 <= self.y0 {
            return Err(Error::param("road rectangle", "needs x0 < x1 and y0 < y1"));
        }
        Ok(())
    }
}

/// Applies a 3x3 homography to a point (None when it maps to infinity).
pub fn apply_homography(h: &Matrix3<f64>, u: f64, v: f64) -> Option<(f64, f64)> {
    let p = h * Vector3::new(u, v, 1.0);
    if p.z.abs() < 1e-15 {
        None
    } else {
        Some((p.x / p.z, p.y / p.z))
    }
}

/// Row-major array form of a matrix (for JSON and the GPU uniforms).
pub fn to_rows(h: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [
        [h[(0, 0)], h[(0, 1)], h[(0, 2)]],
        [h[(1, 0)], h[(1, 1)], h[(1, 2)]],
        [h[(2, 0)], h[(2, 1)], h[(2, 2)]],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> RoadCamera {
        RoadCamera::pinhole(
            1000.0,
            640.0,
            360.0,
            Pose::from_degrees(1.5, 6.0, -2.0, 1.4),
        )
        .unwrap()
    }

    #[test]
    fn angles_round_trip() {
        let p = Pose::from_degrees(-1.899, -0.672, 2.424, 1.28);
        let (r, t, pa) = Pose::angles_from_rotation(&p.rotation());
        assert!(
            (r - p.roll).abs() < 1e-12 && (t - p.tilt).abs() < 1e-12 && (pa - p.pan).abs() < 1e-12
        );
    }

    #[test]
    fn signs_match_the_doc() {
        let f = 1000.0;
        let vp = |pose: Pose| {
            let c = RoadCamera::pinhole(f, 0.0, 0.0, pose).unwrap();
            c.project_ideal(Vector3::new(0.0, 1e9, 1.4)).unwrap()
        };
        // tilt > 0 (down): horizon above the principal point.
        assert!(vp(Pose::from_degrees(0.0, 5.0, 0.0, 1.0)).1 < -80.0);
        // pan > 0 (right): road vanishing point left of the principal point.
        assert!(vp(Pose::from_degrees(0.0, 0.0, 5.0, 1.0)).0 < -80.0);
        // roll > 0: the horizon rises to the right (v decreases with u).
        let c = RoadCamera::pinhole(f, 0.0, 0.0, Pose::from_degrees(5.0, 0.0, 0.0, 1.0)).unwrap();
        let a = c.project_ideal(Vector3::new(-1e8, 1e9, 0.0)).unwrap();
        let b = c.project_ideal(Vector3::new(1e8, 1e9, 0.0)).unwrap();
        assert!(b.0 > a.0 && b.1 < a.1);
    }

    #[test]
    fn unproject_inverts_project_and_homographies_agree() {
        let c = cam();
        let h = c.ground_homography();
        for &(x, y) in &[(0.0, 5.0), (-1.8, 12.0), (3.5, 40.0)] {
            let (u, v) = c.project_road(x, y).unwrap();
            let (xr, yr) = c.unproject(u, v).unwrap();
            assert!((xr - x).abs() < 1e-9 && (yr - y).abs() < 1e-9);
            let (uh, vh) = apply_homography(&h, x, y).unwrap();
            assert!((uh - u).abs() < 1e-9 && (vh - v).abs() < 1e-9);
        }
        let rect = RoadRect {
            x0: -4.0,
            x1: 4.0,
            y0: 5.0,
            y1: 45.0,
        };
        let bev = c.birds_eye_homography(rect, 400, 1000).unwrap();
        // Road (0, 25) is the centre of the bird's-eye image: (199.5, 499.5).
        let (u, v) = c.project_road(0.0, 25.0).unwrap();
        let (i, j) = apply_homography(&bev, u, v).unwrap();
        assert!(
            (i - 199.5).abs() < 1e-6 && (j - 499.5).abs() < 1e-6,
            "{i} {j}"
        );
    }

    #[test]
    fn imu_rotation_update_rebuilds_the_homography() {
        // A pitch of the camera about its own x axis by d: R' = dR R, which for a camera with
        // no roll is the same pose with tilt + d.
        let base =
            RoadCamera::pinhole(1000.0, 640.0, 360.0, Pose::from_degrees(0.0, 4.0, 1.5, 1.3))
                .unwrap();
        let d = 0.7f64.to_radians();
        let dr = Matrix3::new(1.0, 0.0, 0.0, 0.0, d.cos(), -d.sin(), 0.0, d.sin(), d.cos());
        let moved = RoadCamera::with_rotation(base.lens, dr * base.rotation, 1.3).unwrap();
        let [r, t, p] = moved.pose.degrees();
        assert!(
            r.abs() < 1e-9 && (t - 4.7).abs() < 1e-9 && (p - 1.5).abs() < 1e-9,
            "{r} {t} {p}"
        );
        let rect = RoadRect {
            x0: -5.0,
            x1: 5.0,
            y0: 6.0,
            y1: 40.0,
        };
        let h = moved.birds_eye_homography(rect, 200, 680).unwrap();
        let (u, v) = moved.project_road(2.0, 20.0).unwrap();
        let (i, j) = apply_homography(&h, u, v).unwrap();
        assert!(
            (i - 139.5).abs() < 1e-6 && (j - 399.5).abs() < 1e-6,
            "{i} {j}"
        );
        assert!(RoadCamera::with_rotation(base.lens, 2.0 * base.rotation, 1.3).is_err());
    }

    #[test]
    fn above_horizon_is_an_error() {
        let c = cam();
        let e = c.unproject(640.0, 0.0).unwrap_err();
        assert!(
            matches!(e, Error::Scene(SceneError::AboveHorizon { .. })),
            "{e}"
        );
    }
}

//! IMU-updated camera pose: read an attitude log ([`csv`]), interpolate it (slerp) at each
//! frame's time ([`ImuTimeline`]), turn the attitude change since a reference into the camera's
//! rotation change `dR`, and rebuild the frame's camera `dR · R` and its bird's-eye homography
//! ([`ImuCorrection`]). Frame times come from [`timestamps`]. Conventions and policies are in
//! `docs/imu.md`.
//!
//! # Frames
//! An attitude `M(t)` is the rotation from world to IMU coordinates. With the fixed
//! IMU-to-camera rotation `C` (camera coordinates = `C` · IMU coordinates) and the reference
//! attitude `M_ref` (the IMU's attitude when the camera was calibrated), the camera's rotation
//! change, in camera coordinates, is
//!
//! ```text
//! dR(t) = C · M(t) · M_refᵀ · Cᵀ        and the frame's road-to-camera rotation is  dR(t) · R
//! ```
//!
//! The world frame cancels, so only the IMU's own axes matter: `C = I` means an IMU whose axes
//! are the camera's (x right, y down, z forward), which is what the synthetic sequences write.

pub mod csv;
pub mod timestamps;

use std::io::BufRead;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Quaternion, Unit, UnitQuaternion, Vector3};

use crate::error::{Error, Result};
use crate::scene::pose::RoadRect;
use crate::scene::{Pose, RoadCamera};
pub use csv::{ImuCsvReader, ImuFormat, ImuRow};

/// Default longest gap between two IMU samples that is still interpolated (seconds).
pub const DEFAULT_MAX_GAP_S: f64 = 0.2;

/// At most this many warnings about dropped IMU samples are kept per frame; the rest are
/// counted.
const MAX_DROP_WARNINGS: usize = 8;

/// The rotation `R_roll(roll) · R_tilt(pitch) · R_pan(yaw)` (degrees) in the camera's angle
/// conventions (`docs/conventions.md`); `Pose::rotation` is this times `R0`.
pub fn euler_rotation(roll_deg: f64, pitch_deg: f64, yaw_deg: f64) -> Matrix3<f64> {
    euler_attitude(roll_deg, pitch_deg, yaw_deg)
        .to_rotation_matrix()
        .into_inner()
}

/// [`euler_rotation`] as a unit quaternion. `R_roll` is a rotation by -roll about z, `R_tilt`
/// one by +tilt about x and `R_pan` one by -pan about y (right-handed, active).
pub fn euler_attitude(roll_deg: f64, pitch_deg: f64, yaw_deg: f64) -> UnitQuaternion<f64> {
    let z = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -roll_deg.to_radians());
    let x = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), pitch_deg.to_radians());
    let y = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -yaw_deg.to_radians());
    z * x * y
}

/// The `(roll, pitch, yaw)` degrees of an attitude (inverse of [`euler_attitude`]).
pub fn attitude_to_euler(attitude: &UnitQuaternion<f64>) -> [f64; 3] {
    let r = attitude.to_rotation_matrix().into_inner() * rotation_r0();
    let (roll, tilt, pan) = Pose::angles_from_rotation(&r);
    [roll.to_degrees(), tilt.to_degrees(), pan.to_degrees()]
}

/// The `(qw, qx, qy, qz)` a quaternion-layout IMU CSV holds for an attitude (the quaternion
/// taking IMU vectors to the world, i.e. the inverse of `M`).
pub fn attitude_to_file_quaternion(attitude: &UnitQuaternion<f64>) -> [f64; 4] {
    let q = attitude.inverse().into_inner();
    [q.w, q.i, q.j, q.k]
}

fn rotation_r0() -> Matrix3<f64> {
    let r0 = crate::scene::pose::R0;
    Matrix3::from_fn(|i, j| r0[i][j])
}

/// Spherical linear interpolation on the shorter arc (`s` in [0, 1]).
pub fn slerp(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>, s: f64) -> UnitQuaternion<f64> {
    let qa = a.into_inner();
    let mut qb = b.into_inner();
    let mut dot = qa.coords.dot(&qb.coords);
    if dot < 0.0 {
        qb = -qb;
        dot = -dot;
    }
    let q: Quaternion<f64> = if dot > 1.0 - 1e-12 {
        // Nearly equal: the normalized lerp is exact to rounding.
        qa * (1.0 - s) + qb * s
    } else {
        let theta = dot.clamp(-1.0, 1.0).acos();
        let sin = theta.sin();
        qa * (((1.0 - s) * theta).sin() / sin) + qb * ((s * theta).sin() / sin)
    };
    Unit::new_normalize(q)
}

/// Which IMU attitude the calibrated camera corresponds to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ImuReference {
    /// The first sample of the log (the camera was calibrated when recording started).
    FirstSample,
    /// A given attitude `M_ref` (world to IMU), e.g. from [`euler_attitude`].
    Attitude(UnitQuaternion<f64>),
}

/// How the timeline reads and interpolates the log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuOptions {
    /// Two samples further apart than this (seconds) are a gap: a frame inside it gets the
    /// attitude before the gap, held, with a warning (an error when `strict`).
    pub max_gap_s: f64,
    /// Fail instead of holding an attitude: frames outside the log's span, inside a gap, or
    /// out of time order, and IMU samples whose time does not increase.
    pub strict: bool,
    pub reference: ImuReference,
    /// The fixed IMU-to-camera rotation `C` as (roll, pitch, yaw) degrees in the camera's
    /// conventions ([`euler_rotation`]); zeros for an IMU aligned with the camera.
    pub imu_to_camera_deg: [f64; 3],
}

impl Default for ImuOptions {
    fn default() -> Self {
        Self {
            max_gap_s: DEFAULT_MAX_GAP_S,
            strict: false,
            reference: ImuReference::FirstSample,
            imu_to_camera_deg: [0.0; 3],
        }
    }
}

impl ImuOptions {
    pub fn validate(&self) -> Result<()> {
        if !(self.max_gap_s.is_finite() && self.max_gap_s > 0.0) {
            return Err(Error::param(
                "IMU max gap",
                format!("{} s: must be positive", self.max_gap_s),
            ));
        }
        if self.imu_to_camera_deg.iter().any(|v| !v.is_finite()) {
            return Err(Error::param(
                "IMU-to-camera rotation",
                "angles must be finite",
            ));
        }
        Ok(())
    }
}

/// The attitude for one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameAttitude {
    /// The frame's time, seconds.
    pub t: f64,
    /// The interpolated (or held) IMU attitude `M(t)`.
    pub attitude: UnitQuaternion<f64>,
    /// The camera's rotation change since the reference, in camera coordinates:
    /// the frame's road-to-camera rotation is `delta · R`.
    pub delta: Matrix3<f64>,
    /// True when the attitude was held (frame outside the span, in a gap, or out of order).
    pub held: bool,
    /// What the frame's record should say: held attitudes and dropped IMU samples.
    pub warnings: Vec<String>,
}

#[derive(Clone, Copy, Debug)]
struct Sample {
    line: usize,
    t: f64,
    attitude: UnitQuaternion<f64>,
}

/// Attitudes at increasing frame times, read from the log as the frames advance: memory stays
/// bounded (two samples are kept) however long the log is.
#[derive(Debug)]
pub struct ImuTimeline<R> {
    reader: ImuCsvReader<R>,
    options: ImuOptions,
    first: Sample,
    /// The window `a.t <= t <= b.t` around the last frame time; `b` is `None` at the end.
    a: Sample,
    b: Option<Sample>,
    reference: UnitQuaternion<f64>,
    imu_to_camera: UnitQuaternion<f64>,
    last_frame: Option<(f64, UnitQuaternion<f64>)>,
    pending: Vec<String>,
    dropped_unreported: usize,
}

impl ImuTimeline<std::io::BufReader<std::fs::File>> {
    /// Opens an IMU CSV file.
    pub fn open(path: &Path, options: ImuOptions) -> Result<Self> {
        Self::new(ImuCsvReader::open(path)?, options)
    }
}

impl<R: BufRead> ImuTimeline<R> {
    /// Reads the header and the first samples.
    pub fn new(mut reader: ImuCsvReader<R>, options: ImuOptions) -> Result<Self> {
        options.validate()?;
        let Some(row) = reader.next_row()? else {
            return Err(Error::param(
                "IMU CSV",
                format!("{} holds no samples", reader.path().display()),
            ));
        };
        let first = Sample {
            line: row.line,
            t: row.t,
            attitude: row.attitude,
        };
        let [r, p, y] = options.imu_to_camera_deg;
        let reference = match options.reference {
            ImuReference::FirstSample => first.attitude,
            ImuReference::Attitude(q) => q,
        };
        let mut this = Self {
            reader,
            options,
            first,
            a: first,
            b: None,
            reference,
            imu_to_camera: euler_attitude(r, p, y),
            last_frame: None,
            pending: Vec::new(),
            dropped_unreported: 0,
        };
        this.b = this.next_sample(first.t)?;
        Ok(this)
    }

    pub fn format(&self) -> ImuFormat {
        self.reader.format()
    }

    /// Time of the first sample, seconds.
    pub fn start(&self) -> f64 {
        self.first.t
    }

    /// The next sample whose time is after `after`; earlier or equal ones are dropped with a
    /// warning (an error when strict).
    fn next_sample(&mut self, after: f64) -> Result<Option<Sample>> {
        while let Some(row) = self.reader.next_row()? {
            if row.t > after {
                return Ok(Some(Sample {
                    line: row.line,
                    t: row.t,
                    attitude: row.attitude,
                }));
            }
            let why = format!(
                "t = {} s is not after the previous sample's {} s",
                row.t, after
            );
            if self.options.strict {
                return Err(Error::input_line(self.reader.path(), row.line, why));
            }
            if self.pending.len() < MAX_DROP_WARNINGS {
                self.pending.push(format!(
                    "IMU {} line {}: {why}; sample dropped",
                    self.reader.path().display(),
                    row.line
                ));
            } else {
                self.dropped_unreported += 1;
            }
        }
        Ok(None)
    }

    fn path(&self) -> PathBuf {
        self.reader.path().to_path_buf()
    }

    /// The attitude at frame time `t` (seconds). Frames must come in increasing time; see
    /// [`ImuOptions`] for what happens otherwise.
    pub fn attitude_at(&mut self, t: f64) -> Result<FrameAttitude> {
        if !t.is_finite() {
            return Err(Error::param("frame time", format!("{t} is not finite")));
        }
        let mut warnings = std::mem::take(&mut self.pending);
        if self.dropped_unreported > 0 {
            warnings.push(format!(
                "IMU {}: {} more samples dropped (time not increasing)",
                self.path().display(),
                std::mem::take(&mut self.dropped_unreported)
            ));
        }
        let strict = self.options.strict;
        let fail = |reason: String| Err(Error::param("frame time", reason));
        if let Some((prev_t, prev_q)) = self.last_frame {
            if t < prev_t {
                let why = format!(
                    "frame time {t} s is before the previous frame's {prev_t} s (out of order)"
                );
                if strict {
                    return fail(why);
                }
                warnings.push(format!("{why}: previous attitude held"));
                return Ok(self.finish(t, prev_q, true, warnings, false));
            }
        }
        while let Some(b) = self.b {
            if b.t >= t {
                break;
            }
            self.a = b;
            self.b = self.next_sample(b.t)?;
            warnings.append(&mut self.pending);
        }
        let (q, held) = if t < self.first.t {
            let why = format!(
                "frame time {t} s is before the IMU's first sample ({} s, line {})",
                self.first.t, self.first.line
            );
            if strict {
                return fail(why);
            }
            warnings.push(format!("{why}: first attitude held"));
            (self.first.attitude, true)
        } else {
            match self.b {
                None if t > self.a.t => {
                    let why = format!(
                        "frame time {t} s is after the IMU's last sample ({} s, line {})",
                        self.a.t, self.a.line
                    );
                    if strict {
                        return fail(why);
                    }
                    warnings.push(format!("{why}: last attitude held"));
                    (self.a.attitude, true)
                }
                None => (self.a.attitude, false),
                Some(b) => {
                    let gap = b.t - self.a.t;
                    if gap > self.options.max_gap_s && t > self.a.t && t < b.t {
                        let why = format!(
                            "frame time {t} s falls in a {gap:.3} s IMU gap (lines {} to {}, longer than {} s)",
                            self.a.line, b.line, self.options.max_gap_s
                        );
                        if strict {
                            return fail(why);
                        }
                        warnings.push(format!("{why}: attitude before the gap held"));
                        (self.a.attitude, true)
                    } else {
                        let s = ((t - self.a.t) / gap).clamp(0.0, 1.0);
                        (slerp(&self.a.attitude, &b.attitude, s), false)
                    }
                }
            }
        };
        Ok(self.finish(t, q, held, warnings, true))
    }

    fn finish(
        &mut self,
        t: f64,
        attitude: UnitQuaternion<f64>,
        held: bool,
        warnings: Vec<String>,
        advance: bool,
    ) -> FrameAttitude {
        if advance {
            self.last_frame = Some((t, attitude));
        }
        let c = self.imu_to_camera;
        let delta = (c * attitude * self.reference.inverse() * c.inverse())
            .to_rotation_matrix()
            .into_inner();
        FrameAttitude {
            t,
            attitude,
            delta,
            held,
            warnings,
        }
    }
}

/// A frame's camera and its bird's-eye homography.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameView {
    pub camera: RoadCamera,
    /// Undistorted source pixel to bird's-eye pixel (see `RoadCamera::birds_eye_homography`).
    pub homography: Matrix3<f64>,
}

/// Applies IMU rotation changes to a calibrated camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuCorrection {
    /// The camera as calibrated at the reference attitude.
    pub calibrated: RoadCamera,
    /// Apply the IMU's yaw too. Off by default: the IMU's yaw follows the car's heading (it
    /// turns through every curve), while the camera stays fixed to the car, so only roll and
    /// pitch (the mount's shake and the body's pitch and roll) move the camera relative to the
    /// road. With it off, the frame's pan is the calibrated one.
    pub apply_yaw: bool,
}

impl ImuCorrection {
    pub fn new(calibrated: RoadCamera) -> Self {
        Self {
            calibrated,
            apply_yaw: false,
        }
    }

    /// The frame's camera: rotation `delta · R` (its pan reset to the calibrated one unless
    /// `apply_yaw`).
    pub fn camera(&self, delta: &Matrix3<f64>) -> Result<RoadCamera> {
        let cal = &self.calibrated;
        let rotation = delta * cal.rotation;
        if self.apply_yaw {
            return RoadCamera::with_rotation(cal.lens, rotation, cal.pose.height);
        }
        let (roll, tilt, _) = Pose::angles_from_rotation(&rotation);
        RoadCamera::new(
            cal.lens,
            Pose {
                roll,
                tilt,
                pan: cal.pose.pan,
                height: cal.pose.height,
            },
        )
    }

    /// The frame's camera and the bird's-eye homography of `rect` as a `width x height` image.
    pub fn view(
        &self,
        delta: &Matrix3<f64>,
        rect: RoadRect,
        width: u32,
        height: u32,
    ) -> Result<FrameView> {
        let camera = self.camera(delta)?;
        let homography = camera.birds_eye_homography(rect, width, height)?;
        Ok(FrameView { camera, homography })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_attitude_is_the_pose_rotation_without_r0() {
        let (r, p, y) = (1.7, -4.2, 2.9);
        let pose = Pose::from_degrees(r, p, y, 1.0);
        let m = euler_rotation(r, p, y) * rotation_r0();
        assert!((m - pose.rotation()).abs().max() < 1e-14);
        let back = attitude_to_euler(&euler_attitude(r, p, y));
        assert!((back[0] - r).abs() < 1e-12 && (back[1] - p).abs() < 1e-12);
        assert!((back[2] - y).abs() < 1e-12);
    }

    #[test]
    fn slerp_takes_the_short_arc_and_hits_the_ends() {
        let a = euler_attitude(0.0, 10.0, 0.0);
        let b = euler_attitude(0.0, 20.0, 0.0);
        let neg_b = Unit::new_unchecked(-b.into_inner());
        let mid = slerp(&a, &neg_b, 0.5);
        assert!((attitude_to_euler(&mid)[1] - 15.0).abs() < 1e-10);
        assert!(slerp(&a, &b, 0.0).angle_to(&a) < 1e-12);
        assert!(slerp(&a, &b, 1.0).angle_to(&b) < 1e-12);
    }
}

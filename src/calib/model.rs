//! The projection model calibration optimizes: board point -> pose (Rodrigues vector + t) ->
//! normalized coordinates -> OpenCV's 5-term distortion -> pixels, with analytic Jacobians.

use nalgebra::{Matrix3, Rotation3, Vector3};

use crate::camera::{Distortion, Lens};

/// fx, fy, cx, cy, k1, k2, p1, p2, k3: the order of OpenCV's `stdDeviationsIntrinsics`.
pub const N_INTRINSICS: usize = 9;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics(pub [f64; N_INTRINSICS]);

impl Intrinsics {
    pub fn from_lens(lens: &Lens) -> Self {
        let d = lens.dist;
        Self([
            lens.fx(),
            lens.fy(),
            lens.cx(),
            lens.cy(),
            d.k1,
            d.k2,
            d.p1,
            d.p2,
            d.k3,
        ])
    }

    pub fn lens(&self) -> Lens {
        let p = &self.0;
        Lens {
            k: [[p[0], 0.0, p[2]], [0.0, p[1], p[3]], [0.0, 0.0, 1.0]],
            dist: Distortion {
                k1: p[4],
                k2: p[5],
                p1: p[6],
                p2: p[7],
                k3: p[8],
            },
        }
    }
}

/// A board pose: x_cam = R(rvec) x_board + t.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub rvec: [f64; 3],
    pub t: [f64; 3],
}

impl Pose {
    pub fn rotation(&self) -> Matrix3<f64> {
        rodrigues(&self.rvec)
    }

    pub fn from_rt(r: &Matrix3<f64>, t: &Vector3<f64>) -> Self {
        Self {
            rvec: rvec_of(r),
            t: [t.x, t.y, t.z],
        }
    }
}

pub fn rodrigues(rvec: &[f64; 3]) -> Matrix3<f64> {
    Rotation3::new(Vector3::from(*rvec)).into_inner()
}

/// Rotation matrix (orthonormalized first) to its Rodrigues vector.
pub fn rvec_of(r: &Matrix3<f64>) -> [f64; 3] {
    let v = Rotation3::from_matrix(r).scaled_axis();
    [v.x, v.y, v.z]
}

pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// dR/dv_i for the Rodrigues vector v (Gallego & Yezzi 2015), i = 0..3.
pub fn rotation_derivatives(rvec: &[f64; 3]) -> [Matrix3<f64>; 3] {
    let v = Vector3::from(*rvec);
    let n2 = v.norm_squared();
    let e = [Vector3::x(), Vector3::y(), Vector3::z()];
    if n2 < 1e-16 {
        return [skew(&e[0]), skew(&e[1]), skew(&e[2])];
    }
    let r = rodrigues(rvec);
    let vx = skew(&v);
    let i_minus_r = Matrix3::identity() - r;
    let mut out = [Matrix3::zeros(); 3];
    for i in 0..3 {
        let w = v.cross(&(i_minus_r * e[i]));
        out[i] = (vx * v[i] + skew(&w)) * r / n2;
    }
    out
}

/// Precomputed per-view rotation and its derivatives.
#[derive(Debug)]
pub struct PoseFrame {
    pub r: Matrix3<f64>,
    pub dr: [Matrix3<f64>; 3],
    pub t: Vector3<f64>,
}

impl PoseFrame {
    pub fn new(pose: &Pose) -> Self {
        Self {
            r: pose.rotation(),
            dr: rotation_derivatives(&pose.rvec),
            t: Vector3::from(pose.t),
        }
    }
}

/// Projects a point given in camera coordinates; `None` behind or on the camera plane.
#[inline]
pub fn project_camera_point(intr: &Intrinsics, xc: &Vector3<f64>) -> Option<[f64; 2]> {
    if xc.z <= 1e-12 {
        return None;
    }
    let p = &intr.0;
    let (x, y) = (xc.x / xc.z, xc.y / xc.z);
    let d = Distortion {
        k1: p[4],
        k2: p[5],
        p1: p[6],
        p2: p[7],
        k3: p[8],
    };
    let (xd, yd) = d.distort(x, y);
    Some([p[0] * xd + p[2], p[1] * yd + p[3]])
}

pub fn project(intr: &Intrinsics, pose: &Pose, x: &[f64; 3]) -> Option<[f64; 2]> {
    let xc = pose.rotation() * Vector3::from(*x) + Vector3::from(pose.t);
    project_camera_point(intr, &xc)
}

/// Projection of one board point with d(u,v)/d(intrinsics) and d(u,v)/d(rvec, t).
#[derive(Debug)]
pub struct ProjectionJacobian {
    pub uv: [f64; 2],
    pub d_intr: [[f64; N_INTRINSICS]; 2],
    pub d_pose: [[f64; 6]; 2],
    /// d(u,v)/d(x_cam): used to chain stereo's relative pose.
    pub d_xcam: [[f64; 3]; 2],
}

/// Projects `x_cam` (already in camera coordinates) with the derivatives w.r.t. intrinsics
/// and w.r.t. the camera point itself.
pub fn project_jacobian_cam(intr: &Intrinsics, xc: &Vector3<f64>) -> Option<ProjectionJacobian> {
    if xc.z <= 1e-12 {
        return None;
    }
    let p = &intr.0;
    let (fx, fy) = (p[0], p[1]);
    let (k1, k2, p1, p2, k3) = (p[4], p[5], p[6], p[7], p[8]);
    let iz = 1.0 / xc.z;
    let (x, y) = (xc.x * iz, xc.y * iz);
    let r2 = x * x + y * y;
    let r4 = r2 * r2;
    let r6 = r4 * r2;
    let radial = 1.0 + k1 * r2 + k2 * r4 + k3 * r6;
    let a1 = 2.0 * x * y;
    let a2 = r2 + 2.0 * x * x;
    let a3 = r2 + 2.0 * y * y;
    let xd = x * radial + p1 * a1 + p2 * a2;
    let yd = y * radial + p1 * a3 + p2 * a1;
    let uv = [fx * xd + p[2], fy * yd + p[3]];

    let d_intr = [
        [
            xd,
            0.0,
            1.0,
            0.0,
            fx * x * r2,
            fx * x * r4,
            fx * a1,
            fx * a2,
            fx * x * r6,
        ],
        [
            0.0,
            yd,
            0.0,
            1.0,
            fy * y * r2,
            fy * y * r4,
            fy * a3,
            fy * a1,
            fy * y * r6,
        ],
    ];

    let dr = k1 + 2.0 * k2 * r2 + 3.0 * k3 * r4;
    let dxd_dx = radial + 2.0 * x * x * dr + 2.0 * p1 * y + 6.0 * p2 * x;
    let dxd_dy = 2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y;
    let dyd_dx = 2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y;
    let dyd_dy = radial + 2.0 * y * y * dr + 6.0 * p1 * y + 2.0 * p2 * x;
    // d(x, y)/d(X, Y, Z)
    let dx = [iz, 0.0, -x * iz];
    let dy = [0.0, iz, -y * iz];
    let mut d_xcam = [[0.0; 3]; 2];
    for k in 0..3 {
        d_xcam[0][k] = fx * (dxd_dx * dx[k] + dxd_dy * dy[k]);
        d_xcam[1][k] = fy * (dyd_dx * dx[k] + dyd_dy * dy[k]);
    }
    Some(ProjectionJacobian {
        uv,
        d_intr,
        d_pose: [[0.0; 6]; 2],
        d_xcam,
    })
}

/// Full projection Jacobian of board point `x` for a view.
#[inline]
pub fn project_jacobian(
    intr: &Intrinsics,
    frame: &PoseFrame,
    x: &[f64; 3],
) -> Option<ProjectionJacobian> {
    let xb = Vector3::from(*x);
    let xc = frame.r * xb + frame.t;
    let mut j = project_jacobian_cam(intr, &xc)?;
    for i in 0..3 {
        let dxc = frame.dr[i] * xb;
        for row in 0..2 {
            j.d_pose[row][i] =
                j.d_xcam[row][0] * dxc.x + j.d_xcam[row][1] * dxc.y + j.d_xcam[row][2] * dxc.z;
            j.d_pose[row][3 + i] = j.d_xcam[row][i];
        }
    }
    Some(j)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn intr() -> Intrinsics {
        Intrinsics([
            1150.0, 1140.0, 660.0, 380.0, -0.25, -0.02, -0.0007, 0.0001, 0.01,
        ])
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let pose = Pose {
            rvec: [0.3, -0.2, 0.1],
            t: [-2.0, -1.0, 9.0],
        };
        let x = [3.0, 2.0, 0.0];
        let j = project_jacobian(&intr(), &PoseFrame::new(&pose), &x).unwrap();
        let h = 1e-6;
        for k in 0..6 {
            let mut p = pose;
            if k < 3 {
                p.rvec[k] += h;
            } else {
                p.t[k - 3] += h;
            }
            let a = project(&intr(), &p, &x).unwrap();
            for row in 0..2 {
                let fd = (a[row] - j.uv[row]) / h;
                assert!(
                    (fd - j.d_pose[row][k]).abs() < 1e-3 * (1.0 + fd.abs()),
                    "pose {k}"
                );
            }
        }
        for k in 0..N_INTRINSICS {
            let mut i2 = intr();
            i2.0[k] += h;
            let a = project(&i2, &pose, &x).unwrap();
            for row in 0..2 {
                let fd = (a[row] - j.uv[row]) / h;
                assert!(
                    (fd - j.d_intr[row][k]).abs() < 1e-3 * (1.0 + fd.abs()),
                    "intr {k}"
                );
            }
        }
    }
}

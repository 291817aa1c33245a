//! `warp`: perspective warp with bilinear interpolation, optionally undistorting the source in
//! the same pass (OpenCV's lens model), gray or RGBA, output size independent of the input.
//!
//! For each output pixel p the source position is `q = H^-1 p` in the undistorted source image;
//! with a lens, q is then pushed through the distortion model to the recorded pixel. Both the
//! shader and the CPU twin compute this in f32 in the same order. The blend is OpenCV's
//! fixed-point bilinear (`warpPerspective` / `remap` with `INTER_LINEAR` up to OpenCV 4.x):
//! the position is quantized to 1/32 pixel (`INTER_BITS` = 5, rounded half to even), its
//! fractions `ax`, `ay` (0..32) weight the four taps by `(32 - ax)(32 - ay)`, `ax (32 - ay)`,
//! `(32 - ax) ay`, `ax ay` (summing to 1024, OpenCV's `INTER_REMAP_COEF_SCALE` table divided by
//! 32), and `out = (Σ w p + 512) >> 10`. After the quantization everything is integer, so the
//! twins can differ only where the two f32 positions fall on opposite sides of a 1/64-px
//! rounding boundary. Border: per tap, as OpenCV (the constant, or the nearest edge pixel). As
//! in OpenCV, the sign of the homogeneous coordinate is free (a homography is defined up to
//! scale); only the line that the matrix sends to infinity (w = 0) takes the border value
//! (black in replicate mode).
//!
//! OpenCV 5 moved `warpPerspective` to f32 blending; with OpenCV 4.14 this formula (taking
//! positions in f64) is bit-identical on the road frame.

pub mod cpu;
pub mod gpu;

use crate::camera::Lens;
use crate::error::{Error, Result};
use crate::frame::check_size;

/// shaders/warp.wgsl with shaders/paint.wgsl appended (`paint_of`, shared by the two).
pub const SHADER: &str = concat!(
    include_str!("../../../shaders/warp.wgsl"),
    "\n",
    include_str!("../../../shaders/paint.wgsl")
);

/// Fraction bits of a quantized source position (OpenCV's `INTER_BITS`).
pub const INTER_BITS: u32 = 5;
/// Steps per pixel of a quantized source position (OpenCV's `INTER_TAB_SIZE`).
pub const INTER_TAB_SIZE: i32 = 1 << INTER_BITS;

/// What lies outside the source image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Border {
    /// A constant value (gray uses the first channel).
    Constant([u8; 4]),
    /// The nearest edge pixel.
    Replicate,
}

impl Default for Border {
    fn default() -> Self {
        Border::Constant([0, 0, 0, 255])
    }
}

/// A warp as the host describes it: `homography` maps a source pixel (undistorted, when a lens
/// is given) to an output pixel, the matrix `cv2.warpPerspective` takes.
#[derive(Clone, Debug, PartialEq)]
pub struct WarpConfig {
    pub homography: [[f64; 3]; 3],
    pub out_width: u32,
    pub out_height: u32,
    pub border: Border,
    /// The source's lens: undistort while warping.
    pub lens: Option<Lens>,
}

/// The per-frame uniform: everything the shader needs, in f32. Built once per frame on the
/// host; a new homography costs a write of this struct, not a new pipeline.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct WarpUniform {
    /// Rows of H^-1 (output pixel to source pixel), w unused.
    pub inverse: [[f32; 4]; 3],
    /// fx, fy, cx, cy of the source lens.
    pub intrinsics: [f32; 4],
    /// skew, k1, k2, p1.
    pub distortion_a: [f32; 4],
    /// p2, k3, 1 / fx, 1 / fy (the lens model multiplies by the reciprocals: a division is
    /// several times a multiply's cost on most hardware, lavapipe's SIMD included).
    pub distortion_b: [f32; 4],
    pub src_width: u32,
    pub src_height: u32,
    pub dst_width: u32,
    pub dst_height: u32,
    pub src_stride: u32,
    pub dst_stride: u32,
    /// 0: constant, 1: replicate.
    pub border_mode: u32,
    /// Border value packed RGBA (low byte R).
    pub border_value: u32,
    /// 1 when the lens model is applied.
    pub use_lens: u32,
    /// `ROUNDING_MAGIC`'s bits (the quantization of positions).
    pub magic_bits: u32,
    pub _pad: [u32; 2],
}

/// When a frame pipeline keeps its warp's positions in a map (the CPU's `cpu::WarpMap`, the
/// GPU's run map): built once a frame's uniform equals the previous frame's (a fixed camera; a
/// homography new every frame, as an IMU's is, never pays for one), used while the uniform
/// stays, dropped when it changes. One policy, so both backends map the same frames.
#[derive(Clone, Copy, Debug, Default)]
pub struct MapPolicy {
    /// The uniform whose positions the map holds (once built).
    holds: Option<WarpUniform>,
    /// The previous frame's uniform.
    previous: Option<WarpUniform>,
}

/// What a frame does with the map ([`MapPolicy::plan`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MapPlan {
    /// Build the map from this frame's uniform first.
    pub build: bool,
    /// Warp by the map (it holds this frame's uniform, once built); else compute positions.
    pub by_map: bool,
}

impl MapPolicy {
    /// The plan for the next frame, whose warp uniform is `uniform`.
    pub fn plan(&mut self, uniform: WarpUniform) -> MapPlan {
        if self.holds != Some(uniform) {
            self.holds = None;
        }
        let build = self.holds.is_none() && self.previous == Some(uniform);
        if build {
            self.holds = Some(uniform);
        }
        self.previous = Some(uniform);
        MapPlan {
            build,
            by_map: self.holds.is_some(),
        }
    }
}

/// Inverse of a 3x3 matrix, refusing NaN, infinity and (numerically) singular matrices.
pub fn invert_homography(h: &[[f64; 3]; 3], name: &'static str) -> Result<[[f64; 3]; 3]> {
    if h.iter().flatten().any(|v| !v.is_finite()) {
        return Err(Error::matrix(name, "NaN or infinite entry"));
    }
    // glam is column-major: build from the transpose of the row-major input.
    let m = glam::DMat3::from_cols_array_2d(h).transpose();
    // The Frobenius norm: the inverse's rounding (and so every warped pixel) depends on it, and
    // the singularity test below does not.
    let scale = h.iter().flatten().map(|v| v * v).sum::<f64>().sqrt();
    if scale == 0.0 {
        return Err(Error::matrix(name, "all entries are zero"));
    }
    let normalized = m * (1.0 / scale);
    // Scale-aware: |det| over the product of the column norms is 1 for a rotation, 1/|t| for
    // a pure translation by t and 0 for a singular matrix. (|det| of the matrix over its
    // Frobenius norm cubed called a shift of 10^5 pixels "singular".) The same test as
    // `calib::files::homography_defect`, which H.json files pass.
    let columns =
        normalized.x_axis.length() * normalized.y_axis.length() * normalized.z_axis.length();
    let det = normalized.determinant();
    let ratio = det.abs() / columns;
    if ratio.is_nan() || ratio <= 1e-12 {
        return Err(Error::matrix(
            name,
            format!("singular (|det| / product of column norms = {ratio:.3e}, needs > 1e-12)"),
        ));
    }
    let inv = normalized.inverse() * (1.0 / scale);
    Ok(inv.transpose().to_cols_array_2d())
}

impl WarpConfig {
    /// Validates the spec for a source of the given size and builds the uniform.
    pub fn uniform(&self, src_width: u32, src_height: u32, rgba: bool) -> Result<WarpUniform> {
        check_size(src_width, src_height)?;
        check_size(self.out_width, self.out_height).map_err(|_| {
            Error::param(
                "output size",
                format!(
                    "{}x{} (each side must be 1..=16384)",
                    self.out_width, self.out_height
                ),
            )
        })?;
        let inv = invert_homography(&self.homography, "homography")?;
        let inverse =
            std::array::from_fn(|r| [inv[r][0] as f32, inv[r][1] as f32, inv[r][2] as f32, 0.0]);
        let (intrinsics, distortion_a, distortion_b, use_lens) = match &self.lens {
            Some(l) => {
                let d = l.dist;
                (
                    [l.fx() as f32, l.fy() as f32, l.cx() as f32, l.cy() as f32],
                    [l.skew() as f32, d.k1 as f32, d.k2 as f32, d.p1 as f32],
                    [
                        d.p2 as f32,
                        d.k3 as f32,
                        (1.0 / l.fx()) as f32,
                        (1.0 / l.fy()) as f32,
                    ],
                    1,
                )
            }
            None => ([1.0, 1.0, 0.0, 0.0], [0.0; 4], [0.0; 4], 0),
        };
        let (border_mode, border_value) = match self.border {
            Border::Constant(v) => (0, u32::from_le_bytes(v)),
            Border::Replicate => (1, 0),
        };
        let stride = |w: u32| if rgba { w } else { w.div_ceil(4) };
        Ok(WarpUniform {
            inverse,
            intrinsics,
            distortion_a,
            distortion_b,
            src_width,
            src_height,
            dst_width: self.out_width,
            dst_height: self.out_height,
            src_stride: stride(src_width),
            dst_stride: stride(self.out_width),
            border_mode,
            border_value,
            use_lens,
            magic_bits: crate::stages::ROUNDING_MAGIC.to_bits(),
            _pad: [0; 2],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degenerate_and_invalid_matrices_are_errors() {
        let singular = [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]];
        assert!(invert_homography(&singular, "H").is_err());
        let nan = [[f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(invert_homography(&nan, "H").is_err());
        let zero = [[0.0; 3]; 3];
        assert!(invert_homography(&zero, "H").is_err());
    }

    #[test]
    fn a_map_is_built_on_a_repeated_uniform_and_dropped_on_a_new_one() {
        let spec = |shift: f64| WarpConfig {
            homography: [[1.0, 0.0, shift], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            out_width: 8,
            out_height: 8,
            border: Border::Replicate,
            lens: None,
        };
        let (a, b) = (
            spec(0.0).uniform(8, 8, false).unwrap(),
            spec(1.0).uniform(8, 8, false).unwrap(),
        );
        let mut policy = MapPolicy::default();
        let plans: Vec<(bool, bool)> = [a, a, a, b, b, a, a]
            .into_iter()
            .map(|u| {
                let p = policy.plan(u);
                (p.build, p.by_map)
            })
            .collect();
        assert_eq!(
            plans,
            [
                (false, false),
                (true, true),
                (false, true),
                (false, false),
                (true, true),
                (false, false),
                (true, true)
            ]
        );
    }

    #[test]
    fn output_size_is_checked() {
        let id = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        for (w, h) in [(0, 10), (10, 0), (16385, 10)] {
            let spec = WarpConfig {
                homography: id,
                out_width: w,
                out_height: h,
                border: Border::Replicate,
                lens: None,
            };
            assert!(spec.uniform(10, 10, false).is_err(), "{w}x{h}");
        }
    }
}

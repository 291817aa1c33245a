use super::{WarpSpec, WarpUniform};
use crate::error::Result;
use crate::frame::{Gray8, Rgba8};

/// Source position of output pixel (x, y): the same f32 arithmetic, in the same order, as
/// `source_position` in shaders/warp.wgsl. `None` on the line the homography sends to
/// infinity (w = 0).
#[inline(always)]
pub fn source_position(u: &WarpUniform, x: u32, y: u32) -> Option<(f32, f32)> {
    let (mut sx, mut sy) = ([0.0f32], [0.0f32]);
    row_positions(u, x, y, &mut sx, &mut sy);
    (!sx[0].is_nan()).then_some((sx[0], sy[0]))
}

/// Source positions of output pixels x0.., y for a whole run at once: a branch-free loop the
/// compiler vectorizes. Positions on the line at infinity come out as NaN.
pub fn row_positions(u: &WarpUniform, x0: u32, y: u32, xs: &mut [f32], ys: &mut [f32]) {
    let m = &u.inverse;
    let yf = y as f32;
    let (wy, ny0, ny1) = (
        m[2][1] * yf + m[2][2],
        m[0][1] * yf + m[0][2],
        m[1][1] * yf + m[1][2],
    );
    for (i, (sx, sy)) in xs.iter_mut().zip(ys.iter_mut()).enumerate() {
        let xf = (x0 + i as u32) as i32 as f32;
        let w = m[2][0] * xf + wy;
        let inv_w = if w == 0.0 { f32::NAN } else { 1.0 / w };
        *sx = (m[0][0] * xf + ny0) * inv_w;
        *sy = (m[1][0] * xf + ny1) * inv_w;
    }
    if u.use_lens == 0 {
        return;
    }
    let [fx, fy, cx, cy] = u.intrinsics;
    let [skew, k1, k2, p1] = u.distortion_a;
    let [p2, k3, _, _] = u.distortion_b;
    for (sx, sy) in xs.iter_mut().zip(ys.iter_mut()) {
        let ny = (*sy - cy) / fy;
        let nx = (*sx - cx - skew * ny) / fx;
        let r2 = nx * nx + ny * ny;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let xd = nx * radial + 2.0 * p1 * nx * ny + p2 * (r2 + 2.0 * nx * nx);
        let yd = ny * radial + p1 * (r2 + 2.0 * ny * ny) + 2.0 * p2 * nx * ny;
        *sx = fx * xd + skew * yd + cx;
        *sy = fy * yd + cy;
    }
}

/// Bilinear taps of a source position: the top-left integer corner and the fractions, or
/// `None` when the output is the border value. Replicate mode clamps the position into the
/// image first, which gives the same result as replicating edge pixels outward.
#[inline(always)]
fn taps(u: &WarpUniform, sx: f32, sy: f32) -> Option<(i32, i32, f32, f32)> {
    let (w, h) = (u.src_width as f32, u.src_height as f32);
    let (sx, sy) = if u.border_mode == 1 {
        (sx.clamp(0.0, w - 1.0), sy.clamp(0.0, h - 1.0))
    } else {
        (sx, sy)
    };
    // NaN fails these comparisons too.
    if !(sx > -1.0 && sx < w && sy > -1.0 && sy < h) {
        return None;
    }
    let (x0, y0) = (floor_small(sx), floor_small(sy));
    Some((x0, y0, sx - x0 as f32, sy - y0 as f32))
}

/// Gray warp of `src` by `spec`.
pub fn warp_gray(src: &Gray8, spec: &WarpSpec) -> Result<Gray8> {
    let u = spec.uniform(src.width, src.height, false)?;
    Ok(warp_gray_with(src, &u))
}

crate::simd::avx2_dispatch! {
pub fn warp_gray_with(src: &Gray8, u: &WarpUniform) -> Gray8 {
    let (sw, sh) = (u.src_width as i32, u.src_height as i32);
    let border = (u.border_value & 0xff) as f32;
    let replicate = u.border_mode == 1;
    // No nearest edge exists for a position at infinity: replicate mode gives black there.
    let outside = if replicate { 0 } else { border as u8 };
    let texels = &src.data;
    let pixel = |x: i32, y: i32| -> f32 {
        if x >= 0 && x < sw && y >= 0 && y < sh {
            texels[(y * sw + x) as usize] as f32
        } else if replicate {
            texels[(y.clamp(0, sh - 1) * sw + x.clamp(0, sw - 1)) as usize] as f32
        } else {
            border
        }
    };
    let n = u.dst_width as usize;
    let mut data = vec![0u8; n * u.dst_height as usize];
    let (mut xs, mut ys) = (vec![0.0f32; n], vec![0.0f32; n]);
    // Per row: positions (vectorized), then integer corners and fractions (vectorized), then
    // the gather and interpolation (scalar), then the rounding (vectorized).
    let (mut corner, mut fx, mut fy) = (vec![0u32; n], vec![0.0f32; n], vec![0.0f32; n]);
    let mut values = vec![0.0f32; n];
    let (max_x, max_y) = ((sw - 1) as f32, (sh - 1) as f32);
    let stride = sw as usize;
    for (y, row) in data.chunks_exact_mut(n).enumerate() {
        row_positions(u, 0, y as u32, &mut xs, &mut ys);
        let all_interior = row_corners(&xs, &ys, max_x, max_y, stride, &mut corner, &mut fx, &mut fy);
        for i in 0..n {
            let c = corner[i] as usize;
            let (Some(top), Some(bottom)) = (texels.get(c..c + 2), texels.get(c + stride..c + stride + 2))
            else {
                continue;
            };
            let (ax, ay) = (fx[i], fy[i]);
            let t = top[0] as f32 * (1.0 - ax) + top[1] as f32 * ax;
            let b = bottom[0] as f32 * (1.0 - ax) + bottom[1] as f32 * ax;
            values[i] = t * (1.0 - ay) + b * ay;
        }
        for (out, &v) in row.iter_mut().zip(&values) {
            *out = quantize(v);
        }
        if all_interior {
            continue;
        }
        // Positions near or past the image edge: the border rule, pixel by pixel.
        for (x, out) in row.iter_mut().enumerate() {
            let (sx, sy) = (xs[x], ys[x]);
            if sx >= 0.0 && sy >= 0.0 && sx < max_x && sy < max_y {
                continue;
            }
            *out = match taps(u, sx, sy) {
                None => outside,
                Some((x0, y0, ax, ay)) => {
                    let top = pixel(x0, y0) * (1.0 - ax) + pixel(x0 + 1, y0) * ax;
                    let bottom = pixel(x0, y0 + 1) * (1.0 - ax) + pixel(x0 + 1, y0 + 1) * ax;
                    quantize(top * (1.0 - ay) + bottom * ay)
                }
            };
        }
    }
    Gray8 {
        width: u.dst_width,
        height: u.dst_height,
        data,
    }
}
}

/// Top-left source index and bilinear fractions of each position of a row, for positions whose
/// four taps are all inside the image (others get index 0, and the caller redoes them with the
/// border rule). Returns whether every position was interior. Branch-free, so it vectorizes.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn row_corners(
    xs: &[f32],
    ys: &[f32],
    max_x: f32,
    max_y: f32,
    stride: usize,
    corner: &mut [u32],
    fx: &mut [f32],
    fy: &mut [f32],
) -> bool {
    let mut all_interior = true;
    for i in 0..xs
        .len()
        .min(ys.len())
        .min(corner.len())
        .min(fx.len())
        .min(fy.len())
    {
        let (sx, sy) = (xs[i], ys[i]);
        // `&`, not `&&`: no branches, so the loop vectorizes.
        let interior = (sx >= 0.0) & (sy >= 0.0) & (sx < max_x) & (sy < max_y);
        all_interior &= interior;
        let (sx, sy) = if interior { (sx, sy) } else { (0.0, 0.0) };
        // Truncation is floor here: the position is non-negative. `as` would add NaN and
        // range checks that keep this loop scalar.
        // SAFETY: sx and sy are finite and in [0, 16384) (interior test, or set to 0).
        let (x0, y0): (i32, i32) = unsafe { (sx.to_int_unchecked(), sy.to_int_unchecked()) };
        fx[i] = sx - x0 as f32;
        fy[i] = sy - y0 as f32;
        corner[i] = (y0 as u32) * stride as u32 + x0 as u32;
    }
    all_interior
}

/// RGBA warp of `src` by `spec` (each channel interpolated alike).
pub fn warp_rgba(src: &Rgba8, spec: &WarpSpec) -> Result<Rgba8> {
    let u = spec.uniform(src.width, src.height, true)?;
    Ok(warp_rgba_with(src, &u))
}

crate::simd::avx2_dispatch! {
pub fn warp_rgba_with(src: &Rgba8, u: &WarpUniform) -> Rgba8 {
    let (sw, sh) = (u.src_width as i32, u.src_height as i32);
    let border = u.border_value.to_le_bytes();
    let replicate = u.border_mode == 1;
    let pixel = |x: i32, y: i32, c: usize| -> f32 {
        if x >= 0 && x < sw && y >= 0 && y < sh {
            src.data[4 * (y * sw + x) as usize + c] as f32
        } else if replicate {
            src.data[4 * (y.clamp(0, sh - 1) * sw + x.clamp(0, sw - 1)) as usize + c] as f32
        } else {
            border[c] as f32
        }
    };
    let n = u.dst_width as usize;
    let mut data = vec![0u8; 4 * n * u.dst_height as usize];
    let (mut xs, mut ys) = (vec![0.0f32; n], vec![0.0f32; n]);
    let (mut corner, mut fx, mut fy) = (vec![0u32; n], vec![0.0f32; n], vec![0.0f32; n]);
    let (max_x, max_y) = ((sw - 1) as f32, (sh - 1) as f32);
    let stride = 4 * sw as usize;
    for (y, row) in data.chunks_exact_mut(4 * n).enumerate() {
        row_positions(u, 0, y as u32, &mut xs, &mut ys);
        let all_interior =
            row_corners(&xs, &ys, max_x, max_y, sw as usize, &mut corner, &mut fx, &mut fy);
        for (i, out) in row.chunks_exact_mut(4).enumerate() {
            let c = 4 * corner[i] as usize;
            let (Some(top), Some(bottom)) =
                (src.data.get(c..c + 8), src.data.get(c + stride..c + stride + 8))
            else {
                continue;
            };
            let (ax, ay) = (fx[i], fy[i]);
            for (k, o) in out.iter_mut().enumerate() {
                let t = top[k] as f32 * (1.0 - ax) + top[k + 4] as f32 * ax;
                let b = bottom[k] as f32 * (1.0 - ax) + bottom[k + 4] as f32 * ax;
                *o = quantize(t * (1.0 - ay) + b * ay);
            }
        }
        if all_interior {
            continue;
        }
        // Positions near or past the image edge: the border rule, pixel by pixel.
        for ((out, &sx), &sy) in row.chunks_exact_mut(4).zip(&xs).zip(&ys) {
            if (sx >= 0.0) & (sy >= 0.0) & (sx < max_x) & (sy < max_y) {
                continue;
            }
            match taps(u, sx, sy) {
                None => out.copy_from_slice(&if replicate { [0, 0, 0, 255] } else { border }),
                Some((x0, y0, ax, ay)) => {
                    for (c, o) in out.iter_mut().enumerate() {
                        let top = pixel(x0, y0, c) * (1.0 - ax) + pixel(x0 + 1, y0, c) * ax;
                        let bottom =
                            pixel(x0, y0 + 1, c) * (1.0 - ax) + pixel(x0 + 1, y0 + 1, c) * ax;
                        *o = quantize(top * (1.0 - ay) + bottom * ay);
                    }
                }
            }
        }
    }
    Rgba8 {
        width: u.dst_width,
        height: u.dst_height,
        data,
    }
}
}

/// Round half to even, like WGSL's `round` and `cvRound`. For 0 <= v <= 255, v + 2^23 lands on
/// the nearest integer (default rounding mode) and its low mantissa bits are that integer: no
/// libm call (SSE2 has no roundss) and no saturating conversion, so loops over it vectorize.
#[inline(always)]
fn quantize(v: f32) -> u8 {
    const MAGIC: f32 = 8_388_608.0;
    ((v.clamp(0.0, 255.0) + MAGIC).to_bits() & 0xff) as u8
}

/// `floor` for |v| < 2^31 without a libm call (truncate, then step down for negatives).
#[inline(always)]
fn floor_small(v: f32) -> i32 {
    let t = v as i32;
    t - ((t as f32) > v) as i32
}

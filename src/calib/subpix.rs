//! Subpixel corner refinement, OpenCV's `cornerSubPix` algorithm: each pixel q of a
//! (2w+1)^2 window votes with its gradient g(q) for the point p where g(q)·(q - p) = 0,
//! weighted by a Gaussian; iterate until the move is below `epsilon`.

use crate::frame::Gray8;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SubPixConfig {
    /// Half the window side (OpenCV's winSize; 11 means a 23x23 window).
    pub half_window: usize,
    pub max_iterations: usize,
    pub epsilon: f64,
}

impl Default for SubPixConfig {
    /// The usual calibration settings: winSize (11, 11), 30 iterations, 0.001 px.
    fn default() -> Self {
        Self {
            half_window: 11,
            max_iterations: 30,
            epsilon: 0.001,
        }
    }
}

/// Bilinear sample with replicated borders (getRectSubPix's behaviour).
#[inline]
fn sample(img: &Gray8, x: f64, y: f64) -> f32 {
    let w = img.width as isize;
    let h = img.height as isize;
    let x0 = x.floor();
    let y0 = y.floor();
    let fx = (x - x0) as f32;
    let fy = (y - y0) as f32;
    let (xi, yi) = (x0 as isize, y0 as isize);
    let px = |xx: isize, yy: isize| -> f32 {
        let cx = xx.clamp(0, w - 1) as usize;
        let cy = yy.clamp(0, h - 1) as usize;
        img.data[cy * w as usize + cx] as f32
    };
    let a = px(xi, yi);
    let b = px(xi + 1, yi);
    let c = px(xi, yi + 1);
    let d = px(xi + 1, yi + 1);
    a + fx * (b - a) + fy * (c - a) + fx * fy * (a - b - c + d)
}

/// Refines every corner in place.
pub fn corner_subpix(img: &Gray8, corners: &mut [[f64; 2]], p: &SubPixConfig) {
    let half = p.half_window.max(1);
    let win = 2 * half + 1;
    let mut mask = vec![0f32; win * win];
    for i in 0..win {
        let y = (i as f32 - half as f32) / half as f32;
        let vy = (-y * y).exp();
        for j in 0..win {
            let x = (j as f32 - half as f32) / half as f32;
            mask[i * win + j] = vy * (-x * x).exp();
        }
    }
    let pw = win + 2;
    let mut patch = vec![0f32; pw * pw];
    let eps2 = p.epsilon * p.epsilon;
    for corner in corners.iter_mut() {
        let start = *corner;
        let mut ci = start;
        for _ in 0..p.max_iterations.max(1) {
            // Patch centred on ci: pixel (x, y) samples ci + (x - (pw-1)/2, y - (pw-1)/2).
            let ox = ci[0] - (pw - 1) as f64 * 0.5;
            let oy = ci[1] - (pw - 1) as f64 * 0.5;
            if ox >= 0.0
                && oy >= 0.0
                && ox + (pw as f64) < img.width as f64 - 1.0
                && oy + (pw as f64) < img.height as f64 - 1.0
            {
                // Fast path: one fractional offset for the whole patch.
                let x0 = ox.floor();
                let y0 = oy.floor();
                let fx = (ox - x0) as f32;
                let fy = (oy - y0) as f32;
                let w00 = (1.0 - fx) * (1.0 - fy);
                let w01 = fx * (1.0 - fy);
                let w10 = (1.0 - fx) * fy;
                let w11 = fx * fy;
                let stride = img.width as usize;
                let base = y0 as usize * stride + x0 as usize;
                for y in 0..pw {
                    let r0 = &img.data[base + y * stride..base + y * stride + pw + 1];
                    let r1 = &img.data[base + (y + 1) * stride..base + (y + 1) * stride + pw + 1];
                    for x in 0..pw {
                        patch[y * pw + x] = w00 * r0[x] as f32
                            + w01 * r0[x + 1] as f32
                            + w10 * r1[x] as f32
                            + w11 * r1[x + 1] as f32;
                    }
                }
            } else {
                for y in 0..pw {
                    for x in 0..pw {
                        patch[y * pw + x] = sample(img, ox + x as f64, oy + y as f64);
                    }
                }
            }
            let (mut a, mut b, mut c, mut bb1, mut bb2) = (0f64, 0f64, 0f64, 0f64, 0f64);
            for i in 0..win {
                let py = i as f64 - half as f64;
                let (mut ra, mut rb, mut rc, mut r1, mut r2) = (0f32, 0f32, 0f32, 0f32, 0f32);
                for j in 0..win {
                    let m = mask[i * win + j];
                    let tgx = patch[(i + 1) * pw + j + 2] - patch[(i + 1) * pw + j];
                    let tgy = patch[(i + 2) * pw + j + 1] - patch[i * pw + j + 1];
                    let gxx = tgx * tgx * m;
                    let gxy = tgx * tgy * m;
                    let gyy = tgy * tgy * m;
                    let px = j as f32 - half as f32;
                    // The py terms are added once per row below.
                    ra += gxx;
                    rb += gxy;
                    rc += gyy;
                    r1 += gxx * px;
                    r2 += gxy * px;
                }
                a += ra as f64;
                b += rb as f64;
                c += rc as f64;
                bb1 += r1 as f64 + rb as f64 * py;
                bb2 += r2 as f64 + rc as f64 * py;
            }
            let det = a * c - b * b;
            if det.abs() <= f64::EPSILON * f64::EPSILON {
                break;
            }
            let scale = 1.0 / det;
            let nx = ci[0] + c * scale * bb1 - b * scale * bb2;
            let ny = ci[1] - b * scale * bb1 + a * scale * bb2;
            let err = (nx - ci[0]).powi(2) + (ny - ci[1]).powi(2);
            ci = [nx, ny];
            if ci[0] < 0.0
                || ci[0] >= img.width as f64
                || ci[1] < 0.0
                || ci[1] >= img.height as f64
                || err <= eps2
            {
                break;
            }
        }
        if (ci[0] - start[0]).abs() > half as f64 || (ci[1] - start[1]).abs() > half as f64 {
            ci = start;
        }
        *corner = ci;
    }
}

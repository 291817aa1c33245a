use super::{reflect_101, Kernel};
use crate::error::Result;
use crate::frame::Gray8;

/// `cv2.GaussianBlur(src, (ksize, ksize), sigma)` on an 8-bit image.
pub fn gaussian_blur(src: &Gray8, ksize: u32, sigma: f64) -> Result<Gray8> {
    let kernel = Kernel::gaussian(ksize, sigma)?;
    Ok(blur_with_kernel(src, &kernel))
}

crate::simd::avx2_dispatch! {
pub fn blur_with_kernel(src: &Gray8, kernel: &Kernel) -> Gray8 {
    let w = src.width as usize;
    let h = src.height as usize;
    let r = kernel.radius();
    let taps: Vec<u16> = kernel.taps.iter().map(|&t| t as u16).collect();

    // Horizontal pass: exact 16-bit sums (255 * 256 fits), rows padded once so the inner
    // loops run over contiguous slices and vectorize.
    let mut horizontal = vec![0u16; w * h];
    let mut padded = vec![0u16; w + 2 * r];
    for y in 0..h {
        let row = src.row(y as u32);
        for (p, &v) in padded[r..r + w].iter_mut().zip(row) {
            *p = v as u16;
        }
        for i in (0..r).chain(w + r..w + 2 * r) {
            padded[i] = row[reflect_101(i as i64 - r as i64, w as i64)] as u16;
        }
        let out = &mut horizontal[y * w..(y + 1) * w];
        out.fill(0);
        for (j, &k) in taps.iter().enumerate() {
            for (o, &p) in out.iter_mut().zip(&padded[j..j + w]) {
                *o += k * p;
            }
        }
    }

    // Vertical pass: 32-bit sums, one rounding.
    let mut data = vec![0u8; w * h];
    let mut acc = vec![0u32; w];
    for y in 0..h {
        acc.fill(1 << 15);
        for (j, &k) in taps.iter().enumerate() {
            let sy = reflect_101(y as i64 + j as i64 - r as i64, h as i64);
            // Both factors are 16-bit: a widening multiply, which vectorizes well.
            for (a, &v) in acc.iter_mut().zip(&horizontal[sy * w..(sy + 1) * w]) {
                *a += k as u32 * v as u32;
            }
        }
        for (d, &a) in data[y * w..(y + 1) * w].iter_mut().zip(&acc) {
            *d = (a >> 16) as u8;
        }
    }
    Gray8 {
        width: src.width,
        height: src.height,
        data,
    }
}
}

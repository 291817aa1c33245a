use super::{B_WEIGHT, G_WEIGHT, R_WEIGHT, SHIFT};
use crate::frame::{Gray8, Rgba8};

#[inline]
pub fn luma(r: u8, g: u8, b: u8) -> u8 {
    ((r as u32 * R_WEIGHT + g as u32 * G_WEIGHT + b as u32 * B_WEIGHT + (1 << (SHIFT - 1)))
        >> SHIFT) as u8
}

crate::simd::avx2_dispatch! {
pub fn gray(img: &Rgba8) -> Gray8 {
    let mut data = vec![0u8; img.width as usize * img.height as usize];
    for (out, p) in data.iter_mut().zip(img.data.chunks_exact(4)) {
        *out = luma(p[0], p[1], p[2]);
    }
    Gray8 {
        width: img.width,
        height: img.height,
        data,
    }
}
}

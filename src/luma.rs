//! OpenCV's 8-bit luma: BT.601 weights in 15-bit fixed point with round-half-up,
//! `Y = (R*9798 + G*19235 + B*3735 + 2^14) >> 15` (the weights sum to 2^15, so Y never
//! overflows 255). A leaf module: the image loaders (`frame`) and the gray stage both use it.

pub const R_WEIGHT: u32 = 9798;
pub const G_WEIGHT: u32 = 19235;
pub const B_WEIGHT: u32 = 3735;
pub const SHIFT: u32 = 15;

#[inline]
pub fn luma(r: u8, g: u8, b: u8) -> u8 {
    ((r as u32 * R_WEIGHT + g as u32 * G_WEIGHT + b as u32 * B_WEIGHT + (1 << (SHIFT - 1)))
        >> SHIFT) as u8
}

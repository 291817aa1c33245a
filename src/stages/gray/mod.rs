//! `gray`: RGBA8 to 8-bit luma, bit-exact with OpenCV's `cvtColor(COLOR_BGR2GRAY)`.
//!
//! OpenCV's 8-bit path uses BT.601 weights in 15-bit fixed point with round-half-up:
//! `Y = (R*9798 + G*19235 + B*3735 + 2^14) >> 15` (the weights sum to 2^15, so Y never
//! overflows 255).

pub mod cpu;
pub mod gpu;

/// gray.wgsl with the flat kernel's words moved as `u32` (shaders/gray_words.wgsl).
pub const SHADER: &str = concat!(
    include_str!("../../../shaders/gray.wgsl"),
    include_str!("../../../shaders/gray_words.wgsl")
);

/// gray.wgsl with the flat kernel's words moved as `u64` (shaders/gray_int64.wgsl): for
/// devices with 64-bit integers only (naga rejects `u64` without them).
pub const SHADER_INT64: &str = concat!(
    include_str!("../../../shaders/gray.wgsl"),
    include_str!("../../../shaders/gray_int64.wgsl")
);

pub use crate::luma::{B_WEIGHT, G_WEIGHT, R_WEIGHT, SHIFT};

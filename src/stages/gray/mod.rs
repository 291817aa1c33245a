//! `gray`: RGBA8 to 8-bit luma, bit-exact with OpenCV's `cvtColor(COLOR_BGR2GRAY)`.
//!
//! OpenCV's 8-bit path uses BT.601 weights in 15-bit fixed point with round-half-up:
//! `Y = (R*9798 + G*19235 + B*3735 + 2^14) >> 15` (the weights sum to 2^15, so Y never
//! overflows 255).

pub mod cpu;
pub mod gpu;

pub const SHADER: &str = include_str!("../../../shaders/gray.wgsl");

pub const R_WEIGHT: u32 = 9798;
pub const G_WEIGHT: u32 = 19235;
pub const B_WEIGHT: u32 = 3735;
pub const SHIFT: u32 = 15;

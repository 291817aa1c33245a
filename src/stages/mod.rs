//! The pixel stages. Each has `shaders/<stage>.wgsl`, a GPU driver `<stage>::gpu` and a CPU
//! twin `<stage>::cpu` with the same semantics, held together by parity tests.

pub mod bands;
pub mod blur;
pub mod canny;
pub mod edge_list;
pub mod gray;
pub mod histogram;
pub mod hough;
pub mod lane_features;
pub mod segments;
pub mod warp;
pub mod words;

/// 1.5 * 2^23: an f32 `v` with |v| <= 2^22 plus this is `v` rounded to an integer (half to even,
/// the default mode) in the low mantissa bits, so `bits(v + ROUNDING_MAGIC) - bits(ROUNDING_MAGIC)`
/// is that integer. The CPU twins round so, and so do the shaders (warp positions, Hough bins):
/// lavapipe converts f32 to i32 lane by lane. The shaders take the constant from their uniform,
/// not as a literal, so that the compiler can neither fold nor reassociate the addition: as a
/// literal, every Hough vote on lavapipe fell outside the accumulator (Mesa's NIR may rewrite
/// `(a + b) + constant` as `(a + constant) + b`, which rounds `a` alone).
pub const ROUNDING_MAGIC: f32 = 12_582_912.0;

/// Every shader of the crate, by stage name, for validation and for the drivers.
pub const SHADERS: &[(&str, &str)] = &[
    ("gray", gray::SHADER),
    ("blur", blur::SHADER),
    ("warp", warp::SHADER),
    ("canny", canny::SHADER),
    ("edge_list", edge_list::SHADER),
    ("hough", hough::SHADER),
    ("histogram", histogram::SHADER),
    ("lane_features", lane_features::SHADER),
];

/// The shaders compiled only on devices with 64-bit integers (wgpu's `SHADER_INT64`), by name:
/// naga validates them under that capability alone.
pub const SHADERS_INT64: &[(&str, &str)] = &[
    ("gray_int64", gray::SHADER_INT64),
    ("blur_int64", blur::SHADER_INT64),
    ("canny_int64", canny::SHADER_INT64),
];

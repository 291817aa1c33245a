//! The pixel stages. Each has `shaders/<stage>.wgsl`, a GPU driver `<stage>::gpu` and a CPU
//! twin `<stage>::cpu` with the same semantics, held together by parity tests.

pub mod blur;
pub mod canny;
pub mod edge_list;
pub mod gray;
pub mod hough;
pub mod segments;
pub mod warp;
pub mod words;

/// Every shader of the crate, by stage name, for validation and for the drivers.
pub const SHADERS: &[(&str, &str)] = &[
    ("gray", gray::SHADER),
    ("blur", blur::SHADER),
    ("canny", canny::SHADER),
    ("warp", warp::SHADER),
];

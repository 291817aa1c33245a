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

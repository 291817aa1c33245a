//! birdseye: calibrated, metric bird's-eye views and lane measurements from road-facing camera
//! footage. Pixel stages run as WGSL compute shaders (`shaders/<stage>.wgsl`, driven by
//! `stages::<stage>::gpu`), each with a CPU twin of the same semantics (`stages::<stage>::cpu`).

pub mod batch;
pub mod bench;
pub mod calib;
pub mod camera;
pub mod departure;
pub mod error;
pub mod frame;
pub mod gpu;
pub mod imu;
pub mod json;
pub mod lanes;
pub mod luma;
pub mod overlay;
pub mod pipeline;
pub mod scene;
mod simd;
pub mod source;
pub mod stages;
pub mod vehicles;

pub use error::{Error, Result};
pub use frame::{Gray8, Rgba8};

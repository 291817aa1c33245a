//! Headless GPU context: adapter choice, device creation, and the small helpers every stage
//! driver shares (shader modules, storage buffers, readback).
//!
//! Adapter choice: a real (discrete, integrated or virtual) GPU when one exists, else a CPU
//! implementation such as lavapipe. `BIRDSEYE_ADAPTER` (a substring of the adapter's name, or
//! one of `gpu`, `cpu`) overrides it, as does the CLI's `--adapter`.

pub mod buffers;
mod context;
pub mod readback;
pub mod software;
pub mod upload;
pub mod vote;

pub use buffers::{
    bind_group, entry, storage_buffer, storage_buffer_with, uniform_buffer, GpuImage, PixelFormat,
};
pub use context::{list_adapters, AdapterSummary, GpuContext};
pub use readback::Readback;
pub use upload::UploadImage;

#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("no GPU adapter found (install a Vulkan driver, e.g. mesa-vulkan-drivers for lavapipe, or use --backend cpu)")]
    NoAdapter,
    #[error("no GPU adapter matches {wanted:?}; found: {found}")]
    NoMatchingAdapter { wanted: String, found: String },
    #[error("cannot create a device on {adapter}")]
    RequestDevice {
        adapter: String,
        #[source]
        source: wgpu::RequestDeviceError,
    },
    #[error("a second device on {adapter} needs a context that birdseye opened (GpuContext::new), not one made from the application's device")]
    NoSecondDevice { adapter: String },
    #[error("GPU buffer read-back failed")]
    Map(#[from] wgpu::BufferAsyncError),
    #[error("GPU buffer read-back could not see the mapped bytes")]
    MapRange(#[from] wgpu::MapRangeError),
    #[error("GPU buffer read-back was abandoned before the device answered")]
    MapAbandoned,
    #[error("waiting for the GPU failed")]
    Poll(#[from] wgpu::PollError),
    #[error("{what} needs {needed} bytes, but the device allows at most {limit}")]
    TooLarge {
        what: &'static str,
        needed: u64,
        limit: u64,
    },
    /// An error the device reported (validation, out of memory, internal), caught by the
    /// context's handler instead of wgpu's default panic.
    #[error("the GPU reported an error: {description}")]
    Device { description: String },
    #[error("the GPU device was lost: {reason}")]
    DeviceLost { reason: String },
    #[error("canny hysteresis did not settle in {rounds} rounds")]
    HysteresisDiverged { rounds: u32 },
}

/// Number of workgroups of `size` needed to cover `n` items.
pub fn groups(n: u32, size: u32) -> u32 {
    n.div_ceil(size)
}

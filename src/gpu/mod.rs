//! Headless GPU context: adapter choice, device creation, and the small helpers every stage
//! driver shares (shader modules, storage buffers, readback).
//!
//! Adapter choice: a real (discrete, integrated or virtual) GPU when one exists, else a CPU
//! implementation such as lavapipe. `BIRDSEYE_ADAPTER` (a substring of the adapter's name, or
//! one of `gpu`, `cpu`) overrides it, as does the CLI's `--adapter`.

pub mod buffers;

use std::sync::Arc;

pub use buffers::{GpuImage, PixelFormat};

#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("no GPU adapter found (install a Vulkan driver, e.g. mesa-vulkan-drivers for lavapipe, or use --backend cpu)")]
    NoAdapter,
    #[error("no GPU adapter matches {wanted:?}; found: {found}")]
    NoMatchingAdapter { wanted: String, found: String },
    #[error("cannot create a device on {adapter}: {reason}")]
    RequestDevice { adapter: String, reason: String },
    #[error("GPU buffer readback failed: {0}")]
    Readback(String),
    #[error("GPU device lost or poll failed: {0}")]
    Poll(String),
    #[error("{what} needs {needed} bytes, but the device allows at most {limit}")]
    TooLarge {
        what: &'static str,
        needed: u64,
        limit: u64,
    },
    #[error("GPU validation error: {0}")]
    Validation(String),
}

/// Summary of one adapter, as `birdseye info` prints it.
#[derive(Clone, Debug)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
}

impl std::fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ({}, {}, driver {})",
            self.name, self.backend, self.device_type, self.driver
        )
    }
}

fn summarize(info: &wgpu::AdapterInfo) -> AdapterSummary {
    AdapterSummary {
        name: info.name.clone(),
        backend: format!("{:?}", info.backend),
        device_type: format!("{:?}", info.device_type),
        driver: if info.driver_info.is_empty() {
            info.driver.clone()
        } else {
            format!("{} {}", info.driver, info.driver_info)
        },
    }
}

fn instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    // Vulkan first (lavapipe in CI); GL/Metal/DX12 where they are the only option.
    if std::env::var_os("WGPU_BACKEND").is_none() {
        desc.backends = wgpu::Backends::VULKAN
            | wgpu::Backends::METAL
            | wgpu::Backends::DX12
            | wgpu::Backends::GL;
    }
    wgpu::Instance::new(desc)
}

/// Every adapter the instance can see.
pub fn list_adapters() -> Vec<AdapterSummary> {
    let instance = instance();
    pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()))
        .iter()
        .map(|a| summarize(&a.get_info()))
        .collect()
}

fn rank(info: &wgpu::AdapterInfo) -> u32 {
    let device = match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 40,
        wgpu::DeviceType::IntegratedGpu => 30,
        wgpu::DeviceType::VirtualGpu => 20,
        wgpu::DeviceType::Other => 10,
        wgpu::DeviceType::Cpu => 5,
    };
    let backend = match info.backend {
        wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 2,
        _ => 0,
    };
    device + backend
}

/// A device and queue, shared by every stage driver built on it.
#[derive(Clone)]
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter: AdapterSummary,
    pub limits: wgpu::Limits,
    pub timestamps: bool,
    _instance: Arc<wgpu::Instance>,
}

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuContext")
            .field("adapter", &self.adapter)
            .finish()
    }
}

impl GpuContext {
    /// Picks the adapter named by `BIRDSEYE_ADAPTER`, else the best one found.
    pub fn new() -> Result<Self, GpuError> {
        let wanted = std::env::var("BIRDSEYE_ADAPTER").ok();
        Self::with_adapter(wanted.as_deref())
    }

    /// `wanted`: `None` for the best adapter, `gpu` for a hardware one, `cpu` for a software
    /// one, or a case-insensitive substring of the adapter's name (e.g. `llvmpipe`).
    pub fn with_adapter(wanted: Option<&str>) -> Result<Self, GpuError> {
        let instance = instance();
        let mut adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
        if adapters.is_empty() {
            return Err(GpuError::NoAdapter);
        }
        adapters.sort_by_key(|a| std::cmp::Reverse(rank(&a.get_info())));
        let chosen = match wanted.map(str::trim).filter(|w| !w.is_empty()) {
            None => adapters.into_iter().next(),
            Some(w) => {
                let w_lower = w.to_ascii_lowercase();
                let found = adapters
                    .iter()
                    .map(|a| a.get_info().name)
                    .collect::<Vec<_>>()
                    .join(", ");
                let pick = adapters.into_iter().find(|a| {
                    let info = a.get_info();
                    match w_lower.as_str() {
                        "gpu" => info.device_type != wgpu::DeviceType::Cpu,
                        "cpu" => info.device_type == wgpu::DeviceType::Cpu,
                        _ => info.name.to_ascii_lowercase().contains(&w_lower),
                    }
                });
                if pick.is_none() {
                    return Err(GpuError::NoMatchingAdapter {
                        wanted: w.to_string(),
                        found,
                    });
                }
                pick
            }
        };
        let adapter = chosen.ok_or(GpuError::NoAdapter)?;
        let summary = summarize(&adapter.get_info());
        let timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let required_features = if timestamps {
            wgpu::Features::TIMESTAMP_QUERY
        } else {
            wgpu::Features::empty()
        };
        // Ask for what the adapter offers: big frames need big storage buffers.
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("birdseye"),
            required_features,
            required_limits: limits.clone(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| GpuError::RequestDevice {
            adapter: summary.name.clone(),
            reason: e.to_string(),
        })?;
        Ok(Self {
            device,
            queue,
            adapter: summary,
            limits,
            timestamps,
            _instance: Arc::new(instance),
        })
    }

    /// Compiles one of the crate's WGSL files.
    pub fn shader(&self, label: &str, source: &str) -> wgpu::ShaderModule {
        self.device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            })
    }

    /// A compute pipeline with an automatic layout.
    pub fn compute_pipeline(
        &self,
        label: &str,
        module: &wgpu::ShaderModule,
        entry_point: &str,
    ) -> wgpu::ComputePipeline {
        self.device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(label),
                layout: None,
                module,
                entry_point: Some(entry_point),
                compilation_options: Default::default(),
                cache: None,
            })
    }

    /// Records one compute pass with `f` and submits it.
    pub fn run_pass(&self, label: &str, f: impl FnOnce(&mut wgpu::ComputePass<'_>)) {
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(label),
                timestamp_writes: None,
            });
            f(&mut pass);
        }
        self.queue.submit([encoder.finish()]);
    }

    /// Blocks until all submitted work is done.
    pub fn wait(&self) -> Result<(), GpuError> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| GpuError::Poll(e.to_string()))
    }

    /// Checks a storage buffer size against the device's limits.
    pub fn check_buffer_size(&self, what: &'static str, bytes: u64) -> Result<(), GpuError> {
        let limit = self
            .limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size.min(u32::MAX as u64));
        if bytes > limit {
            return Err(GpuError::TooLarge {
                what,
                needed: bytes,
                limit,
            });
        }
        Ok(())
    }
}

/// Number of workgroups of `size` needed to cover `n` items.
pub fn groups(n: u32, size: u32) -> u32 {
    n.div_ceil(size)
}

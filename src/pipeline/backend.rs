//! Where the pixel stages run: the CPU twins, or a GPU context. The choice is made here, once,
//! from the user's wish (`auto`, `gpu`, `cpu`) and what the machine offers; everything above
//! the library (the CLI, an application) holds a [`Backend`] and never names a stage's driver.

use crate::error::Result;
use crate::gpu::GpuContext;

/// What the user asked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BackendChoice {
    /// A real GPU when one exists; otherwise the CPU twins (a software rasterizer such as
    /// lavapipe runs the shaders on the same cores, slower than the twins).
    #[default]
    Auto,
    /// A GPU adapter, software ones included (CI tests the GPU path on lavapipe).
    Gpu,
    /// The CPU twins.
    Cpu,
}

/// The stages' home for a run.
#[derive(Clone, Debug)]
#[allow(clippy::large_enum_variant)] // one per run, never in a collection
pub enum Backend {
    Cpu,
    Gpu(GpuContext),
}

impl Backend {
    /// Resolves a choice. `adapter` narrows the GPU adapter (`gpu`, `cpu` or part of its
    /// name). With `Auto`, a missing adapter or a software-only one falls back to the CPU,
    /// and the returned note says so in one line (for the caller to print).
    pub fn choose(choice: BackendChoice, adapter: Option<&str>) -> Result<(Self, Option<String>)> {
        match choice {
            BackendChoice::Cpu => Ok((Backend::Cpu, None)),
            BackendChoice::Gpu => Ok((Backend::Gpu(GpuContext::with_adapter(adapter)?), None)),
            BackendChoice::Auto => match GpuContext::with_adapter(adapter) {
                // An adapter named explicitly is taken as it is, software or not.
                Ok(ctx) if adapter.is_some() || !ctx.adapter.software => {
                    Ok((Backend::Gpu(ctx), None))
                }
                Ok(ctx) => Ok((
                    Backend::Cpu,
                    Some(format!(
                        "note: the only GPU adapter is a software rasterizer ({}); running the CPU twins, which are faster there (--backend gpu to use it anyway)",
                        ctx.adapter.name
                    )),
                )),
                // No adapter, none matching, or no device: the CPU twins do the same work.
                Err(e) => Ok((
                    Backend::Cpu,
                    Some(format!("note: {e}; running on the CPU")),
                )),
            },
        }
    }

    /// A backend on a device and queue the application already has.
    pub fn from_device(device: wgpu::Device, queue: wgpu::Queue, info: &wgpu::AdapterInfo) -> Self {
        Backend::Gpu(GpuContext::from_device(device, queue, info))
    }

    pub fn gpu(&self) -> Option<&GpuContext> {
        match self {
            Backend::Cpu => None,
            Backend::Gpu(ctx) => Some(ctx),
        }
    }

    /// One line for logs and summaries: `cpu` or `gpu: <adapter>`.
    pub fn describe(&self) -> String {
        match self {
            Backend::Cpu => "cpu".into(),
            Backend::Gpu(ctx) => format!("gpu: {}", ctx.adapter),
        }
    }
}

//! Arguments shared by every command: backend choice and small parsers.

use birdseye::gpu::GpuContext;
use birdseye::Result;

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Backend {
    /// GPU when an adapter exists, else the CPU twins.
    #[default]
    Auto,
    Gpu,
    Cpu,
}

#[derive(clap::Args, Debug, Clone)]
pub struct BackendArg {
    /// Where the pixel stages run.
    #[arg(long, value_enum, default_value_t = Backend::Auto, env = "BIRDSEYE_BACKEND")]
    pub backend: Backend,
    /// GPU adapter to use: `gpu`, `cpu` (a software one such as lavapipe) or part of its name.
    #[arg(long, env = "BIRDSEYE_ADAPTER")]
    pub adapter: Option<String>,
}

impl BackendArg {
    /// The GPU context to use, or `None` for the CPU path. With `auto` and no adapter, says so
    /// in one line and goes on with the CPU.
    pub fn context(&self) -> Result<Option<GpuContext>> {
        match self.backend {
            Backend::Cpu => Ok(None),
            Backend::Gpu => Ok(Some(GpuContext::with_adapter(self.adapter.as_deref())?)),
            Backend::Auto => match GpuContext::with_adapter(self.adapter.as_deref()) {
                Ok(ctx) => Ok(Some(ctx)),
                Err(e) => {
                    eprintln!("note: {e}; running on the CPU");
                    Ok(None)
                }
            },
        }
    }
}

/// Parses `x,y`.
pub fn parse_point(s: &str) -> std::result::Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 2 {
        return Err(format!("expected x,y, got {s:?}"));
    }
    let x: f64 = parts[0]
        .trim()
        .parse()
        .map_err(|_| format!("bad number in {s:?}"))?;
    let y: f64 = parts[1]
        .trim()
        .parse()
        .map_err(|_| format!("bad number in {s:?}"))?;
    if !x.is_finite() || !y.is_finite() {
        return Err(format!("non-finite coordinate in {s:?}"));
    }
    Ok([x, y])
}

/// Parses `WxH`.
pub fn parse_size(s: &str) -> std::result::Result<[u32; 2], String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("expected WxH, got {s:?}"))?;
    let w: u32 = w
        .trim()
        .parse()
        .map_err(|_| format!("bad width in {s:?}"))?;
    let h: u32 = h
        .trim()
        .parse()
        .map_err(|_| format!("bad height in {s:?}"))?;
    Ok([w, h])
}

//! The device and queue every stage driver shares, the adapter choice, and the error
//! handlers that turn the device's complaints into values.

use std::collections::HashMap;
use std::hash::Hash;
use std::sync::{Arc, Mutex};

use super::GpuError;

/// Summary of one adapter, as `birdseye info` prints it.
#[derive(Clone, Debug)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    /// A software rasterizer (lavapipe, llvmpipe, WARP) running on the host's cores.
    pub software: bool,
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
        software: info.device_type == wgpu::DeviceType::Cpu,
    }
}

/// Mesa's Vulkan drivers print "error: XDG_RUNTIME_DIR is invalid or not set" on every start
/// when the variable is missing (headless machines, CI). It is no error of ours; give Mesa a
/// private directory so users do not see it. Done once, before the first instance.
fn quiet_mesa_runtime_dir() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let valid = std::env::var_os("XDG_RUNTIME_DIR")
            .map(std::path::PathBuf::from)
            .is_some_and(|d| d.is_dir());
        if valid {
            return;
        }
        let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
        let dir = std::env::temp_dir().join(format!("birdseye-runtime-{user}"));
        if std::fs::create_dir_all(&dir).is_ok() {
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
            }
            // Before any wgpu or Mesa thread exists that could read the environment.
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    });
}

fn instance() -> wgpu::Instance {
    quiet_mesa_runtime_dir();
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    // Vulkan first (lavapipe in CI); GL/Metal/DX12 where they are the only option.
    if std::env::var_os("WGPU_BACKEND").is_none() {
        desc.backends = wgpu::Backends::VULKAN
            | wgpu::Backends::METAL
            | wgpu::Backends::DX12
            | wgpu::Backends::GL;
    }
    // wgpu checks every indirect dispatch's group counts against the device's limits with a
    // compute dispatch of its own ahead of it. The crate's indirect arguments are written by
    // its own kernels (Canny's hysteresis control, the Hough vote's and peaks' sizing), each
    // bounded below the limit that the stage checks on the host when it binds, so the check
    // adds nothing but its cost: on lavapipe a dispatch is about 20 us however small, and the
    // check doubles each of the frame's 16 hysteresis rounds, most of which have nothing
    // left to do (the scratch timing of 64 indirect dispatches of zero groups: 1.57 ms with
    // it, 0.06 ms without; the bench's edges pass 6.7-7.7 -> 6.1-6.5 ms a frame). It stays on
    // where WGPU_VALIDATION_INDIRECT_CALL asks for it.
    if std::env::var_os("WGPU_VALIDATION_INDIRECT_CALL").is_none() {
        desc.flags
            .remove(wgpu::InstanceFlags::VALIDATION_INDIRECT_CALL);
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
///
/// The context installs an uncaptured-error handler and a device-lost callback, so that a
/// validation error or a lost device becomes a [`GpuError`] returned by the next
/// [`check`](Self::check) (every pipeline wait calls it) instead of wgpu's default panic.
#[derive(Clone)]
pub struct GpuContext {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter: AdapterSummary,
    pub limits: wgpu::Limits,
    pub timestamps: bool,
    /// Whether storage buffers may be mapped for writing (wgpu's `MAPPABLE_PRIMARY_BUFFERS`,
    /// asked for on adapters that share the host's memory: `UploadImage` writes frames there).
    pub maps_storage: bool,
    /// Whether the shaders get the subgroup vote (shaders/vote.wgsl) or its fallback.
    subgroup_vote: bool,
    /// Whether the stages may run their 64-bit-integer kernels (`stages::SHADERS_INT64`).
    int64: bool,
    health: Arc<Health>,
    _instance: Option<Arc<wgpu::Instance>>,
    /// The adapter this context's device was opened on, for [`another_device`](Self::another_device).
    source_adapter: Option<wgpu::Adapter>,
}

/// What the device's callbacks reported, and the shader modules and compute pipelines built on
/// it so far, for every later stage driver to reuse.
#[derive(Default)]
struct Health {
    error: Mutex<Option<String>>,
    lost: Mutex<Option<String>>,
    /// By (label, WGSL source).
    modules: Mutex<HashMap<(String, String), wgpu::ShaderModule>>,
    /// By (module, entry point).
    compiled: Mutex<HashMap<(wgpu::ShaderModule, String), wgpu::ComputePipeline>>,
}

/// A lock whose holder panicked still guards a consistent map: entries are only ever added.
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// The value under `key`, made by `make` the first time.
fn cached<K: Hash + Eq, V: Clone>(
    map: &Mutex<HashMap<K, V>>,
    key: K,
    make: impl FnOnce() -> V,
) -> V {
    lock(map).entry(key).or_insert_with(make).clone()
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
        Self::open(Arc::new(instance), adapter)
    }

    /// A second device on this context's adapter, with the same features and limits: wgpu
    /// gives a device one queue, and a queue runs its submissions one after another, so frames
    /// that are to run beside each other need a device each (`pipeline::GpuQueues`). Its
    /// shader modules and pipelines are its own, built anew. A context made by
    /// [`from_device`](Self::from_device) has no adapter to open one on.
    pub fn another_device(&self) -> Result<Self, GpuError> {
        match (&self._instance, &self.source_adapter) {
            (Some(instance), Some(adapter)) => {
                let mut other = Self::open(Arc::clone(instance), adapter.clone())?;
                // The same kernels as this context's (a test's choice of the fallbacks kept).
                other.subgroup_vote &= self.subgroup_vote;
                other.int64 &= self.int64;
                Ok(other)
            }
            _ => Err(GpuError::NoSecondDevice {
                adapter: self.adapter.name.clone(),
            }),
        }
    }

    fn open(instance: Arc<wgpu::Instance>, adapter: wgpu::Adapter) -> Result<Self, GpuError> {
        let summary = summarize(&adapter.get_info());
        let timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        let mut required_features = if timestamps {
            wgpu::Features::TIMESTAMP_QUERY
        } else {
            wgpu::Features::empty()
        };
        // Subgroups where offered: the shaders' vote (shaders/vote.wgsl) needs them.
        required_features |= adapter.features() & wgpu::Features::SUBGROUP;
        // 64-bit integers where offered: gray's flat kernel and the blur's inner tiles move two
        // words a load and a store with them, Canny's edge map two words a store
        // (shaders/*_int64.wgsl).
        required_features |= adapter.features() & wgpu::Features::SHADER_INT64;
        // Frames written straight into the kernels' buffer where the device's memory is the
        // host's (src/gpu/upload.rs); on a discrete GPU such a buffer would be slow to read.
        let shares_host_memory = matches!(
            adapter.get_info().device_type,
            wgpu::DeviceType::Cpu | wgpu::DeviceType::IntegratedGpu
        );
        if shares_host_memory {
            required_features |= adapter.features() & wgpu::Features::MAPPABLE_PRIMARY_BUFFERS;
        }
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
        .map_err(|source| GpuError::RequestDevice {
            adapter: summary.name.clone(),
            source,
        })?;
        let mut ctx = Self::from_device(device, queue, &adapter.get_info());
        ctx._instance = Some(instance);
        ctx.source_adapter = Some(adapter);
        Ok(ctx)
    }

    /// Runs on a device and queue the application already has (its adapter's info for the
    /// reports). The stages need only the WebGPU defaults; bigger frames need the adapter's
    /// storage-buffer limits on the device.
    pub fn from_device(device: wgpu::Device, queue: wgpu::Queue, info: &wgpu::AdapterInfo) -> Self {
        let health = Arc::new(Health::default());
        let on_error = Arc::clone(&health);
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut slot) = on_error.error.lock() {
                slot.get_or_insert_with(|| e.to_string());
            }
        }));
        let on_lost = Arc::clone(&health);
        device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut slot) = on_lost.lost.lock() {
                slot.get_or_insert_with(|| format!("{reason:?}: {message}"));
            }
        });
        Self {
            limits: device.limits(),
            timestamps: device.features().contains(wgpu::Features::TIMESTAMP_QUERY),
            maps_storage: device
                .features()
                .contains(wgpu::Features::MAPPABLE_PRIMARY_BUFFERS),
            subgroup_vote: device.features().contains(wgpu::Features::SUBGROUP),
            int64: device.features().contains(wgpu::Features::SHADER_INT64),
            device,
            queue,
            adapter: summarize(info),
            health,
            _instance: None,
            source_adapter: None,
        }
    }

    /// The first error the device reported since the last check, or its loss.
    pub fn check(&self) -> Result<(), GpuError> {
        if let Some(reason) = self.health.lost.lock().ok().and_then(|s| s.clone()) {
            return Err(GpuError::DeviceLost { reason });
        }
        if let Some(description) = self.health.error.lock().ok().and_then(|mut s| s.take()) {
            return Err(GpuError::Device { description });
        }
        Ok(())
    }

    /// Whether the device-lost callback has run (the device is gone for good).
    pub fn is_lost(&self) -> bool {
        self.health.lost.lock().map_or(true, |s| s.is_some())
    }

    /// Compute pipelines compiled on this context so far. Each (shader, entry point) is
    /// compiled once per context, whatever the number of stage drivers, frame pipelines or
    /// one-shot calls built on it (tests hold that).
    pub fn pipelines_built(&self) -> usize {
        lock(&self.health.compiled).len()
    }

    /// Compiles one of the crate's WGSL files with the vote appended (shaders/vote.wgsl, or its
    /// fallback where the device has no subgroups), once per context: a second driver of the
    /// same stage (a one-shot call, another frame pipeline) gets the same module.
    ///
    /// Buffer bounds checks stay as wgpu makes them (the driver's robust access, or naga's);
    /// two of naga's guards are left out, which the crate's shaders do not need: a counter that
    /// bounds every loop, and the guards of integer division against a zero or -1 divisor.
    /// Callgrind, four of the bench's whole frames on lavapipe: 789 -> 755 million instructions
    /// (the lane features' window loop 118 -> 102). Crate-private: only the crate's own WGSL,
    /// whose loops all end and whose divisors are nonzero constants or values above 1, comes
    /// here.
    pub(crate) fn shader(&self, label: &str, source: &str) -> wgpu::ShaderModule {
        let source = super::vote::with_vote(source, self.subgroup_vote);
        cached(
            &self.health.modules,
            (label.to_string(), source.clone()),
            // SAFETY: `create_shader_module_trusted` asks that the shader's loops terminate
            // and that no integer division divides by zero or overflows (INT_MIN / -1) once
            // those checks are off. Every loop of shaders/*.wgsl runs a counter to a bound
            // or clears a bit of a word each time round (canny.wgsl's edge lists), or, in
            // lane_features.wgsl's `ones_below` / `ones_above`, adds at least one to a count
            // capped by the loop's test; every divisor is a nonzero literal except blur.wgsl's
            // reflection `period`, which is at least 2 there.
            || unsafe {
                self.device.create_shader_module_trusted(
                    wgpu::ShaderModuleDescriptor {
                        label: Some(label),
                        source: wgpu::ShaderSource::Wgsl(source.into()),
                    },
                    wgpu::ShaderRuntimeChecks {
                        force_loop_bounding: false,
                        int_div_checks: false,
                        ..wgpu::ShaderRuntimeChecks::checked()
                    },
                )
            },
        )
    }

    /// A stage's shader in the variant this context runs: `int64` (its `stages::SHADERS_INT64`
    /// entry) where [`int64`](Self::int64) is on, else `words`; and whether it took `int64`,
    /// whose kernels bind their buffers again as 64-bit pairs.
    pub(crate) fn stage_shader(
        &self,
        label: &str,
        words: &str,
        int64: &str,
    ) -> (wgpu::ShaderModule, bool) {
        if self.int64 {
            (self.shader(&format!("{label} int64"), int64), true)
        } else {
            (self.shader(label, words), false)
        }
    }

    /// Whether the shaders compiled on this context vote across subgroups (shaders/vote.wgsl):
    /// the device has subgroups, and [`with_subgroup_vote`](Self::with_subgroup_vote) did not
    /// turn it off.
    pub fn subgroup_vote(&self) -> bool {
        self.subgroup_vote
    }

    /// The same device and queue, its stages compiled with the subgroup vote (`on`, where the
    /// device has subgroups) or with its fallback: for tests and benchmarks of both.
    pub fn with_subgroup_vote(&self, on: bool) -> Self {
        let mut ctx = self.clone();
        ctx.subgroup_vote = on && self.device.features().contains(wgpu::Features::SUBGROUP);
        ctx
    }

    /// Whether the stages run their 64-bit-integer kernels (`stages::SHADERS_INT64`): the device
    /// has wgpu's `SHADER_INT64`, and [`with_int64`](Self::with_int64) did not turn them off.
    pub fn int64(&self) -> bool {
        self.int64
    }

    /// The same device and queue, its stages using their 64-bit-integer kernels (`on`, where
    /// the device has 64-bit integers) or the 32-bit ones: for tests and benchmarks of both.
    pub fn with_int64(&self, on: bool) -> Self {
        let mut ctx = self.clone();
        ctx.int64 = on
            && self
                .device
                .features()
                .contains(wgpu::Features::SHADER_INT64);
        ctx
    }

    /// A compute pipeline with an automatic layout, compiled once per (module, entry point):
    /// on lavapipe a large kernel takes tens to hundreds of milliseconds to compile, which a
    /// one-shot call would otherwise pay every time.
    pub fn compute_pipeline(
        &self,
        label: &str,
        module: &wgpu::ShaderModule,
        entry_point: &str,
    ) -> wgpu::ComputePipeline {
        cached(
            &self.health.compiled,
            (module.clone(), entry_point.to_string()),
            || {
                self.device
                    .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                        label: Some(label),
                        layout: None,
                        module,
                        entry_point: Some(entry_point),
                        compilation_options: Default::default(),
                        cache: None,
                    })
            },
        )
    }

    pub fn encoder(&self, label: &str) -> wgpu::CommandEncoder {
        self.device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) })
    }

    /// Records one compute pass with `f` and submits it.
    pub fn run_pass(
        &self,
        label: &str,
        f: impl FnOnce(&mut wgpu::ComputePass<'_>),
    ) -> wgpu::SubmissionIndex {
        let mut encoder = self.encoder(label);
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some(label),
                timestamp_writes: None,
            });
            f(&mut pass);
        }
        self.queue.submit([encoder.finish()])
    }

    /// Blocks until `submission` (or, with `None`, everything submitted) is done, then reports
    /// any error the device raised meanwhile.
    pub fn wait_for(&self, submission: Option<wgpu::SubmissionIndex>) -> Result<(), GpuError> {
        self.device.poll(wgpu::PollType::Wait {
            submission_index: submission,
            timeout: None,
        })?;
        self.check()
    }

    /// Blocks until all submitted work is done.
    pub fn wait(&self) -> Result<(), GpuError> {
        self.wait_for(None)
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

//! Device and adapter: chosen from the environment (`WGPU_BACKEND`, `WGPU_ADAPTER_NAME`,
//! `WGPU_POWER_PREF`), with the adapter's own limits requested (wgpu's defaults are lower:
//! lavapipe offers 128 MiB storage bindings). Functions take a [`GpuContext`]; nothing in the
//! library creates one behind the caller's back.

use super::error::GpuError;

/// What the user sees of an adapter.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AdapterSummary {
    /// Adapter name, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)".
    pub name: String,
    /// Backend, e.g. "Vulkan".
    pub backend: String,
    /// Device type, e.g. "Cpu", "DiscreteGpu".
    pub device_type: String,
    /// Driver and driver info.
    pub driver: String,
}

impl AdapterSummary {
    fn of(a: &wgpu::Adapter) -> Self {
        let i = a.get_info();
        Self {
            name: i.name,
            backend: format!("{:?}", i.backend),
            device_type: format!("{:?}", i.device_type),
            driver: format!("{} {}", i.driver, i.driver_info).trim().to_string(),
        }
    }
}

impl std::fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ({}, {}, {})",
            self.name, self.backend, self.device_type, self.driver
        )
    }
}

/// An instance over the backends `WGPU_BACKEND` names (all by default).
pub fn instance_from_env() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

fn backends() -> wgpu::Backends {
    wgpu::Backends::from_env().unwrap_or(wgpu::Backends::all())
}

/// The names `WGPU_BACKEND` may list (comma-separated) in this build, and those
/// `WGPU_POWER_PREF` may take.
const BACKEND_NAMES: [&str; 6] = ["vulkan", "vk", "metal", "mtl", "dx12", "d3d12"];
const POWER_PREFS: [&str; 3] = ["high", "low", "none"];

/// Checks the adapter-selecting variables: wgpu itself ignores a misspelt one silently, which
/// leaves a user wondering why no adapter (or another one) was chosen.
pub fn check_environment() -> Result<(), GpuError> {
    let bad = |var: &'static str, value: String, allowed: &[&str]| GpuError::BadEnvironment {
        var,
        value,
        allowed: allowed.join(", "),
    };
    if let Ok(v) = std::env::var("WGPU_BACKEND") {
        let known = |b: &str| BACKEND_NAMES.contains(&b.trim().to_lowercase().as_str());
        if v.trim().is_empty() || !v.split(',').all(known) {
            return Err(bad("WGPU_BACKEND", v, &BACKEND_NAMES));
        }
    }
    if let Ok(v) = std::env::var("WGPU_POWER_PREF") {
        if !POWER_PREFS.contains(&v.to_lowercase().as_str()) {
            return Err(bad("WGPU_POWER_PREF", v, &POWER_PREFS));
        }
    }
    Ok(())
}

/// Why no adapter was found, with what the machine has when `WGPU_BACKEND` filtered it out.
fn no_adapter(reason: String) -> GpuError {
    let Ok(filter) = std::env::var("WGPU_BACKEND") else {
        return GpuError::NoAdapter(reason);
    };
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    desc.backends = wgpu::Backends::all();
    let all =
        pollster::block_on(wgpu::Instance::new(desc).enumerate_adapters(wgpu::Backends::all()));
    let available: Vec<String> = all
        .iter()
        .map(|a| {
            let i = a.get_info();
            format!("{} ({:?})", i.name, i.backend)
        })
        .collect();
    GpuError::FilteredOut {
        filter,
        available: if available.is_empty() {
            "none".into()
        } else {
            available.join(", ")
        },
    }
}

/// Every adapter the instance sees.
pub fn list_adapters(instance: &wgpu::Instance) -> Vec<AdapterSummary> {
    pollster::block_on(instance.enumerate_adapters(backends()))
        .iter()
        .map(AdapterSummary::of)
        .collect()
}

/// An open device with its queue and the adapter it came from.
pub struct GpuContext {
    /// The adapter.
    pub adapter: wgpu::Adapter,
    /// The device, with the adapter's limits.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// Description for manifests and messages.
    pub summary: AdapterSummary,
    /// The pipeline cache every pipeline of the device is compiled with, if one is attached.
    cache: Option<AttachedCache>,
    /// The smallest subgroup of the device, if it has subgroup operations and the swarm
    /// kernels use them ([`Self::subgroup_lanes`]).
    subgroup_lanes: Option<u32>,
}

/// A pipeline cache attached to a device, and what keeps its data when the device closes.
struct AttachedCache {
    cache: wgpu::PipelineCache,
    keep: Box<dyn Fn(Vec<u8>) + Send + Sync>,
}

/// What became of the data offered to [`GpuContext::attach_pipeline_cache`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CacheSeed {
    /// No data was offered: the cache starts empty.
    Empty,
    /// The data was accepted.
    Used,
    /// The data was refused (another driver's, an older wgpu's, or damaged) and the cache
    /// starts empty.
    Ignored,
}

impl GpuContext {
    /// Opens the adapter the environment selects: the first whose name contains
    /// `WGPU_ADAPTER_NAME` (case-insensitive) if set, else wgpu's choice for the power
    /// preference `WGPU_POWER_PREF` (default high performance).
    pub fn from_env(instance: &wgpu::Instance) -> Result<Self, GpuError> {
        let wanted = std::env::var("WGPU_ADAPTER_NAME").ok();
        Self::open(instance, wanted.as_deref())
    }

    /// Opens the first adapter whose name contains `wanted` (case-insensitive), or, without
    /// a name, wgpu's choice for the power preference `WGPU_POWER_PREF` (default high
    /// performance). The Python package's `Device(adapter=...)` names one this way.
    pub fn open(instance: &wgpu::Instance, wanted: Option<&str>) -> Result<Self, GpuError> {
        check_environment()?;
        let adapter = match wanted {
            Some(wanted) if !wanted.is_empty() => {
                let all = pollster::block_on(instance.enumerate_adapters(backends()));
                let w = wanted.to_lowercase();
                let names: Vec<String> = all.iter().map(|a| a.get_info().name).collect();
                all.into_iter()
                    .find(|a| a.get_info().name.to_lowercase().contains(&w))
                    .ok_or_else(|| GpuError::NoMatchingAdapter {
                        wanted: wanted.to_string(),
                        available: if names.is_empty() {
                            "none".into()
                        } else {
                            names.join(", ")
                        },
                    })?
            }
            _ => {
                let power_preference = wgpu::PowerPreference::from_env()
                    .unwrap_or(wgpu::PowerPreference::HighPerformance);
                pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
                    power_preference,
                    force_fallback_adapter: false,
                    compatible_surface: None,
                    apply_limit_buckets: false,
                }))
                .map_err(|e| no_adapter(e.to_string()))?
            }
        };
        Self::from_adapter(adapter)
    }

    /// Opens a device on `adapter` with the adapter's own limits.
    pub fn from_adapter(adapter: wgpu::Adapter) -> Result<Self, GpuError> {
        let desc = wgpu::DeviceDescriptor {
            label: Some("magswarm"),
            required_limits: adapter.limits(),
            // Pipeline caches where the backend has them (Vulkan): attach_pipeline_cache;
            // subgroups where the device has them: subgroup_lanes.
            required_features: adapter.features()
                & (wgpu::Features::PIPELINE_CACHE | wgpu::Features::SUBGROUP),
            ..Default::default()
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&desc))
            .map_err(|e| GpuError::RequestDevice(e.to_string()))?;
        let summary = AdapterSummary::of(&adapter);
        let min_lanes = adapter.get_info().subgroup_min_size;
        let subgroup_lanes = (device.features().contains(wgpu::Features::SUBGROUP)
            && min_lanes > 0)
            .then_some(min_lanes);
        Ok(Self {
            adapter,
            device,
            queue,
            summary,
            cache: None,
            subgroup_lanes,
        })
    }

    /// The smallest subgroup the device runs, where it has subgroup operations: the fused
    /// swarm kernels then copy a tile's nodes once per subgroup instead of once per lane
    /// (`gpu::tile_copy`); the steps are the same bit for bit. None: no subgroups, or
    /// [`Self::disable_subgroups`].
    pub fn subgroup_lanes(&self) -> Option<u32> {
        self.subgroup_lanes
    }

    /// The kernels compiled from now on copy tiles lane by lane, as on a device without
    /// subgroups (the tests compare the two copies).
    pub fn disable_subgroups(&mut self) {
        self.subgroup_lanes = None;
    }

    /// Attaches a pipeline cache, seeded with `data` (from an earlier run's
    /// [`Self::attach_pipeline_cache`] `keep`), to every pipeline compiled from now on; when
    /// the device closes, `keep` receives the cache's data. None (nothing attached) where the
    /// device has no pipeline caches (every backend but Vulkan). Data the driver or wgpu
    /// refuses is ignored ([`CacheSeed::Ignored`]), never an error.
    pub fn attach_pipeline_cache(
        &mut self,
        data: Option<&[u8]>,
        keep: Box<dyn Fn(Vec<u8>) + Send + Sync>,
    ) -> Option<CacheSeed> {
        if !self
            .device
            .features()
            .contains(wgpu::Features::PIPELINE_CACHE)
        {
            return None;
        }
        let make = |data: Option<&[u8]>, fallback: bool| {
            let internal = self.device.push_error_scope(wgpu::ErrorFilter::Internal);
            let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
            let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
            // SAFETY: wgpu checks the data's header (its magic, version, backend, the
            // adapter's key and the data's length, not a hash of the body) before the driver
            // sees it, and the driver checks its own header (vendor, device, driver UUID).
            // A damaged body is kept from the driver by the caller: the pipeline cache file
            // carries its own checksum (engine::pipeline_cache).
            let cache = unsafe {
                self.device
                    .create_pipeline_cache(&wgpu::PipelineCacheDescriptor {
                        label: Some("magswarm pipelines"),
                        data,
                        fallback,
                    })
            };
            let failed = pollster::block_on(oom.pop()).is_some()
                | pollster::block_on(scope.pop()).is_some()
                | pollster::block_on(internal.pop()).is_some();
            (!failed).then_some(cache)
        };
        let (cache, seed) = match data {
            None => (make(None, true)?, CacheSeed::Empty),
            Some(d) => match make(Some(d), false) {
                Some(c) => (c, CacheSeed::Used),
                None => (make(None, true)?, CacheSeed::Ignored),
            },
        };
        self.cache = Some(AttachedCache { cache, keep });
        Some(seed)
    }

    /// The attached pipeline cache, for pipeline descriptors.
    pub fn pipeline_cache(&self) -> Option<&wgpu::PipelineCache> {
        self.cache.as_ref().map(|c| &c.cache)
    }

    /// Bytes a single storage binding may hold on this device.
    pub fn max_binding_bytes(&self) -> u64 {
        let l = self.device.limits();
        l.max_storage_buffer_binding_size.min(l.max_buffer_size)
    }

    /// Runs `f` with the device's validation and out-of-memory errors captured in error scopes
    /// and returned as [`GpuError::Device`] / [`GpuError::OutOfMemory`]: outside a scope wgpu's
    /// default handler panics on them (a buffer over a binding limit, say), and no input may
    /// make magswarm panic. `what` names the work in the message.
    pub fn checked<T>(
        &self,
        what: &str,
        f: impl FnOnce() -> Result<T, GpuError>,
    ) -> Result<T, GpuError> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let result = f();
        let v = pollster::block_on(validation.pop());
        let o = pollster::block_on(oom.pop());
        if o.is_some() {
            return Err(GpuError::OutOfMemory {
                what: what.to_string(),
            });
        }
        if let Some(e) = v {
            return Err(GpuError::Device {
                what: what.to_string(),
                message: e.to_string(),
            });
        }
        result
    }

    /// Waits for all submitted work.
    pub fn wait(&self) -> Result<(), GpuError> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| GpuError::Readback(e.to_string()))
    }

    /// A command encoder holding one compute pass that `record` fills, both labelled `label`;
    /// the caller appends its copies and submits it.
    pub fn encode_pass(
        &self,
        label: &str,
        record: impl FnOnce(&mut wgpu::ComputePass<'_>),
    ) -> wgpu::CommandEncoder {
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(label) });
        record(&mut enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some(label),
            timestamp_writes: None,
        }));
        enc
    }
}

impl Drop for GpuContext {
    /// Hands the pipeline cache's data to its keeper (the next run's seed).
    fn drop(&mut self) {
        if let Some(c) = self.cache.take() {
            if let Some(data) = c.cache.get_data() {
                (c.keep)(data);
            }
        }
    }
}

//! One GPU device per process (docs/python.md, "Devices"): `magswarm.Device(adapter=...)`
//! opens one explicitly; otherwise the first call that wants a GPU opens the one the
//! environment selects (`WGPU_BACKEND`, `WGPU_ADAPTER_NAME`, `WGPU_POWER_PREF`, as for the
//! CLI) and every later call reuses it, with the field kernel compiled once.

use std::sync::{Arc, Mutex, OnceLock};

use glam::DVec3;

use magswarm::engine::{Backend, Engine};
use magswarm::gpu::derive::DerivePipeline;
use magswarm::gpu::field::{default_chunk, FieldPipeline, FieldRecord, FieldRun};
use magswarm::gpu::{instance_from_env, GpuContext, GpuError};
use magswarm::physics::{Actuator, CuboidMagnet};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::DeviceError;

/// An open device, the field kernel compiled on it, and the buffers of the last magnets it
/// evaluated (kept, so that repeated calls on the same magnets allocate nothing: the per-call
/// cost on 1,000 points is then a dispatch and a readback; docs/python.md, "Speed").
pub struct Opened {
    /// The device.
    pub ctx: Arc<GpuContext>,
    /// The B-and-Jacobian kernel (every `getB`/`getJ` call uses it).
    pub field: FieldPipeline,
    /// The last magnets and their buffers, at the device's largest chunk.
    pub run: Mutex<Option<(Vec<CuboidMagnet>, FieldRun)>>,
    /// The derived-quantities kernel (grad |B|, force) of `field_map`, compiled on first use.
    derive: Mutex<Option<Arc<DerivePipeline>>>,
}

impl Opened {
    /// The float32 records of the field of `actuator` at `points` (B and the Jacobian, or B
    /// alone, by the record type), on buffers reused while the magnets stay the same.
    pub fn eval_raw<T: FieldRecord>(
        &self,
        actuator: &Actuator,
        points: &[DVec3],
    ) -> Result<Vec<T>, GpuError> {
        let mut cache = self.run.lock().unwrap_or_else(|e| e.into_inner());
        let stale = cache.as_ref().is_none_or(|(m, _)| *m != actuator.magnets);
        if stale {
            *cache = None; // free the old buffers before allocating new ones
            let capacity = default_chunk(&self.ctx, actuator.magnets.len());
            let run = FieldRun::new(&self.ctx, &self.field, actuator, capacity)?;
            *cache = Some((actuator.magnets.clone(), run));
        }
        let (_, run) = cache.as_ref().expect("filled above");
        let mut raw = Vec::with_capacity(points.len());
        run.run_all(&self.ctx, &self.field, actuator, points, &mut raw)?;
        Ok(raw)
    }
}

impl Opened {
    /// The derived-quantities kernel, compiled on the first call and kept.
    pub fn derive(&self) -> Result<Arc<DerivePipeline>, GpuError> {
        let mut cache = self.derive.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(d) = cache.as_ref() {
            return Ok(d.clone());
        }
        let d = Arc::new(DerivePipeline::new(&self.ctx)?);
        *cache = Some(d.clone());
        Ok(d)
    }

    fn open(adapter: Option<&str>) -> Result<Self, GpuError> {
        let ctx = GpuContext::open(&instance_from_env(), adapter)?;
        let field = FieldPipeline::new(&ctx)?;
        Ok(Self {
            ctx: Arc::new(ctx),
            field,
            run: Mutex::new(None),
            derive: Mutex::new(None),
        })
    }
}

/// A GPU device (wgpu adapter) for magswarm's float32 kernels.
#[pyclass(frozen, module = "magswarm")]
pub struct Device {
    pub inner: Arc<Opened>,
}

#[pymethods]
impl Device {
    /// Opens the first adapter whose name contains `adapter` (case-insensitive), or the one
    /// the environment selects when `adapter` is None.
    #[new]
    #[pyo3(signature = (adapter = None))]
    fn new(py: Python<'_>, adapter: Option<String>) -> PyResult<Self> {
        let opened = py
            .detach(|| Opened::open(adapter.as_deref()))
            .map_err(|e| match e {
                GpuError::NoMatchingAdapter { wanted, available } => DeviceError::new_err(format!(
                    "Device(adapter='{wanted}') matches no adapter; available: {available}"
                )),
                e => device_error(e),
            })?;
        Ok(Self {
            inner: Arc::new(opened),
        })
    }

    /// The adapter's name, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)".
    #[getter]
    fn name(&self) -> String {
        self.inner.ctx.summary.name.clone()
    }

    /// The graphics API, e.g. "Vulkan".
    #[getter]
    fn backend(&self) -> String {
        self.inner.ctx.summary.backend.clone()
    }

    /// "DiscreteGpu", "IntegratedGpu", "Cpu" (lavapipe), ...
    #[getter]
    fn device_type(&self) -> String {
        self.inner.ctx.summary.device_type.clone()
    }

    /// Name, API, type and driver in one line (what manifests record).
    #[getter]
    fn adapter(&self) -> String {
        self.inner.ctx.summary.to_string()
    }

    fn __repr__(&self) -> String {
        format!("magswarm.Device('{}')", self.inner.ctx.summary)
    }
}

/// Why the process's default device could not be opened, and whether `auto` may fall back
/// to the CPU path (not for a misspelt variable: that is the user's to fix, as in the CLI).
#[derive(Clone)]
struct Failure {
    message: String,
    fatal: bool,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

static DEFAULT: OnceLock<Result<Arc<Opened>, Failure>> = OnceLock::new();

fn default_device(py: Python<'_>) -> Result<Arc<Opened>, Failure> {
    py.detach(|| {
        DEFAULT
            .get_or_init(|| {
                Opened::open(std::env::var("WGPU_ADAPTER_NAME").ok().as_deref())
                    .map(Arc::new)
                    .map_err(|e| Failure {
                        fatal: e.is_bad_environment(),
                        message: e.to_string(),
                    })
            })
            .clone()
    })
}

/// A GPU error as a Python exception.
pub fn device_error(e: GpuError) -> PyErr {
    DeviceError::new_err(e.to_string())
}

/// `backend=` parsed as the library parses it, with the CLI's words for a bad value.
pub fn parse_backend(s: &str) -> PyResult<Backend> {
    s.parse::<Backend>()
        .map_err(|e| PyValueError::new_err(e.to_string()))
}

/// What a call runs on.
pub struct Chosen {
    /// The backend asked for.
    pub backend: Backend,
    /// The device, when the call runs on a GPU.
    pub device: Option<Arc<Opened>>,
    /// Notes for the user (a fallback), shown as Python warnings.
    pub notes: Vec<String>,
}

impl Chosen {
    /// The engine layer's view of the choice.
    pub fn engine(&self) -> Engine {
        match &self.device {
            Some(d) => Engine::Gpu(d.ctx.clone()),
            None => Engine::Cpu,
        }
    }
}

/// Resolves `backend=` and `device=` as `--backend` is resolved: `cpu` is the f64 path,
/// `gpu` a device or an error, `auto` a device if there is one, else the CPU path and a note.
pub fn choose(py: Python<'_>, backend: &str, device: Option<&Device>) -> PyResult<Chosen> {
    let backend = parse_backend(backend)?;
    if let Some(d) = device {
        if backend == Backend::Cpu {
            return Err(PyValueError::new_err(
                "device= was given with backend='cpu'; pass backend='gpu' (or 'auto') to use \
                 the device, or leave device out",
            ));
        }
        return Ok(Chosen {
            backend,
            device: Some(d.inner.clone()),
            notes: Vec::new(),
        });
    }
    // The engine layer's policy of `backend`, on the process's default device.
    let (device, note) = magswarm::engine::choose_device(
        backend,
        "backend='auto'",
        || default_device(py),
        |f: &Failure| f.fatal,
    )
    .map_err(|f| DeviceError::new_err(f.message))?;
    let notes = note.into_iter().collect();
    Ok(Chosen {
        backend,
        device,
        notes,
    })
}

//! `--backend auto|gpu|cpu`: which engine a command uses.

use std::sync::Arc;

use crate::gpu::{instance_from_env, GpuContext, GpuError};

/// The `--backend` choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Backend {
    /// A GPU if one exists (lavapipe counts), else the CPU path, said once on stderr.
    #[default]
    Auto,
    /// The GPU (float32); an error if there is no adapter.
    Gpu,
    /// The f64 CPU reference, on all cores.
    Cpu,
}

impl Backend {
    /// Every choice with its word, as the command line and the Python package spell it, and
    /// its help.
    pub const ALL: [(Self, &'static str, &'static str); 3] = [
        (
            Self::Auto,
            "auto",
            "a GPU if one exists (lavapipe counts), else the CPU path, said once on stderr",
        ),
        (
            Self::Gpu,
            "gpu",
            "the GPU (float32); an error if there is no adapter",
        ),
        (Self::Cpu, "cpu", "the f64 CPU reference, on all cores"),
    ];
}

crate::choice::named_choice!(Backend, "backend");

/// The one policy of `backend` for every front end (the CLI's `--backend`, the Python
/// package's `backend=`): `cpu` opens nothing; `gpu` opens a device with `open` or fails; `auto`
/// takes a device where `open` finds one, else the CPU path with a note that says why (spelt
/// with `asked`, the front end's words for the choice), except where the failure is `fatal`
/// (a misspelt variable: the user's to fix, not a reason to fall back).
pub fn choose_device<D, E: std::fmt::Display>(
    b: Backend,
    asked: &str,
    open: impl FnOnce() -> Result<D, E>,
    fatal: impl Fn(&E) -> bool,
) -> Result<(Option<D>, Option<String>), E> {
    match b {
        Backend::Cpu => Ok((None, None)),
        Backend::Gpu => open().map(|d| (Some(d), None)),
        Backend::Auto => match open() {
            Ok(d) => Ok((Some(d), None)),
            Err(e) if fatal(&e) => Err(e),
            Err(e) => Ok((
                None,
                Some(format!(
                    "{asked} found no GPU ({e}); using the f64 CPU path"
                )),
            )),
        },
    }
}

/// The engine a command runs on.
pub enum Engine {
    /// The f64 CPU path.
    Cpu,
    /// An open GPU device, shared: the Python package opens one per process and hands it to
    /// every call.
    Gpu(Arc<GpuContext>),
}

impl Engine {
    /// Resolves `--backend`: opens the device the environment selects (`WGPU_BACKEND`,
    /// `WGPU_ADAPTER_NAME`, `WGPU_POWER_PREF`) for `gpu` and `auto`. With `auto` and no adapter
    /// the CPU path is chosen and the returned note says why; a misspelt variable is an error
    /// either way (it is the user's to fix, not a reason to fall back).
    pub fn resolve(b: Backend) -> Result<(Self, Option<String>), GpuError> {
        let open = || GpuContext::from_env(&instance_from_env());
        let (ctx, note) = choose_device(b, "--backend auto", open, GpuError::is_bad_environment)?;
        Ok(match ctx {
            None => (Self::Cpu, note),
            Some(ctx) => Self::with_cache(ctx),
        })
    }

    /// The GPU engine of `ctx` with the pipeline cache attached, and its note (a cache file
    /// that was refused).
    fn with_cache(mut ctx: GpuContext) -> (Self, Option<String>) {
        let note = super::pipeline_cache::attach(&mut ctx);
        (Self::Gpu(Arc::new(ctx)), note)
    }

    /// The device, for the GPU engine.
    pub fn gpu(&self) -> Option<&GpuContext> {
        match self {
            Self::Cpu => None,
            Self::Gpu(c) => Some(c),
        }
    }

    /// Whether the engine is a GPU adapter that is itself a CPU device (lavapipe, llvmpipe,
    /// SwiftShader): per-dispatch overhead then dominates small jobs.
    pub fn is_cpu_device(&self) -> bool {
        self.gpu()
            .is_some_and(|c| c.adapter.get_info().device_type == wgpu::DeviceType::Cpu)
    }

    /// "cpu" or "gpu".
    pub fn backend_name(&self) -> &'static str {
        match self {
            Self::Cpu => "cpu",
            Self::Gpu(_) => "gpu",
        }
    }

    /// Adapter description.
    pub fn adapter(&self) -> String {
        match self {
            Self::Cpu => format!(
                "cpu ({} threads)",
                std::thread::available_parallelism()
                    .map(|n| n.get())
                    .unwrap_or(1)
            ),
            Self::Gpu(c) => c.summary.to_string(),
        }
    }

    /// "f64" or "f32".
    pub fn precision(&self) -> &'static str {
        match self {
            Self::Cpu => "f64",
            Self::Gpu(_) => "f32",
        }
    }
}

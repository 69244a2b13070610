//! `--backend auto|gpu|cpu`: which engine a command uses.

use clap::ValueEnum;

use magswarm::gpu::{instance_from_env, GpuContext, GpuError};

/// The `--backend` choice.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum Backend {
    /// A GPU if one exists (lavapipe counts), else the CPU path, said once on stderr.
    Auto,
    /// The GPU (float32); an error if there is no adapter.
    Gpu,
    /// The f64 CPU reference, on all cores.
    Cpu,
}

/// The engine a command runs on.
pub enum Engine {
    /// The f64 CPU path.
    Cpu,
    /// An open GPU device.
    Gpu(Box<GpuContext>),
}

impl Engine {
    /// Resolves `--backend`.
    pub fn resolve(b: Backend) -> Result<Self, GpuError> {
        match b {
            Backend::Cpu => Ok(Self::Cpu),
            Backend::Gpu => Ok(Self::Gpu(Box::new(GpuContext::from_env(
                &instance_from_env(),
            )?))),
            Backend::Auto => match GpuContext::from_env(&instance_from_env()) {
                // A misspelt variable is the user's to fix, not a reason to fall back.
                Err(e @ GpuError::BadEnvironment { .. }) => Err(e),
                Ok(ctx) => Ok(Self::Gpu(Box::new(ctx))),
                Err(e) => {
                    eprintln!("note: --backend auto found no GPU ({e}); using the f64 CPU path");
                    Ok(Self::Cpu)
                }
            },
        }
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

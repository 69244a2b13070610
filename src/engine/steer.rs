//! The engine of a steering ensemble, and the policy that picks it: the one place where
//! `--backend auto` decides for steering (the swarm's policy is `SwarmEngines`'s).

use super::{Backend, Engine};
use crate::gpu::swarm::SwarmPipeline;
use crate::gpu::swarm_plan::check_worlds_fit;
use crate::gpu::GpuError;

/// From this many worlds, `--backend auto` runs a steering ensemble on a GPU; fewer run on the
/// f64 CPU path, one world per core, where a segment's round trip to the device (one per
/// microscope exposure, docs/gpu.md "Steering between exposures") costs more than its steps.
/// Measured on lavapipe with 2 cores (`bench steer`, the Fig. 18 closed loop, 2 s; GPU / CPU
/// world steps/s): 0.24 / 0.53 M at 64 worlds, 0.48 / 0.45 M at 256, 0.69 / 0.45 M at 1000.
pub const STEER_GPU_MIN_WORLDS: usize = 256;

/// A steering ensemble's engine: the f64 CPU path (one world per core), or a GPU with the
/// swarm kernels that step its worlds (`steer::gpu`).
pub struct SteerEngine {
    /// The engine.
    pub engine: Engine,
    /// The swarm kernels, on a GPU.
    pub swarm: Option<SwarmPipeline>,
    /// What `auto` chose, for the user (no GPU found).
    pub note: Option<String>,
}

/// Why a steering ensemble's engine could not be had.
#[derive(Debug, thiserror::Error)]
pub enum SteerEngineError {
    /// No device of the kind asked for, or it failed to open.
    #[error(transparent)]
    Device(GpuError),
    /// The ensemble's buffers outgrow the device (too many worlds).
    #[error(transparent)]
    TooLarge(GpuError),
    /// The swarm kernels did not compile on the device.
    #[error("the swarm kernels: {0}")]
    Kernels(GpuError),
}

/// The engine `backend` gives an ensemble of `worlds` worlds of `magnets` magnets: `auto`
/// takes a GPU from [`STEER_GPU_MIN_WORLDS`] worlds.
pub fn steer_engine(
    backend: Backend,
    worlds: usize,
    magnets: usize,
) -> Result<SteerEngine, SteerEngineError> {
    steer_engine_with(backend, worlds >= STEER_GPU_MIN_WORLDS, worlds, magnets)
}

/// As [`steer_engine`], `auto_gpu` saying whether `auto` takes a GPU where there is one
/// (`bench steer` times any size on the GPU). The ensemble's size is checked against the
/// device before the kernels are compiled and before any world exists on the host.
pub fn steer_engine_with(
    backend: Backend,
    auto_gpu: bool,
    worlds: usize,
    magnets: usize,
) -> Result<SteerEngine, SteerEngineError> {
    if backend == Backend::Cpu || (backend == Backend::Auto && !auto_gpu) {
        return Ok(SteerEngine {
            engine: Engine::Cpu,
            swarm: None,
            note: None,
        });
    }
    let (engine, note) = Engine::resolve(backend).map_err(SteerEngineError::Device)?;
    let swarm = match engine.gpu() {
        Some(ctx) => {
            check_worlds_fit(ctx, worlds, magnets).map_err(SteerEngineError::TooLarge)?;
            Some(SwarmPipeline::new(ctx).map_err(SteerEngineError::Kernels)?)
        }
        None => None,
    };
    Ok(SteerEngine {
        engine,
        swarm,
        note,
    })
}

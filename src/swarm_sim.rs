//! Runs a swarm on either engine (the f64 CPU path or the float32 GPU kernels) and hands the
//! recorded frames to the caller: the one loop behind `magswarm swarm`, `basin` and
//! `bench swarm`.

use crate::gpu::swarm::{SwarmPipeline, SwarmRun};
use crate::gpu::{GpuContext, GpuError};
use crate::physics::Actuator;
use crate::swarm::run::{CpuSwarm, SwarmSetup};
use crate::swarm::step::RobotState;

/// Where the robots are advanced.
pub enum SwarmEngine<'a> {
    /// f64 on all CPU cores.
    Cpu(Box<CpuSwarm>),
    /// float32 on the device.
    Gpu {
        /// Device.
        ctx: &'a GpuContext,
        /// Kernels.
        pipeline: &'a SwarmPipeline,
        /// Buffers.
        run: Box<SwarmRun>,
    },
}

impl<'a> SwarmEngine<'a> {
    /// The CPU engine at `setup`'s initial state.
    pub fn cpu(setup: &SwarmSetup) -> Self {
        Self::Cpu(Box::new(CpuSwarm::new(setup)))
    }

    /// The GPU engine at `setup`'s initial state.
    pub fn gpu(
        ctx: &'a GpuContext,
        pipeline: &'a SwarmPipeline,
        actuator: &Actuator,
        setup: &SwarmSetup,
    ) -> Result<Self, GpuError> {
        Ok(Self::Gpu {
            ctx,
            pipeline,
            run: Box::new(SwarmRun::new(ctx, pipeline, actuator, setup)?),
        })
    }

    /// Advances by `steps` steps.
    pub fn advance(
        &mut self,
        actuator: &Actuator,
        setup: &SwarmSetup,
        steps: u64,
    ) -> Result<(), GpuError> {
        match self {
            Self::Cpu(c) => {
                c.advance(actuator, setup, steps);
                Ok(())
            }
            Self::Gpu { ctx, pipeline, run } => run.advance(ctx, pipeline, steps),
        }
    }

    /// How the field is evaluated at the robots, for manifests and logs.
    pub fn field_evaluation(&self) -> String {
        match self {
            Self::Cpu(_) => "direct at every robot (f64)".into(),
            Self::Gpu { run, .. } => run.field_evaluation(),
        }
    }

    /// Current states.
    pub fn states(&self) -> Result<Vec<RobotState>, GpuError> {
        match self {
            Self::Cpu(c) => Ok(c.states.clone()),
            Self::Gpu { ctx, run, .. } => run.read_states(ctx),
        }
    }
}

/// A frame callback: the step and every robot's state after it.
pub type FrameFn<'f> = dyn FnMut(u64, &[RobotState]) -> std::io::Result<()> + 'f;

/// Runs `total_steps` steps in batches of `frame_every`, calling `progress(done, total)` after
/// each batch and, when given, `frame(step, states)` at step 0 and after each batch. Without a
/// frame callback the states are read back only once, at the end.
pub fn simulate(
    engine: &mut SwarmEngine,
    actuator: &Actuator,
    setup: &SwarmSetup,
    total_steps: u64,
    frame_every: u64,
    mut frame: Option<&mut FrameFn>,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Vec<RobotState>, SimulateError> {
    let mut done = 0u64;
    // The states of the latest frame (the final ones once the loop ends, when recorded).
    let mut latest = None;
    if let Some(f) = frame.as_mut() {
        let states = engine.states()?;
        f(0, &states)?;
        latest = Some(states);
    }
    while done < total_steps {
        let n = frame_every.min(total_steps - done);
        engine.advance(actuator, setup, n)?;
        done += n;
        if let Some(f) = frame.as_mut() {
            let states = engine.states()?;
            f(done, &states)?;
            latest = Some(states);
        }
        progress(done, total_steps);
    }
    match latest {
        Some(states) => Ok(states),
        None => Ok(engine.states()?),
    }
}

/// Why a simulation stopped.
#[derive(Debug, thiserror::Error)]
pub enum SimulateError {
    /// The device failed.
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// A frame could not be written.
    #[error("cannot write a frame: {0}")]
    Io(#[from] std::io::Error),
}

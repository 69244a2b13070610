//! Runs a swarm on either engine (the f64 CPU path or the float32 GPU kernels) and hands the
//! recorded frames to the caller: the one loop behind `magswarm swarm`, `basin` and
//! `bench swarm`.

use std::cell::Cell;

use super::field::{evaluator_on, FIGURE_CHUNK_POINTS};
use super::{Backend, Engine, Evaluator};
use crate::gpu::field::{default_chunk, FieldPipeline};
use crate::gpu::swarm::{StepProfile, SwarmPipeline, SwarmRun};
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

    /// Advances by `steps` steps with every GPU dispatch submitted alone and timed
    /// ([`crate::gpu::swarm::StepProfile`], `bench swarm --breakdown`); `None` on the CPU
    /// engine, which has no dispatches (and does not advance).
    pub fn advance_profiled(&mut self, steps: u64) -> Result<Option<StepProfile>, GpuError> {
        match self {
            Self::Cpu(_) => Ok(None),
            Self::Gpu { ctx, pipeline, run } => {
                run.advance_profiled(ctx, pipeline, steps).map(Some)
            }
        }
    }

    /// How the field is evaluated at the robots, for manifests and logs.
    pub fn field_evaluation(&self) -> String {
        match self {
            Self::Cpu(_) => "direct at every robot (f64)".into(),
            Self::Gpu { run, .. } => run.field_evaluation(),
        }
    }

    /// Output frames of `every` steps that one [`Self::advance_frames`] call takes: many on
    /// a fused GPU run (one dispatch and one readback for all), else one.
    pub fn frames_per_batch(&self, every: u64) -> u64 {
        match self {
            Self::Gpu { run, .. } => run.frames_per_dispatch(every),
            _ => 1,
        }
    }

    /// Advances by `frames` x `every` steps and returns the states after each `every`.
    pub fn advance_frames(
        &mut self,
        actuator: &Actuator,
        setup: &SwarmSetup,
        frames: u64,
        every: u64,
    ) -> Result<Vec<Vec<RobotState>>, GpuError> {
        if let Self::Gpu { ctx, pipeline, run } = self {
            return run.advance_frames(ctx, pipeline, frames, every);
        }
        (0..frames)
            .map(|_| {
                self.advance(actuator, setup, every)?;
                self.states()
            })
            .collect()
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

/// The default scene's 200 robots for 50 ms on the f64 CPU path:
///
/// ```
/// use magswarm::engine::{simulate, SwarmEngine};
/// use magswarm::scene::Scene;
/// use magswarm::swarm::run::{workspace_convergence_point, SwarmSetup};
///
/// let scene = Scene::default_scene();
/// let mut spec = scene.swarm.clone().expect("the default scene has robots");
/// spec.simulation.duration = 0.05;
/// let cp = workspace_convergence_point(&scene.actuator, &spec.workspace).map(|c| c.position);
/// let setup = SwarmSetup::new(&spec, cp);
/// let mut engine = SwarmEngine::cpu(&setup);
/// let steps = spec.simulation.steps();
/// let states = simulate(&mut engine, &scene.actuator, &setup, steps, steps, None, &mut |_, _| {})?;
/// assert_eq!(states.len(), spec.robot_count());
/// # Ok::<(), magswarm::engine::swarm::SimulateError>(())
/// ```
///
/// Runs `total_steps` steps in batches of `frame_every`, calling `progress(done, total)` after
/// each batch and, when given, `frame(step, states)` at step 0 and after each batch. Without a
/// frame callback the states are read back only once, at the end.
pub fn simulate(
    engine: &mut SwarmEngine,
    actuator: &Actuator,
    setup: &SwarmSetup,
    total_steps: u64,
    frame_every: u64,
    frame: Option<&mut FrameFn>,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Vec<RobotState>, SimulateError> {
    let mut done = 0u64;
    let every = frame_every.max(1);
    let Some(f) = frame else {
        // No frames: as many steps per call as the engine takes in one batch of frames.
        while done < total_steps {
            let n = (every * engine.frames_per_batch(every)).min(total_steps - done);
            engine.advance(actuator, setup, n)?;
            done += n;
            progress(done, total_steps);
        }
        return Ok(engine.states()?);
    };
    // The states of the latest frame (the final ones once the loop ends).
    let mut latest = engine.states()?;
    f(0, &latest)?;
    while done < total_steps {
        let left = total_steps - done;
        if left < every {
            engine.advance(actuator, setup, left)?;
            done += left;
            latest = engine.states()?;
            f(done, &latest)?;
        } else {
            let frames = engine.frames_per_batch(every).min(left / every);
            for states in engine.advance_frames(actuator, setup, frames, every)? {
                done += every;
                f(done, &states)?;
                latest = states;
            }
        }
        progress(done, total_steps);
    }
    Ok(latest)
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

/// The engine of `--backend` for a swarm, with the kernels it needs, and the policy that picks
/// it: with `auto` a GPU when there is one (lavapipe included: with the field interpolated
/// over the workspace tiles it is ahead of the f64 path from a few robots, docs/gpu.md "Many
/// steps per dispatch"), and the CPU path for a swarm the GPU refuses (limits, validation, out
/// of memory).
pub struct SwarmEngines {
    engine: Engine,
    swarm: Option<SwarmPipeline>,
    field: Option<FieldPipeline>,
    auto: bool,
    fell_back: Cell<bool>,
    cpu: Engine,
    /// Steps per fused GPU dispatch for every run these engines make (None: the run's own).
    steps_per_dispatch: Option<u32>,
}

impl SwarmEngines {
    /// Resolves `backend` and compiles the kernels. Returns the notes for the user.
    pub fn new(backend: Backend) -> Result<(Self, Vec<String>), GpuError> {
        let (engine, note) = Engine::resolve(backend)?;
        Ok((Self::on(engine, backend)?, note.into_iter().collect()))
    }

    /// The same policy on an engine already resolved for `backend` (the Python package keeps
    /// one device per process); the kernels are compiled on the engine's device.
    pub fn on(engine: Engine, backend: Backend) -> Result<Self, GpuError> {
        let (swarm, field) = match engine.gpu() {
            Some(ctx) => (
                Some(SwarmPipeline::new(ctx)?),
                Some(FieldPipeline::new(ctx)?),
            ),
            None => (None, None),
        };
        Ok(Self {
            engine,
            swarm,
            field,
            auto: backend == Backend::Auto,
            fell_back: Cell::new(false),
            cpu: Engine::Cpu,
            steps_per_dispatch: None,
        })
    }

    /// Every GPU run these engines make takes `k` steps per fused dispatch (None: its own
    /// default); a run whose device cannot take `k` is an error, never a fallback.
    pub fn with_steps_per_dispatch(mut self, k: Option<u32>) -> Self {
        self.steps_per_dispatch = k;
        self
    }

    /// Whether basins of many designs run batched ([`run_basins`]): the GPU engine.
    pub fn batches(&self) -> bool {
        self.engine.gpu().is_some()
    }

    /// The engine the swarm really ran on (for manifests and summaries).
    pub fn effective(&self) -> &Engine {
        if self.fell_back.get() {
            &self.cpu
        } else {
            &self.engine
        }
    }

    /// A swarm engine at `setup`'s initial state, and a note when `auto` had to fall back to
    /// the CPU path.
    pub fn swarm_engine(
        &self,
        actuator: &Actuator,
        setup: &SwarmSetup,
    ) -> Result<(SwarmEngine<'_>, Option<String>), GpuError> {
        let (Some(ctx), Some(p)) = (self.engine.gpu(), &self.swarm) else {
            return Ok((SwarmEngine::cpu(setup), None));
        };
        match SwarmEngine::gpu(ctx, p, actuator, setup) {
            Ok(mut e) => {
                if let SwarmEngine::Gpu { run, .. } = &mut e {
                    run.set_steps_per_dispatch(self.steps_per_dispatch)?;
                }
                Ok((e, None))
            }
            Err(e) if self.auto && refused(&e) => {
                self.fell_back.set(true);
                Ok((
                    SwarmEngine::cpu(setup),
                    Some(format!(
                        "--backend auto: the GPU cannot take this swarm ({e}); using the f64 CPU path"
                    )),
                ))
            }
            Err(e) => Err(e),
        }
    }

    /// A field evaluator on the same engine (for figures), chunks of at most 2^18 points.
    pub fn evaluator<'a>(&'a self, actuator: &'a Actuator) -> Result<Evaluator<'a>, GpuError> {
        let capacity = self.engine.gpu().map_or(FIGURE_CHUNK_POINTS, |ctx| {
            default_chunk(ctx, actuator.magnets.len()).min(FIGURE_CHUNK_POINTS)
        });
        let device = self.engine.gpu().zip(self.field.as_ref());
        evaluator_on(device, None, actuator, capacity)
    }
}

/// Whether the GPU refused a run for its size or the device (limits, validation, out of
/// memory): with `--backend auto` such a run goes to the f64 CPU path instead.
fn refused(e: &GpuError) -> bool {
    matches!(
        e,
        GpuError::Limits(_) | GpuError::Device { .. } | GpuError::OutOfMemory { .. }
    )
}

/// What a basin run found: the outcome per cell, the workspace's convergence point, how the
/// engine evaluated the field, and a note when `auto` fell back to the CPU path.
pub struct BasinRun {
    /// Per cell: converged or not, when, where it ended.
    pub outcome: crate::swarm::basin::BasinOutcome,
    /// The workspace's convergence point (None: no robot can count as converged).
    pub cp: Option<crate::analysis::ConvergencePoint>,
    /// The engine's field evaluation, for messages and manifests.
    pub field_evaluation: String,
    /// The fallback note, if any.
    pub note: Option<String>,
}

/// The basin of `spec`'s workspace (Fig. 4, 15): a robot like `proto` at every valid cell of
/// `cells`, run for the spec's duration on `engines`, in batches of 1 % of the steps (for
/// progress; no frames are read back). `magswarm basin` and the sweep's basin metric both run
/// this, so that they agree to the bit.
pub fn run_basin(
    engines: &SwarmEngines,
    actuator: &Actuator,
    spec: &crate::swarm::model::SwarmSpec,
    proto: &crate::swarm::model::Population,
    cells: &crate::swarm::basin::BasinCells,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<BasinRun, SimulateError> {
    let pop = proto.with_starts(cells.starts.clone());
    let (setup, cp) = SwarmSetup::prepare(actuator, spec, Some(std::slice::from_ref(&pop)));
    let (mut engine, note) = engines.swarm_engine(actuator, &setup)?;
    let field_evaluation = engine.field_evaluation();
    let steps = spec.simulation.steps();
    let every = (steps / 100).max(1);
    let last = simulate(&mut engine, actuator, &setup, steps, every, None, progress)?;
    let job = BasinJob {
        actuator,
        spec,
        proto,
        cells,
    };
    Ok(BasinRun::of(&job, &last, cp, field_evaluation, note))
}

impl BasinRun {
    /// The run of `job` that ended in `last` (its robots' states, in cell order).
    fn of(
        job: &BasinJob<'_>,
        last: &[RobotState],
        cp: Option<crate::analysis::ConvergencePoint>,
        field_evaluation: String,
        note: Option<String>,
    ) -> Self {
        Self {
            outcome: crate::swarm::basin::BasinOutcome::of(
                job.cells,
                &job.spec.workspace,
                last,
                cp.as_ref().map(|c| c.plane_coords),
            ),
            cp,
            field_evaluation,
            note,
        }
    }
}

/// One design's basin in a batch ([`run_basins`]).
pub struct BasinJob<'a> {
    /// The design's actuator.
    pub actuator: &'a Actuator,
    /// Its swarm spec (workspace, medium, simulation).
    pub spec: &'a crate::swarm::model::SwarmSpec,
    /// The robot at every cell.
    pub proto: &'a crate::swarm::model::Population,
    /// The cells.
    pub cells: &'a crate::swarm::basin::BasinCells,
}

/// The basins of many designs. On the GPU engine the designs that share a workspace, the
/// simulation settings and the robot run as one batched run (one field dispatch per step for
/// all of them: docs/sweeps.md, "Batched basins"), so that a design's result does not depend
/// on the others in its batch or on the batch's size; on the CPU engine each runs as
/// [`run_basin`] does. `progress(done, total)` counts steps of the batch in flight.
pub fn run_basins(
    engines: &SwarmEngines,
    jobs: &[BasinJob<'_>],
    progress: &mut dyn FnMut(u64, u64),
) -> Result<Vec<BasinRun>, SimulateError> {
    let (Some(ctx), Some(pipe)) = (engines.engine.gpu(), &engines.swarm) else {
        return jobs
            .iter()
            .map(|j| run_basin(engines, j.actuator, j.spec, j.proto, j.cells, progress))
            .collect();
    };
    let prepared: Vec<(SwarmSetup, Option<crate::analysis::ConvergencePoint>)> = jobs
        .iter()
        .map(|j| {
            let pop = j.proto.with_starts(j.cells.starts.clone());
            SwarmSetup::prepare(j.actuator, j.spec, Some(std::slice::from_ref(&pop)))
        })
        .collect();
    // Batches of designs that can share a run, in order of their first design.
    let mut batches: Vec<Vec<usize>> = Vec::new();
    for (i, j) in jobs.iter().enumerate() {
        let fits = |b: &Vec<usize>| {
            let f = b[0];
            jobs[f].spec.simulation.steps() == j.spec.simulation.steps()
                && crate::swarm::batch::difference(&prepared[f].0, &prepared[i].0).is_none()
        };
        match batches.iter_mut().find(|b| fits(b)) {
            Some(b) => b.push(i),
            None => batches.push(vec![i]),
        }
    }
    let mut out: Vec<Option<BasinRun>> = (0..jobs.len()).map(|_| None).collect();
    for batch in batches {
        let pairs: Vec<(&Actuator, &SwarmSetup)> = batch
            .iter()
            .map(|&i| (jobs[i].actuator, &prepared[i].0))
            .collect();
        let layout = crate::swarm::batch::BatchLayout::new(&pairs)
            .map_err(|e| SimulateError::Gpu(GpuError::Mismatch(e.to_string())))?;
        let run = match SwarmRun::new_batch(ctx, pipe, &layout) {
            Ok(mut r) => {
                r.set_steps_per_dispatch(engines.steps_per_dispatch)?;
                r
            }
            Err(e) if engines.auto && refused(&e) => {
                engines.fell_back.set(true);
                for &i in &batch {
                    let j = &jobs[i];
                    let (setup, cp) = &prepared[i];
                    let mut engine = SwarmEngine::cpu(setup);
                    let steps = j.spec.simulation.steps();
                    let last =
                        simulate(&mut engine, j.actuator, setup, steps, steps, None, progress)?;
                    out[i] = Some(BasinRun::of(
                        j,
                        &last,
                        *cp,
                        engine.field_evaluation(),
                        Some(format!(
                            "--backend auto: the GPU cannot take this batch ({e}); using the f64 CPU path"
                        )),
                    ));
                }
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        let mut engine = SwarmEngine::Gpu {
            ctx,
            pipeline: pipe,
            run: Box::new(run),
        };
        let steps = jobs[batch[0]].spec.simulation.steps();
        let every = (steps / 100).max(1);
        let last = simulate(
            &mut engine,
            &layout.actuator,
            &layout.setup,
            steps,
            every,
            None,
            progress,
        )?;
        let field_evaluation = engine.field_evaluation();
        for (&i, states) in batch.iter().zip(layout.split(&last)) {
            let j = &jobs[i];
            out[i] = Some(BasinRun::of(
                j,
                &states,
                prepared[i].1,
                field_evaluation.clone(),
                None,
            ));
        }
    }
    Ok(out.into_iter().map(|r| r.expect("every job ran")).collect())
}

//! Field evaluation on either engine: B and the Jacobian at point sets ([`FieldEngine`]) and
//! chunk by chunk over grids ([`Evaluator`]), with the GPU's derived quantities (grad |B|, the
//! force) when asked for. The f64 CPU path is [`crate::eval`]; the float32 kernels are
//! [`crate::gpu::field`] and [`crate::gpu::derive`].

use glam::DVec3;
use rayon::prelude::*;

use super::Engine;
use crate::gpu::derive::{derive_gpu, DerivePipeline, GpuDerivedValue};
use crate::gpu::field::{
    b_of, default_chunk, eval_points_gpu, to_sample, FieldPipeline, FieldRecord, FieldRun,
    GpuBValue, GpuFieldValue, PlanGoal,
};
use crate::gpu::{GpuContext, GpuError};
use crate::physics::force::RobotModel;
use crate::physics::{Actuator, FieldSample};

/// Points per chunk on the CPU path: large enough that the thread pool's overhead vanishes,
/// small enough that a chunk's samples stay a few tens of MB.
pub const CPU_CHUNK_POINTS: usize = 1 << 18;

/// Points per chunk of the evaluators that draw figures.
pub const FIGURE_CHUNK_POINTS: usize = 1 << 18;

/// The field on one engine: the compiled kernels of a device (none for the CPU path).
///
/// Evaluate the field of the paper's actuator (`scenes/paper_actuator.toml`) at its
/// convergence point on the f64 CPU path (`Engine::resolve(Backend::Auto)` would open a GPU
/// where there is one):
///
/// ```
/// use glam::DVec3;
/// use magswarm::engine::{Engine, FieldEngine};
/// use magswarm::scene::Scene;
///
/// let scene = Scene::paper_scene();
/// let engine = Engine::Cpu;
/// let field = FieldEngine::new(&engine)?;
/// let samples = field.eval_points(&scene.actuator, &[DVec3::new(0.0, 0.0, 0.05902)])?;
/// // |B| = 0.3238 mT there (magpylib 6.3 gives the same); the Jacobian is traceless.
/// assert!((samples[0].magnitude() - 3.238e-4).abs() < 1e-7);
/// let j = samples[0].jacobian;
/// assert!((j.x_axis.x + j.y_axis.y + j.z_axis.z).abs() < 1e-12);
/// # Ok::<(), magswarm::gpu::GpuError>(())
/// ```
pub struct FieldEngine<'e> {
    engine: &'e Engine,
    pipeline: Option<FieldPipeline>,
    derive: Option<DerivePipeline>,
}

impl<'e> FieldEngine<'e> {
    /// Compiles the field kernel on the engine's device (nothing for the CPU path).
    pub fn new(engine: &'e Engine) -> Result<Self, GpuError> {
        let pipeline = match engine.gpu() {
            Some(ctx) => Some(FieldPipeline::new(ctx)?),
            None => None,
        };
        Ok(Self {
            engine,
            pipeline,
            derive: None,
        })
    }

    /// The same engine, planning the GPU kernel's chunks for `goal`: [`PlanGoal::SingleRun`]
    /// for one run in a process (a CLI field map), which pays for every pipeline it compiles;
    /// [`PlanGoal::Throughput`] (the default) where the same kernels run again and again.
    pub fn with_goal(mut self, goal: PlanGoal) -> Self {
        self.pipeline = self.pipeline.map(|p| p.with_goal(goal));
        self
    }

    /// Also compiles the derived-quantities kernel (grad |B| and the force on the GPU; the CPU
    /// path derives them in f64 from each sample).
    pub fn with_derived(mut self) -> Result<Self, GpuError> {
        if let Some(ctx) = self.engine.gpu() {
            self.derive = Some(DerivePipeline::new(ctx)?);
        }
        Ok(self)
    }

    /// Wall time spent compiling the field kernel's pipelines so far, s (0 on the CPU path):
    /// a run's fixed cost, which a field map's manifest reports.
    pub fn compile_seconds(&self) -> f64 {
        self.pipeline
            .as_ref()
            .map_or(0.0, FieldPipeline::compile_seconds)
    }

    /// Field kernel pipelines compiled so far (0 on the CPU path): with
    /// [`Self::compile_seconds`], what a map's fixed cost is made of.
    pub fn pipelines_compiled(&self) -> usize {
        self.pipeline
            .as_ref()
            .map_or(0, FieldPipeline::pipelines_compiled)
    }

    /// The engine.
    pub fn engine(&self) -> &Engine {
        self.engine
    }

    /// The most points per chunk the device allows for `n_magnets` (binding and dispatch
    /// limits); `None` on the CPU path, which has no such limit.
    pub fn max_chunk(&self, n_magnets: usize) -> Option<usize> {
        self.engine.gpu().map(|ctx| default_chunk(ctx, n_magnets))
    }

    /// The default points per chunk: the device's limit on a GPU, [`CPU_CHUNK_POINTS`] on the
    /// CPU path.
    pub fn default_chunk(&self, n_magnets: usize) -> usize {
        self.max_chunk(n_magnets).unwrap_or(CPU_CHUNK_POINTS)
    }

    /// B and the Jacobian of `actuator` at `points`.
    pub fn eval_points(
        &self,
        actuator: &Actuator,
        points: &[DVec3],
    ) -> Result<Vec<FieldSample>, GpuError> {
        match (self.engine.gpu(), &self.pipeline) {
            (Some(ctx), Some(p)) => eval_points_gpu(ctx, p, actuator, points),
            _ => Ok(crate::eval::eval_points_cpu(actuator, points)),
        }
    }

    /// A chunked evaluator with chunks of at most [`FIGURE_CHUNK_POINTS`] (figures sample a
    /// few hundred thousand points; larger buffers would only cost memory).
    pub fn small_evaluator<'a>(
        &'a self,
        actuator: &'a Actuator,
    ) -> Result<Evaluator<'a>, GpuError> {
        let capacity = self
            .default_chunk(actuator.magnets.len())
            .min(FIGURE_CHUNK_POINTS);
        self.evaluator(actuator, capacity)
    }

    /// A chunked evaluator of `actuator` with room for `capacity` points per call (GPU
    /// buffers are made once for it), with the derived kernel if [`Self::with_derived`] was
    /// called.
    pub fn evaluator<'a>(
        &'a self,
        actuator: &'a Actuator,
        capacity: usize,
    ) -> Result<Evaluator<'a>, GpuError> {
        let device = self.engine.gpu().zip(self.pipeline.as_ref());
        evaluator_on(device, self.derive.as_ref(), actuator, capacity)
    }
}

/// The evaluator of `actuator` on a device and its compiled field kernel (the f64 CPU path
/// without one), with GPU buffers for `capacity` points per call; the one constructor of
/// [`Evaluator::Gpu`].
pub(crate) fn evaluator_on<'a>(
    device: Option<(&'a GpuContext, &'a FieldPipeline)>,
    derive: Option<&'a DerivePipeline>,
    actuator: &'a Actuator,
    capacity: usize,
) -> Result<Evaluator<'a>, GpuError> {
    match device {
        Some((ctx, pipeline)) => {
            let run = Box::new(FieldRun::new(ctx, pipeline, actuator, capacity.max(1))?);
            Ok(Evaluator::Gpu {
                ctx,
                pipeline,
                derive,
                run,
                actuator,
                raw: Vec::new(),
                raw_b: Vec::new(),
            })
        }
        None => Ok(Evaluator::Cpu {
            actuator,
            samples: Vec::new(),
        }),
    }
}

/// Where the field comes from.
pub enum Evaluator<'a> {
    /// The f64 CPU reference.
    Cpu {
        /// The magnets.
        actuator: &'a Actuator,
        /// The last chunk's samples, kept so that the next chunk reuses the memory.
        samples: Vec<FieldSample>,
    },
    /// The float32 GPU kernel.
    Gpu {
        /// Device.
        ctx: &'a GpuContext,
        /// Compiled kernel.
        pipeline: &'a FieldPipeline,
        /// The derived-quantities kernel, when grad |B| or the force are wanted.
        derive: Option<&'a DerivePipeline>,
        /// Buffers.
        run: Box<FieldRun>,
        /// The magnets.
        actuator: &'a Actuator,
        /// The last chunk's float32 records, kept so that the next chunk reuses the memory
        /// (fresh pages cost a fault and a clear each: docs/output.md, "How a map is written").
        raw: Vec<GpuFieldValue>,
        /// The same for the B-only kernel's records ([`Wanted::B`]).
        raw_b: Vec<GpuBValue>,
    },
}

/// What [`Evaluator::eval_chunk`] computes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Wanted<'r> {
    /// B alone: on the GPU the B-only kernel (about half the arithmetic of B and the Jacobian,
    /// docs/gpu.md "B only"); on the CPU the f64 path's B, the same numbers as with the
    /// Jacobian.
    B,
    /// B and the Jacobian, and the GPU's derived quantities for this robot when the evaluator
    /// has a derive kernel ([`FieldEngine::with_derived`]).
    BAndJacobian(&'r RobotModel),
}

/// One chunk's field as the evaluator left it: the CPU path's f64 samples or the GPU kernel's
/// float32 records, widened to f64 one point at a time by [`ChunkField::sample`], so that a
/// field map never holds a chunk's f64 samples beside the records (96 bytes a point, three
/// times the records: docs/output.md, "How a map is written").
#[derive(Debug, Clone, Copy)]
pub enum ChunkField<'a> {
    /// The f64 CPU path's samples.
    Samples(&'a [FieldSample]),
    /// The GPU kernel's B and Jacobian ([`to_sample`]).
    Records(&'a [GpuFieldValue]),
    /// The GPU B-only kernel's B ([`b_of`]; the sample's Jacobian NaN).
    BRecords(&'a [GpuBValue]),
}

impl ChunkField<'_> {
    /// Points in the chunk.
    pub fn len(&self) -> usize {
        match self {
            Self::Samples(s) => s.len(),
            Self::Records(r) => r.len(),
            Self::BRecords(r) => r.len(),
        }
    }

    /// Whether the chunk has no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Point `k`'s sample, widened from float32 on the GPU path exactly as [`to_sample`] and
    /// [`FieldSample::b_only`] widen it (so the values are those of a whole chunk widened at
    /// once). Panics if `k` is out of range.
    pub fn sample(&self, k: usize) -> FieldSample {
        match self {
            Self::Samples(s) => s[k],
            Self::Records(r) => to_sample(&r[k]),
            Self::BRecords(r) => FieldSample::b_only(b_of(&r[k])),
        }
    }
}

impl Evaluator<'_> {
    /// B and the Jacobian at `points`, and the GPU's derived quantities for `robot` when this
    /// evaluator has a derive kernel.
    pub fn eval_with_derived(
        &mut self,
        points: &[DVec3],
        robot: &RobotModel,
    ) -> Result<(Vec<FieldSample>, Option<Vec<GpuDerivedValue>>), GpuError> {
        let (field, derived) = self.eval_chunk(points, Wanted::BAndJacobian(robot))?;
        let samples = match field {
            ChunkField::Samples(s) => s.to_vec(),
            gpu => (0..gpu.len())
                .into_par_iter()
                .with_min_len(4096)
                .map(|k| gpu.sample(k))
                .collect(),
        };
        Ok((samples, derived))
    }

    /// What `wanted` asks for at `points`, left in this evaluator's kept buffers (the records'
    /// and the samples' memory reused from chunk to chunk: a map's chunks, one after another,
    /// touch no fresh pages), with the GPU's derived quantities where asked for and compiled.
    /// The chunk's values are borrowed until the next call.
    pub fn eval_chunk(
        &mut self,
        points: &[DVec3],
        wanted: Wanted<'_>,
    ) -> Result<(ChunkField<'_>, Option<Vec<GpuDerivedValue>>), GpuError> {
        match self {
            Self::Cpu { actuator, samples } => {
                samples.clear();
                samples.par_extend(points.par_iter().map(|p| actuator.field(*p)));
                Ok((ChunkField::Samples(samples), None))
            }
            Self::Gpu {
                ctx,
                pipeline,
                derive,
                run,
                actuator,
                raw,
                raw_b,
            } => match wanted {
                Wanted::B => {
                    raw_b.clear();
                    run.run_all(ctx, pipeline, actuator, points, raw_b)?;
                    Ok((ChunkField::BRecords(raw_b), None))
                }
                Wanted::BAndJacobian(robot) => {
                    raw.clear();
                    run.run_all(ctx, pipeline, actuator, points, raw)?;
                    let derived = match derive {
                        Some(d) => Some(derive_gpu(ctx, d, &robot.model, robot.volume, raw)?),
                        None => None,
                    };
                    Ok((ChunkField::Records(raw), derived))
                }
            },
        }
    }

    /// Seconds the first dispatch of each GPU pipeline took (0 on the CPU path): a fixed cost
    /// of the device's first use, inside the chunks' evaluation time (`field`'s
    /// `timings_s.first_dispatch`).
    pub fn first_dispatch_seconds(&self) -> f64 {
        match self {
            Self::Cpu { .. } => 0.0,
            Self::Gpu { run, .. } => run.first_dispatch_seconds(),
        }
    }

    /// The GPU kernel's records (of either output) at `points`, on this evaluator's buffers;
    /// empty on the CPU path (which has none).
    fn records<T: FieldRecord>(&mut self, points: &[DVec3]) -> Result<Vec<T>, GpuError> {
        let mut raw = Vec::with_capacity(points.len());
        if let Self::Gpu {
            ctx,
            pipeline,
            run,
            actuator,
            ..
        } = self
        {
            run.run_all(ctx, pipeline, actuator, points, &mut raw)?;
        }
        Ok(raw)
    }

    /// B and the Jacobian at `points`.
    pub fn eval(&mut self, points: &[DVec3]) -> Result<Vec<FieldSample>, GpuError> {
        match self {
            Self::Cpu { actuator, .. } => Ok(crate::eval::eval_points_cpu(actuator, points)),
            Self::Gpu { .. } => Ok(samples_of(&self.records::<GpuFieldValue>(points)?)),
        }
    }
}

/// The kernel's float32 records widened to f64 samples, on all cores (for a 1024 x 1024 map
/// 0.12-0.14 s on one core here; each record on its own, so the same values on any number of
/// threads).
fn samples_of(raw: &[GpuFieldValue]) -> Vec<FieldSample> {
    raw.par_iter().with_min_len(4096).map(to_sample).collect()
}

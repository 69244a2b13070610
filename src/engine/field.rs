//! Field evaluation on either engine: B and the Jacobian at point sets ([`FieldEngine`]) and
//! chunk by chunk over grids ([`Evaluator`]), with the GPU's derived quantities (grad |B|, the
//! force) when asked for. The f64 CPU path is [`crate::eval`]; the float32 kernels are
//! [`crate::gpu::field`] and [`crate::gpu::derive`].

use glam::DVec3;

use super::Engine;
use crate::fieldmap::RobotModel;
use crate::gpu::derive::{derive_gpu, DerivePipeline, GpuDerivedValue};
use crate::gpu::field::{
    b_of, default_chunk, eval_points_gpu, to_sample, FieldPipeline, FieldRecord, FieldRun,
    GpuBValue, GpuFieldValue,
};
use crate::gpu::{GpuContext, GpuError};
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

    /// Also compiles the derived-quantities kernel (grad |B| and the force on the GPU; the CPU
    /// path derives them in f64 from each sample).
    pub fn with_derived(mut self) -> Result<Self, GpuError> {
        if let Some(ctx) = self.engine.gpu() {
            self.derive = Some(DerivePipeline::new(ctx)?);
        }
        Ok(self)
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
        None => Ok(Evaluator::Cpu(actuator)),
    }
}

/// Where the field comes from.
pub enum Evaluator<'a> {
    /// The f64 CPU reference.
    Cpu(&'a Actuator),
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
        /// (fresh pages cost a fault and a clear each: docs/output.md, "Field maps end to end").
        raw: Vec<GpuFieldValue>,
        /// The same for the B-only kernel's records ([`Evaluator::eval_b_into`]).
        raw_b: Vec<GpuBValue>,
    },
}

impl Evaluator<'_> {
    /// B and the Jacobian at `points`, and the GPU's derived quantities for `robot` when this
    /// evaluator has a derive kernel.
    pub fn eval_with_derived(
        &mut self,
        points: &[DVec3],
        robot: &RobotModel,
    ) -> Result<(Vec<FieldSample>, Option<Vec<GpuDerivedValue>>), GpuError> {
        let mut samples = Vec::new();
        let derived = self.eval_with_derived_into(points, robot, &mut samples)?;
        Ok((samples, derived))
    }

    /// [`Self::eval_with_derived`] into `samples`, replacing what it held and reusing its
    /// memory (and the evaluator's own for the float32 records): a map's chunks, one after
    /// another, touch no fresh pages.
    pub fn eval_with_derived_into(
        &mut self,
        points: &[DVec3],
        robot: &RobotModel,
        samples: &mut Vec<FieldSample>,
    ) -> Result<Option<Vec<GpuDerivedValue>>, GpuError> {
        match self {
            Self::Cpu(a) => {
                *samples = crate::eval::eval_points_cpu(a, points);
                Ok(None)
            }
            Self::Gpu {
                ctx,
                pipeline,
                derive,
                run,
                actuator,
                raw,
                ..
            } => {
                raw.clear();
                run.run_all(ctx, pipeline, actuator, points, raw)?;
                let derived = match derive {
                    Some(d) => Some(derive_gpu(ctx, d, &robot.model, robot.volume, raw)?),
                    None => None,
                };
                samples_into(raw, samples);
                Ok(derived)
            }
        }
    }

    /// B alone at `points` into `samples` as [`FieldSample::b_only`] (the Jacobian NaN): on the
    /// GPU the B-only kernel (about half the arithmetic of B and the Jacobian, docs/gpu.md "B
    /// only"), its records' and the samples' memory reused from chunk to chunk (B-only field
    /// maps, `field --quantities b`); on the CPU the f64 path's B, the same numbers as
    /// [`Self::eval`]'s.
    pub fn eval_b_into(
        &mut self,
        points: &[DVec3],
        samples: &mut Vec<FieldSample>,
    ) -> Result<(), GpuError> {
        use rayon::prelude::*;
        samples.clear();
        match self {
            Self::Cpu(a) => samples.extend(
                crate::eval::eval_points_cpu(a, points)
                    .into_iter()
                    .map(|s| FieldSample::b_only(s.b)),
            ),
            Self::Gpu {
                ctx,
                pipeline,
                run,
                actuator,
                raw_b,
                ..
            } => {
                raw_b.clear();
                run.run_all(ctx, pipeline, actuator, points, raw_b)?;
                samples.par_extend(
                    raw_b
                        .par_iter()
                        .with_min_len(4096)
                        .map(|r| FieldSample::b_only(b_of(r))),
                );
            }
        }
        Ok(())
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
            Self::Cpu(a) => Ok(crate::eval::eval_points_cpu(a, points)),
            Self::Gpu { .. } => Ok(samples_of(&self.records::<GpuFieldValue>(points)?)),
        }
    }
}

/// The kernel's float32 records widened to f64 samples, on all cores (for a 1024 x 1024 map
/// 0.12-0.14 s on one core here; each record on its own, so the same values on any number of
/// threads).
fn samples_of(raw: &[GpuFieldValue]) -> Vec<FieldSample> {
    let mut out = Vec::new();
    samples_into(raw, &mut out);
    out
}

/// [`samples_of`] into `out`, replacing what it held and reusing its memory.
fn samples_into(raw: &[GpuFieldValue], out: &mut Vec<FieldSample>) {
    use rayon::prelude::*;
    out.clear();
    out.par_extend(raw.par_iter().with_min_len(4096).map(to_sample));
}

//! Timing of the field on either engine, for `magswarm bench` (and its swarm benchmark's
//! side-by-side field reference): the kernel's own time on a GPU (raw float32 results, no
//! conversion), the f64 path on a pool of the given number of threads on the CPU.

use std::time::Instant;

use super::Engine;
use crate::eval::{eval_points_cpu, eval_points_cpu_serial};
use crate::gpu::field::{
    ChunkProfile, FieldPipeline, FieldRecord, FieldRun, GpuBValue, GpuFieldValue, Output,
};
use crate::gpu::GpuError;

/// Why a benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The device refused the job.
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// The thread pool could not be made.
    #[error("cannot start the benchmark's thread pool: {0}")]
    Threads(String),
}

/// Median seconds of one evaluation of `points` on `engine` (after a warm-up; repeated for at
/// least `min_time` s and 3 runs), and the number of runs: B and the Jacobian, or with
/// [`Output::B`] B alone (the GPU's B-only kernel; the f64 CPU path computes both either way).
pub fn measure_field(
    engine: &Engine,
    actuator: &crate::physics::Actuator,
    points: &[glam::DVec3],
    threads: usize,
    min_time: f64,
    output: Output,
) -> Result<(f64, f64, usize), BenchError> {
    let mut run_once: Box<dyn FnMut() -> Result<f64, BenchError>> = match engine {
        Engine::Cpu => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .map_err(|e| BenchError::Threads(e.to_string()))?;
            Box::new(move || {
                let t = Instant::now();
                let out = if threads == 1 {
                    eval_points_cpu_serial(actuator, points)
                } else {
                    pool.install(|| eval_points_cpu(actuator, points))
                };
                std::hint::black_box(&out);
                Ok(t.elapsed().as_secs_f64())
            })
        }
        Engine::Gpu(ctx) => {
            let ctx: &crate::gpu::GpuContext = ctx;
            let (pipeline, run) = pipeline_and_run(ctx, actuator, points.len())?;
            match output {
                Output::BAndJacobian => {
                    timed_gpu::<GpuFieldValue>(ctx, pipeline, run, actuator, points)
                }
                Output::B => timed_gpu::<GpuBValue>(ctx, pipeline, run, actuator, points),
            }
        }
    };
    run_once()?; // warm-up (includes the shader compile on the GPU)
    let mut times = Vec::new();
    let start = Instant::now();
    while times.len() < 3 || start.elapsed().as_secs_f64() < min_time {
        times.push(run_once()?);
    }
    times.sort_by(f64::total_cmp);
    Ok((times[times.len() / 2], times[0], times.len()))
}

/// One timed GPU evaluation of `points` writing records of type `T` (B and the Jacobian, or
/// B alone), the output vector reused between runs.
fn timed_gpu<'a, T: FieldRecord>(
    ctx: &'a crate::gpu::GpuContext,
    pipeline: FieldPipeline,
    run: FieldRun,
    actuator: &'a crate::physics::Actuator,
    points: &'a [glam::DVec3],
) -> Box<dyn FnMut() -> Result<f64, BenchError> + 'a> {
    let mut out: Vec<T> = Vec::with_capacity(points.len());
    Box::new(move || {
        let t = Instant::now();
        out.clear();
        run.run_all(ctx, &pipeline, actuator, points, &mut out)?;
        std::hint::black_box(&out);
        Ok(t.elapsed().as_secs_f64())
    })
}

/// Where one evaluation of `points` on the GPU spends its time, after a warm-up run that
/// compiles the pipelines: its stages and kernels, each dispatch submitted alone
/// ([`ChunkProfile`]; `bench field --breakdown`). None on the CPU engine, which has no stages.
pub fn profile_field(
    engine: &Engine,
    actuator: &crate::physics::Actuator,
    points: &[glam::DVec3],
    output: Output,
) -> Result<Option<ChunkProfile>, BenchError> {
    let Engine::Gpu(ctx) = engine else {
        return Ok(None);
    };
    let ctx: &crate::gpu::GpuContext = ctx;
    let (pipeline, run) = pipeline_and_run(ctx, actuator, points.len())?;
    fn profiled<T: FieldRecord>(
        ctx: &crate::gpu::GpuContext,
        pipeline: &FieldPipeline,
        run: &FieldRun,
        actuator: &crate::physics::Actuator,
        points: &[glam::DVec3],
    ) -> Result<ChunkProfile, GpuError> {
        let mut out: Vec<T> = Vec::with_capacity(points.len());
        run.run_all(ctx, pipeline, actuator, points, &mut out)?;
        out.clear();
        run.run_all_profiled(ctx, pipeline, actuator, points, &mut out)
    }
    let p = match output {
        Output::BAndJacobian => profiled::<GpuFieldValue>(ctx, &pipeline, &run, actuator, points)?,
        Output::B => profiled::<GpuBValue>(ctx, &pipeline, &run, actuator, points)?,
    };
    Ok(Some(p))
}

/// The field pipeline on `ctx` and buffers for `n_points` points of `actuator` (one chunk where
/// the device allows).
fn pipeline_and_run(
    ctx: &crate::gpu::GpuContext,
    actuator: &crate::physics::Actuator,
    n_points: usize,
) -> Result<(FieldPipeline, FieldRun), GpuError> {
    let pipeline = FieldPipeline::new(ctx)?;
    let chunk = crate::gpu::field::default_chunk(ctx, actuator.magnets.len()).min(n_points);
    let run = FieldRun::new(ctx, &pipeline, actuator, chunk)?;
    Ok((pipeline, run))
}

//! Timing of the field on either engine, for `magswarm bench` (and its swarm benchmark's
//! side-by-side field reference): the kernel's own time on a GPU (raw float32 results, no
//! conversion), the f64 path on a pool of the given number of threads on the CPU.

use std::time::Instant;

use super::field::CPU_CHUNK_POINTS;
use super::Engine;
use crate::eval::{eval_points_cpu, eval_points_cpu_serial};
use crate::gpu::field::{
    ChunkProfile, FieldPipeline, FieldRecord, FieldRun, GpuBValue, GpuFieldValue, Output, PlanGoal,
};
use crate::gpu::GpuError;
use crate::grid::BoxGrid;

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

/// The points a field benchmark evaluates: held in memory (a plane), or a box made a chunk at
/// a time outside the timing (the points of a 512^3 box alone are 3.2 GB).
#[derive(Debug, Clone, Copy)]
pub enum BenchPoints<'a> {
    /// These points, evaluated in one call as a caller would.
    Held(&'a [glam::DVec3]),
    /// The points of `field --box` on this box, in its order (slice by slice), in chunks.
    Box(&'a BoxGrid),
}

impl BenchPoints<'_> {
    /// Number of points.
    pub fn len(&self) -> usize {
        match self {
            Self::Held(p) => p.len(),
            Self::Box(b) => b.len(),
        }
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Runs `timed` on the points (held points in one call; a box in chunks of `chunk`, each
    /// made into `buf` before its call, or the first chunk alone if `first_only`) and sums
    /// the seconds it returns, so that making a box's points is not timed.
    fn timed_chunks(
        &self,
        chunk: usize,
        first_only: bool,
        buf: &mut Vec<glam::DVec3>,
        mut timed: impl FnMut(&[glam::DVec3]) -> Result<f64, BenchError>,
    ) -> Result<f64, BenchError> {
        match self {
            Self::Held(p) => timed(p),
            Self::Box(b) => {
                let chunk = chunk.max(1);
                let mut seconds = 0.0;
                for start in (0..b.len()).step_by(chunk) {
                    b.points_into(start, chunk, buf);
                    seconds += timed(buf)?;
                    if first_only {
                        break;
                    }
                }
                Ok(seconds)
            }
        }
    }
}

/// Median seconds of one evaluation of `points` on `engine` (after a warm-up; repeated for at
/// least `min_time` s and 3 runs, or 1 run of a box, whose run is the whole box), the
/// fastest run, and the number of runs: B and the Jacobian, or with [`Output::B`] B alone (the
/// GPU's B-only kernel; the f64 CPU path computes both either way). A box runs in the chunks
/// `field --box` evaluates (the device's default chunk on a GPU, [`CPU_CHUNK_POINTS`] on the
/// CPU), its warm-up the first chunk alone. The GPU plans its chunks for `goal` (the CPU path
/// has no plan).
pub fn measure_field(
    engine: &Engine,
    actuator: &crate::physics::Actuator,
    points: BenchPoints<'_>,
    threads: usize,
    min_time: f64,
    output: Output,
    goal: PlanGoal,
) -> Result<(f64, f64, usize), BenchError> {
    let mut run_once: Box<dyn FnMut(bool) -> Result<f64, BenchError>> = match engine {
        Engine::Cpu => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .map_err(|e| BenchError::Threads(e.to_string()))?;
            let mut buf = Vec::new();
            Box::new(move |first_only| {
                points.timed_chunks(CPU_CHUNK_POINTS, first_only, &mut buf, |chunk| {
                    let t = Instant::now();
                    let out = if threads == 1 {
                        eval_points_cpu_serial(actuator, chunk)
                    } else {
                        pool.install(|| eval_points_cpu(actuator, chunk))
                    };
                    std::hint::black_box(&out);
                    Ok(t.elapsed().as_secs_f64())
                })
            })
        }
        Engine::Gpu(ctx) => {
            let ctx: &crate::gpu::GpuContext = ctx;
            let (pipeline, run) = pipeline_and_run(ctx, actuator, points.len(), goal)?;
            match output {
                Output::BAndJacobian => {
                    timed_gpu::<GpuFieldValue>(ctx, pipeline, run, actuator, points)
                }
                Output::B => timed_gpu::<GpuBValue>(ctx, pipeline, run, actuator, points),
            }
        }
    };
    run_once(true)?; // warm-up (includes the shader compile on the GPU)
    let min_runs = match points {
        BenchPoints::Held(_) => 3,
        BenchPoints::Box(_) => 1,
    };
    let mut times = Vec::new();
    let start = Instant::now();
    while times.len() < min_runs || start.elapsed().as_secs_f64() < min_time {
        times.push(run_once(false)?);
    }
    times.sort_by(f64::total_cmp);
    Ok((times[times.len() / 2], times[0], times.len()))
}

/// One timed GPU evaluation of `points` writing records of type `T` (B and the Jacobian, or
/// B alone), the output vector reused between runs (and between a box's chunks).
fn timed_gpu<'a, T: FieldRecord>(
    ctx: &'a crate::gpu::GpuContext,
    pipeline: FieldPipeline,
    run: FieldRun,
    actuator: &'a crate::physics::Actuator,
    points: BenchPoints<'a>,
) -> Box<dyn FnMut(bool) -> Result<f64, BenchError> + 'a> {
    let chunk = run.capacity();
    let mut out: Vec<T> = Vec::with_capacity(match points {
        BenchPoints::Held(p) => p.len(),
        BenchPoints::Box(_) => chunk,
    });
    let mut buf = Vec::new();
    Box::new(move |first_only| {
        points.timed_chunks(chunk, first_only, &mut buf, |c| {
            let t = Instant::now();
            out.clear();
            run.run_all(ctx, &pipeline, actuator, c, &mut out)?;
            std::hint::black_box(&out);
            Ok(t.elapsed().as_secs_f64())
        })
    })
}

/// Where one evaluation of `points` on the GPU spends its time, after a warm-up run that
/// compiles the pipelines: its stages and kernels, each dispatch submitted alone
/// ([`ChunkProfile`]; `bench field --breakdown`), planned for `goal`. None on the CPU engine,
/// which has no stages.
pub fn profile_field(
    engine: &Engine,
    actuator: &crate::physics::Actuator,
    points: &[glam::DVec3],
    output: Output,
    goal: PlanGoal,
) -> Result<Option<ChunkProfile>, BenchError> {
    let Engine::Gpu(ctx) = engine else {
        return Ok(None);
    };
    let ctx: &crate::gpu::GpuContext = ctx;
    let (pipeline, run) = pipeline_and_run(ctx, actuator, points.len(), goal)?;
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

/// The field pipeline on `ctx`, planning for `goal`, and buffers for `n_points` points of
/// `actuator` (one chunk where the device allows).
fn pipeline_and_run(
    ctx: &crate::gpu::GpuContext,
    actuator: &crate::physics::Actuator,
    n_points: usize,
    goal: PlanGoal,
) -> Result<(FieldPipeline, FieldRun), GpuError> {
    let pipeline = FieldPipeline::new(ctx)?.with_goal(goal);
    let chunk = crate::gpu::field::default_chunk(ctx, actuator.magnets.len()).min(n_points);
    let run = FieldRun::new(ctx, &pipeline, actuator, chunk)?;
    Ok((pipeline, run))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A box benchmark evaluates exactly the box map's points, in its order, in chunks; its
    /// warm-up the first chunk alone; and the seconds are those the timed calls return.
    #[test]
    fn a_box_is_timed_in_chunks_of_its_own_points() {
        let b = BoxGrid::new([-0.01, 0.01], [0.0, 0.02], [0.03, 0.07], [5, 3, 4]);
        let mut all = Vec::new();
        b.points_into(0, b.len(), &mut all);
        let expect: Vec<glam::DVec3> = (0..4).flat_map(|k| b.slice(k).points()).collect();
        assert_eq!(all, expect);
        let points = BenchPoints::Box(&b);
        assert_eq!(points.len(), 60);
        for (first_only, chunks) in [(false, 9), (true, 1)] {
            let (mut seen, mut calls) = (Vec::new(), 0);
            let mut buf = Vec::new();
            let s = points
                .timed_chunks(7, first_only, &mut buf, |c| {
                    assert!(c.len() <= 7);
                    seen.extend_from_slice(c);
                    calls += 1;
                    Ok(0.25)
                })
                .unwrap();
            assert_eq!(calls, chunks);
            assert_eq!(s, 0.25 * chunks as f64);
            assert_eq!(seen, all[..seen.len()]);
            assert_eq!(seen.len(), if first_only { 7 } else { 60 });
        }
        // Held points go to one call, whole (the caller chunks them as a map would).
        let held = BenchPoints::Held(&all);
        let mut calls = 0;
        held.timed_chunks(7, true, &mut Vec::new(), |c| {
            assert_eq!(c, &all[..]);
            calls += 1;
            Ok(1.0)
        })
        .unwrap();
        assert_eq!(calls, 1);
    }
}

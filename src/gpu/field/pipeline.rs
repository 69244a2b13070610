//! The compiled field kernel: its layouts and one shader module, and the pipelines specialised
//! to each kernel mode and output, compiled on first use side by side and cached.

use glam::DVec3;

use crate::gpu::bindings::field as bind;
use crate::gpu::device::GpuContext;
use crate::gpu::error::GpuError;
use crate::gpu::field_plan::{plan_chunk, plan_chunk_paying, ChunkPlan, PlanGoal};
use crate::gpu::kernel::Kernel;
use crate::gpu::pipeline::{compile_module, layout_entries, shader_module};
use crate::gpu::shaders::field_source;
use crate::physics::Actuator;

use super::*;

/// A compiled specialisation and the wall time its compile took on the compiling thread, s.
type SpecialisedPipelines =
    std::collections::HashMap<(Kernel, Output), (wgpu::ComputePipeline, f64)>;

/// The compiled field kernel: pipelines specialised by pipeline constants to a mode (near,
/// far, mixed), to Gauss-Legendre orders and to this device's items per workgroup, compiled on
/// first use and cached. With the orders as constants the node loops have fixed trip counts
/// and constant nodes and weights (measured 1.3-1.6x faster on lavapipe than run-time orders
/// for the same work), and no lane pays for a branch it does not take (docs/gpu.md).
pub struct FieldPipeline {
    pub(crate) layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    pub(crate) items_per_group: u32,
    /// The field shader, parsed and validated once for all its specialisations.
    module: wgpu::ShaderModule,
    specialised: std::sync::Mutex<SpecialisedPipelines>,
    /// Wall time spent compiling in [`Self::new`] and [`Self::prepare`], ns.
    compile_ns: std::sync::atomic::AtomicU64,
    /// What the chunks' plans minimise.
    goal: PlanGoal,
}

impl FieldPipeline {
    /// The layouts on `ctx`'s device, and the near pipeline (compiled to check the shader).
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        let t = std::time::Instant::now();
        let layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("field"),
                entries: &layout_entries(&bind::TABLE, None),
            });
        let pl = crate::gpu::pipeline::pipeline_layout(ctx, "field", &[&layout]);
        let pipeline = Self {
            layout,
            pipeline_layout: pl,
            items_per_group: if ctx.adapter.get_info().device_type == wgpu::DeviceType::Cpu {
                CPU_DEVICE_ITEMS_PER_GROUP
            } else {
                1
            },
            module: shader_module(ctx, "field", &field_source())?,
            specialised: Default::default(),
            compile_ns: Default::default(),
            goal: PlanGoal::default(),
        };
        // Compile one now, so that a shader the device rejects fails here.
        pipeline.specialised(ctx, Kernel::Near)?;
        pipeline.add_compile_time(t);
        Ok(pipeline)
    }

    /// The same pipeline, planning its chunks for `goal` ([`PlanGoal::Throughput`] unless set).
    pub fn with_goal(mut self, goal: PlanGoal) -> Self {
        self.goal = goal;
        self
    }

    /// The kernels compiled so far for `output`.
    pub fn compiled_kernels(&self, output: Output) -> std::collections::BTreeSet<Kernel> {
        self.lock()
            .keys()
            .filter(|(_, o)| *o == output)
            .map(|(k, _)| *k)
            .collect()
    }

    /// The plan of a chunk of `points` as [`FieldRun::run_chunk`] runs it, for the
    /// pipeline's goal.
    pub fn plan(&self, actuator: &Actuator, points: &[DVec3]) -> ChunkPlan {
        match self.goal {
            PlanGoal::Throughput => plan_chunk(actuator, points),
            PlanGoal::SingleRun => plan_chunk_paying(actuator, points),
        }
    }

    /// The pipeline of `kernel` writing B and the Jacobian, specialised to its orders and to
    /// this device's items per workgroup; compiled on first use.
    pub fn specialised(
        &self,
        ctx: &GpuContext,
        kernel: Kernel,
    ) -> Result<wgpu::ComputePipeline, GpuError> {
        self.specialised_for(ctx, kernel, Output::BAndJacobian)
    }

    /// The pipeline of `kernel` writing `output`; compiled on first use.
    pub fn specialised_for(
        &self,
        ctx: &GpuContext,
        kernel: Kernel,
        output: Output,
    ) -> Result<wgpu::ComputePipeline, GpuError> {
        if let Some(p) = self.cached(kernel, output) {
            return Ok(p);
        }
        // Compiled outside the lock, so that other threads compile theirs meanwhile (two
        // threads racing for the same pipeline both compile it; the first one stored wins).
        let t = std::time::Instant::now();
        let p = self.compile_one(ctx, kernel, output)?;
        let seconds = t.elapsed().as_secs_f64();
        let mut cache = self.lock();
        Ok(cache
            .entry((kernel, output))
            .or_insert((p, seconds))
            .0
            .clone())
    }

    /// Compiles the missing pipelines of `kernels` side by side, one thread per core (a
    /// driver such as lavapipe compiles on the calling thread, 20-80 ms per pipeline here, and
    /// a field map needs about ten: docs/gpu.md, "Compiling side by side").
    pub fn prepare(
        &self,
        ctx: &GpuContext,
        kernels: &[Kernel],
        output: Output,
    ) -> Result<(), GpuError> {
        let t = std::time::Instant::now();
        let done = self.prepare_untimed(ctx, kernels, output);
        self.add_compile_time(t);
        done
    }

    /// Wall time this pipeline has spent compiling, in [`Self::new`] and [`Self::prepare`]
    /// (where field maps and benches compile), s: a map's fixed cost, in its manifest.
    pub fn compile_seconds(&self) -> f64 {
        self.compile_ns.load(std::sync::atomic::Ordering::Relaxed) as f64 * 1e-9
    }

    fn add_compile_time(&self, since: std::time::Instant) {
        let ns = since.elapsed().as_nanos().min(u128::from(u64::MAX)) as u64;
        self.compile_ns
            .fetch_add(ns, std::sync::atomic::Ordering::Relaxed);
    }

    fn prepare_untimed(
        &self,
        ctx: &GpuContext,
        kernels: &[Kernel],
        output: Output,
    ) -> Result<(), GpuError> {
        let mut missing: Vec<Kernel> = kernels
            .iter()
            .copied()
            .filter(|k| self.cached(*k, output).is_none())
            .collect();
        missing.sort();
        missing.dedup();
        if missing.len() < 2 {
            return missing
                .first()
                .map_or(Ok(()), |k| self.specialised_for(ctx, *k, output).map(drop));
        }
        let threads = std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .min(missing.len());
        let per_thread = missing.len().div_ceil(threads);
        std::thread::scope(|s| {
            let jobs: Vec<_> = missing
                .chunks(per_thread)
                .map(|ks| {
                    s.spawn(move || {
                        ks.iter()
                            .try_for_each(|k| self.specialised_for(ctx, *k, output).map(drop))
                    })
                })
                .collect();
            jobs.into_iter().try_for_each(|j| {
                j.join().unwrap_or_else(|_| {
                    Err(GpuError::Pipeline {
                        name: "field (specialised)".into(),
                        message: "the compiling thread panicked".into(),
                    })
                })
            })
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, SpecialisedPipelines> {
        self.specialised
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn cached(&self, kernel: Kernel, output: Output) -> Option<wgpu::ComputePipeline> {
        self.lock().get(&(kernel, output)).map(|(p, _)| p.clone())
    }

    /// Wall time the compile of `kernel`'s pipeline writing `output` took on its thread, s;
    /// None if this pipeline has not compiled it. Beside [`Self::compile_seconds`], which
    /// counts pipelines compiled side by side once, this says which pipelines a run's fixed
    /// cost is made of (`bench field --breakdown`; docs/gpu.md, "Compiling side by side").
    pub fn pipeline_compile_seconds(&self, kernel: Kernel, output: Output) -> Option<f64> {
        self.lock().get(&(kernel, output)).map(|(_, s)| *s)
    }

    /// Pipelines compiled so far, for every output.
    pub fn pipelines_compiled(&self) -> usize {
        self.lock().len()
    }

    fn compile_one(
        &self,
        ctx: &GpuContext,
        kernel: Kernel,
        output: Output,
    ) -> Result<wgpu::ComputePipeline, GpuError> {
        let n = kernel.orders();
        compile_module(
            ctx,
            "field (specialised)",
            &self.module,
            kernel.entry(),
            Some(&self.pipeline_layout),
            &[
                ("MODE", kernel.mode() as f64),
                ("FAR_NX", n[0] as f64),
                ("FAR_NY", n[1] as f64),
                ("FAR_NZ", n[2] as f64),
                ("ITEMS_PER_GROUP", self.items_per_group as f64),
                ("B_ONLY", f64::from(u8::from(output == Output::B))),
                ("ROW_NODES", kernel.row_nodes() as f64),
                ("TILE_U", kernel.tile_u() as f64),
            ],
        )
    }
}

//! Driver of the field kernel (shaders/cuboid.wgsl + shaders/field.wgsl): B and the Jacobian of
//! all magnets at any number of points, in chunks below the binding and dispatch limits.
//!
//! The compiled pipeline ([`FieldPipeline`]) is made once per device; the buffers
//! ([`FieldRun`]) once per scene and chunk size; points stream through them.

use glam::{DMat3, DVec3};

use super::device::GpuContext;
use super::error::GpuError;
use super::layout::{FieldParams, GpuMagnet};
use super::readback::{buffer, dispatch_dims, read_staging, storage_init};
use super::shaders::field_source;
use crate::physics::far_field::{plan_for_ball, FieldMode};
use crate::physics::{Actuator, FieldSample};

/// Points per workgroup (`@workgroup_size` in shaders/field.wgsl).
pub const GROUP: usize = 64;

/// Bytes of output per point: two vec4 of f32.
pub const OUT_BYTES_PER_POINT: u64 = 32;

/// One point's result as the kernel writes it: (bx, by, bz, jxx), (jxy, jxz, jyy, jyz).
pub type GpuFieldValue = [f32; 8];

/// Converts a kernel result to an f64 sample (jzz = -(jxx + jyy)).
pub fn to_sample(v: &GpuFieldValue) -> FieldSample {
    let [bx, by, bz, jxx, jxy, jxz, jyy, jyz] = v.map(f64::from);
    let jzz = -(jxx + jyy);
    FieldSample {
        b: DVec3::new(bx, by, bz),
        jacobian: DMat3::from_cols(
            DVec3::new(jxx, jxy, jxz),
            DVec3::new(jxy, jyy, jyz),
            DVec3::new(jxz, jyz, jzz),
        ),
    }
}

/// The compiled field kernel.
pub struct FieldPipeline {
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
}

/// Compiles a WGSL compute entry point, reporting validation errors as [`GpuError`].
pub fn compile(
    ctx: &GpuContext,
    name: &str,
    source: &str,
    entry: &str,
) -> Result<wgpu::ComputePipeline, GpuError> {
    let scope = ctx.device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = ctx
        .device
        .create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(name),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
    let pipeline = ctx
        .device
        .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(name),
            layout: None,
            module: &module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            cache: None,
        });
    if let Some(e) = pollster::block_on(scope.pop()) {
        return Err(GpuError::Pipeline {
            name: name.into(),
            message: e.to_string(),
        });
    }
    Ok(pipeline)
}

impl FieldPipeline {
    /// Compiles the kernel on `ctx`'s device.
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        let pipeline = compile(ctx, "field", &field_source(), "field_main")?;
        let layout = pipeline.get_bind_group_layout(0);
        Ok(Self { pipeline, layout })
    }
}

/// The plan entry (mode, orders) of one magnet for one workgroup of points.
pub fn plan_entry(mode: FieldMode) -> [u32; 4] {
    match mode {
        FieldMode::Near => [0, 1, 1, 1],
        FieldMode::Far([a, b, c]) => [1, a, b, c],
        FieldMode::Mixed([a, b, c]) => [2, a, b, c],
    }
}

/// The plan for consecutive groups of [`GROUP`] points: per group, per magnet.
pub fn plan_groups(actuator: &Actuator, points: &[DVec3]) -> Vec<[u32; 4]> {
    let mut plan = Vec::with_capacity(points.len().div_ceil(GROUP) * actuator.magnets.len());
    for group in points.chunks(GROUP) {
        let (lo, hi) = group.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        let centre = 0.5 * (lo + hi);
        // Margin for the float32 rounding of the points and of the per-point test.
        let radius = 0.5 * (hi - lo).length() * (1.0 + 1e-6) + 1e-9 * centre.length();
        for m in &actuator.magnets {
            plan.push(plan_entry(plan_for_ball(m, centre, radius)));
        }
    }
    plan
}

/// Buffers for one scene and a fixed chunk capacity.
pub struct FieldRun {
    capacity: usize,
    n_magnets: usize,
    params: wgpu::Buffer,
    magnets: wgpu::Buffer,
    plan: wgpu::Buffer,
    points: wgpu::Buffer,
    out: wgpu::Buffer,
    staging: wgpu::Buffer,
    bind: wgpu::BindGroup,
}

/// Default points per chunk: 1 Mi points (16 MiB of points, 32 MiB of results), bounded by the
/// device's binding size.
pub fn default_chunk(ctx: &GpuContext) -> usize {
    let by_binding = (ctx.max_binding_bytes() / OUT_BYTES_PER_POINT) as usize;
    (1usize << 20).min(by_binding / GROUP * GROUP).max(GROUP)
}

impl FieldRun {
    /// Allocates buffers for `actuator` and chunks of at most `capacity` points.
    pub fn new(
        ctx: &GpuContext,
        pipeline: &FieldPipeline,
        actuator: &Actuator,
        capacity: usize,
    ) -> Result<Self, GpuError> {
        if actuator.magnets.is_empty() {
            return Err(GpuError::Limits("the scene has no magnets".into()));
        }
        let capacity = capacity.div_ceil(GROUP) * GROUP;
        if capacity as u64 * OUT_BYTES_PER_POINT > ctx.max_binding_bytes() {
            return Err(GpuError::Limits(format!(
                "a chunk of {capacity} points needs {} bytes, over the device's {}-byte binding limit",
                capacity as u64 * OUT_BYTES_PER_POINT,
                ctx.max_binding_bytes()
            )));
        }
        let mags: Vec<GpuMagnet> = actuator
            .magnets
            .iter()
            .map(GpuMagnet::from_magnet)
            .collect();
        let n_groups = capacity / GROUP;
        let usage_s = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let params = buffer(
            ctx,
            "field params",
            std::mem::size_of::<FieldParams>() as u64,
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        );
        let magnets = storage_init(ctx, "magnets", bytemuck::cast_slice(&mags));
        let plan = buffer(ctx, "plan", (n_groups * mags.len() * 16) as u64, usage_s);
        let points = buffer(ctx, "points", capacity as u64 * 16, usage_s);
        let out_bytes = capacity as u64 * OUT_BYTES_PER_POINT;
        let out = buffer(
            ctx,
            "field out",
            out_bytes,
            wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        );
        let staging = buffer(
            ctx,
            "field staging",
            out_bytes,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        );
        let bind = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("field"),
            layout: &pipeline.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: params.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: magnets.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: plan.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: points.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: out.as_entire_binding(),
                },
            ],
        });
        Ok(Self {
            capacity,
            n_magnets: mags.len(),
            params,
            magnets,
            plan,
            points,
            out,
            staging,
            bind,
        })
    }

    /// Points per chunk.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The field at up to `capacity` points; results appended to `out` in order.
    pub fn run_chunk(
        &self,
        ctx: &GpuContext,
        pipeline: &FieldPipeline,
        actuator: &Actuator,
        points: &[DVec3],
        out: &mut Vec<GpuFieldValue>,
    ) -> Result<(), GpuError> {
        assert!(points.len() <= self.capacity && !points.is_empty());
        let _ = &self.magnets;
        let n = points.len();
        let groups = n.div_ceil(GROUP) as u32;
        let (gx, gy) = dispatch_dims(groups);
        let params = FieldParams {
            n_points: n as u32,
            n_magnets: self.n_magnets as u32,
            groups_x: gx,
            _pad: 0,
        };
        let pts: Vec<[f32; 4]> = points
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32, 0.0])
            .collect();
        let plan = plan_groups(actuator, points);
        ctx.queue
            .write_buffer(&self.params, 0, bytemuck::bytes_of(&params));
        ctx.queue
            .write_buffer(&self.points, 0, bytemuck::cast_slice(&pts));
        ctx.queue
            .write_buffer(&self.plan, 0, bytemuck::cast_slice(&plan));
        let mut enc = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("field"),
            });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("field"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&pipeline.pipeline);
            pass.set_bind_group(0, &self.bind, &[]);
            pass.dispatch_workgroups(gx, gy, 1);
        }
        let bytes = n as u64 * OUT_BYTES_PER_POINT;
        enc.copy_buffer_to_buffer(&self.out, 0, &self.staging, 0, bytes);
        ctx.queue.submit([enc.finish()]);
        let mut flat: Vec<f32> = Vec::new();
        read_staging(ctx, &self.staging, bytes, &mut flat)?;
        out.extend(flat.chunks_exact(8).map(|c| {
            let mut v = [0f32; 8];
            v.copy_from_slice(c);
            v
        }));
        Ok(())
    }
}

/// B and the Jacobian at every point on the GPU, in chunks; the f32 results as f64 samples.
pub fn eval_points_gpu(
    ctx: &GpuContext,
    pipeline: &FieldPipeline,
    actuator: &Actuator,
    points: &[DVec3],
) -> Result<Vec<FieldSample>, GpuError> {
    if points.is_empty() {
        return Ok(Vec::new());
    }
    let run = FieldRun::new(
        ctx,
        pipeline,
        actuator,
        default_chunk(ctx).min(points.len()),
    )?;
    let mut raw = Vec::with_capacity(points.len());
    for chunk in points.chunks(run.capacity()) {
        run.run_chunk(ctx, pipeline, actuator, chunk, &mut raw)?;
    }
    Ok(raw.iter().map(to_sample).collect())
}

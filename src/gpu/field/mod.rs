//! Driver of the field kernel (shaders/cuboid.wgsl + shaders/field.wgsl): B and the Jacobian of
//! all magnets at any number of points, in chunks below the binding and dispatch limits.
//!
//! The compiled pipeline ([`FieldPipeline`]) is made once per device; the buffers
//! ([`FieldRun`]) once per scene and chunk size; points stream through them.

use glam::{DMat3, DVec3};

use super::device::GpuContext;
use super::error::GpuError;
pub use super::field_plan::{
    plan_chunk, plan_chunk_paying, plan_groups, ChunkPlan, PlanGoal, PIPELINE_COST_IN_EVALUATIONS,
};
use crate::physics::{Actuator, FieldSample};

pub use super::shared::GROUP;

/// Bytes of output per point: two vec4 of f32.
pub const OUT_BYTES_PER_POINT: u64 = 32;

/// One point's result as the kernel writes it: (bx, by, bz, jxx), (jxy, jxz, jyy, jyz).
pub type GpuFieldValue = [f32; 8];

/// One point's result of the B-only kernel: (bx, by, bz, 0).
pub type GpuBValue = [f32; 4];

/// What the field kernel writes per point (the `B_ONLY` override of shaders/field.wgsl).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Output {
    /// B and the Jacobian, [`GpuFieldValue`].
    BAndJacobian,
    /// B alone, [`GpuBValue`]: the Jacobian's arithmetic is compiled out and half the bytes
    /// move (measured on lavapipe in docs/gpu.md, "B only").
    B,
}

impl Output {
    /// Bytes per point of the kernel's output and of the readback.
    pub fn bytes_per_point(self) -> u64 {
        match self {
            Self::BAndJacobian => OUT_BYTES_PER_POINT,
            Self::B => 16,
        }
    }
}

/// A per-point record the field kernel can write: [`GpuFieldValue`] or [`GpuBValue`], each
/// tied to its [`Output`].
pub trait FieldRecord: bytemuck::Pod {
    /// The kernel output of this record.
    const OUTPUT: Output;
}

impl FieldRecord for GpuFieldValue {
    const OUTPUT: Output = Output::BAndJacobian;
}

impl FieldRecord for GpuBValue {
    const OUTPUT: Output = Output::B;
}

/// The float32 record of `s`, as the field kernels sum it (the inverse of [`to_sample`];
/// J_zz is not stored: the field is divergence-free).
pub fn from_sample(s: &FieldSample) -> GpuFieldValue {
    let j = s.jacobian;
    [
        s.b.x, s.b.y, s.b.z, j.x_axis.x, j.x_axis.y, j.x_axis.z, j.y_axis.y, j.y_axis.z,
    ]
    .map(|x| x as f32)
}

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

mod dispatch;
mod pipeline;
mod profile;
mod run;

pub use pipeline::*;
pub use profile::*;
pub use run::*;

/// B and the Jacobian at every point on the GPU, in chunks; the f32 results as f64 samples.
pub fn eval_points_gpu(
    ctx: &GpuContext,
    pipeline: &FieldPipeline,
    actuator: &Actuator,
    points: &[DVec3],
) -> Result<Vec<FieldSample>, GpuError> {
    let raw: Vec<GpuFieldValue> = eval_records_gpu(ctx, pipeline, actuator, points)?;
    Ok(raw.iter().map(to_sample).collect())
}

/// B alone at every point on the GPU (the B-only kernel), in chunks, as f64 vectors.
pub fn eval_b_gpu(
    ctx: &GpuContext,
    pipeline: &FieldPipeline,
    actuator: &Actuator,
    points: &[DVec3],
) -> Result<Vec<DVec3>, GpuError> {
    let raw: Vec<GpuBValue> = eval_records_gpu(ctx, pipeline, actuator, points)?;
    Ok(raw.iter().map(b_of).collect())
}

/// The kernel's records (of either output) at every point, on buffers made for this call.
fn eval_records_gpu<T: FieldRecord>(
    ctx: &GpuContext,
    pipeline: &FieldPipeline,
    actuator: &Actuator,
    points: &[DVec3],
) -> Result<Vec<T>, GpuError> {
    if points.is_empty() {
        return Ok(Vec::new());
    }
    let run = FieldRun::new(
        ctx,
        pipeline,
        actuator,
        default_chunk(ctx, actuator.magnets.len()).min(points.len()),
    )?;
    let mut raw = Vec::with_capacity(points.len());
    run.run_all(ctx, pipeline, actuator, points, &mut raw)?;
    Ok(raw)
}

/// The f64 B of a B-only record.
pub fn b_of(v: &GpuBValue) -> DVec3 {
    DVec3::new(v[0].into(), v[1].into(), v[2].into())
}

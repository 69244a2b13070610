//! Driver of shaders/derive.wgsl: |B|, grad |B| and the force on a robot from the field
//! kernel's B and Jacobian, on the device.

use super::bindings::derive as bind;
use super::device::GpuContext;
use super::error::GpuError;
use super::field::{GpuFieldValue, GROUP};
use super::layout::DeriveParams;
use super::pipeline::{bind_group, compile};
use super::readback::{buffer, dispatch_dims, read_staging, storage_init};
use super::shaders::derive_source;
use crate::physics::MagnetizationModel;

/// One point's derived values: (|B|, grad|B| x, y, z), (Fx, Fy, Fz, 0).
pub type GpuDerivedValue = [f32; 8];

/// The compiled kernel.
pub struct DerivePipeline {
    pipeline: wgpu::ComputePipeline,
}

impl DerivePipeline {
    /// Compiles the kernel.
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        Ok(Self {
            pipeline: compile(ctx, "derive", &derive_source(), "derive_main", None, &[])?,
        })
    }
}

/// The uniforms for a robot of `volume` m^3 and magnetisation `model`.
pub fn derive_params(
    model: &MagnetizationModel,
    volume: f64,
    n_points: u32,
    groups_x: u32,
) -> DeriveParams {
    let (model_id, ms, chi_over_mu0, moment) = super::shared::force_model_params(model);
    DeriveParams {
        moment: [moment.x as f32, moment.y as f32, moment.z as f32, 0.0],
        n_points,
        model: model_id,
        volume: volume as f32,
        ms: ms as f32,
        chi_over_mu0: chi_over_mu0 as f32,
        groups_x,
        _pad0: 0,
        _pad1: 0,
    }
}

/// Derived quantities of field values (as the field kernel writes them), on the device.
pub fn derive_gpu(
    ctx: &GpuContext,
    pipeline: &DerivePipeline,
    model: &MagnetizationModel,
    volume: f64,
    field: &[GpuFieldValue],
) -> Result<Vec<GpuDerivedValue>, GpuError> {
    if field.is_empty() {
        return Ok(Vec::new());
    }
    let n = field.len();
    let bytes = n as u64 * 32;
    if bytes > ctx.max_binding_bytes() {
        return Err(GpuError::Limits(format!(
            "{n} points exceed one binding; derive in chunks"
        )));
    }
    let (gx, gy) = dispatch_dims(n.div_ceil(GROUP) as u32);
    let params = derive_params(model, volume, n as u32, gx);
    let ubuf = buffer(
        ctx,
        "derive params",
        std::mem::size_of::<DeriveParams>() as u64,
        wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
    );
    ctx.queue
        .write_buffer(&ubuf, 0, bytemuck::bytes_of(&params));
    let input = storage_init(ctx, "derive in", bytemuck::cast_slice(field));
    let out = buffer(
        ctx,
        "derive out",
        bytes,
        wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
    );
    let staging = buffer(
        ctx,
        "derive staging",
        bytes,
        wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
    );
    let bind = bind_group(
        ctx,
        "derive",
        &pipeline.pipeline.get_bind_group_layout(0),
        &[
            (bind::PARAMS, ubuf.as_entire_binding()),
            (bind::FIELD, input.as_entire_binding()),
            (bind::DERIVED, out.as_entire_binding()),
        ],
    );
    let mut enc = ctx.encode_pass("derive", |pass| {
        pass.set_pipeline(&pipeline.pipeline);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups(gx, gy, 1);
    });
    enc.copy_buffer_to_buffer(&out, 0, &staging, 0, bytes);
    ctx.queue.submit([enc.finish()]);
    let mut flat: Vec<f32> = Vec::new();
    read_staging(ctx, &staging, bytes, &mut flat)?;
    Ok(flat
        .chunks_exact(8)
        .map(|c| {
            let mut v = [0f32; 8];
            v.copy_from_slice(c);
            v
        })
        .collect())
}

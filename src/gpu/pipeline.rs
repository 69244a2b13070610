//! What every kernel driver needs to build pipelines and bind groups: compilation with
//! pipeline constants (validation errors as [`GpuError`]), layouts and bind groups made from the
//! binding tables of [`super::bindings`] by name, buffer slices and the offset alignment.

use super::bindings::{Access, Binding};
use super::device::GpuContext;
use super::error::GpuError;

/// Uniform and storage offsets must be multiples of this (WebGPU's maximum alignment).
pub(crate) const ALIGN: u64 = 256;

/// Compiles a WGSL compute entry point with pipeline constants, reporting validation errors
/// as [`GpuError`].
pub fn compile(
    ctx: &GpuContext,
    name: &str,
    source: &str,
    entry: &str,
    layout: Option<&wgpu::PipelineLayout>,
    constants: &[(&str, f64)],
) -> Result<wgpu::ComputePipeline, GpuError> {
    let module = shader_module(ctx, name, source)?;
    compile_module(ctx, name, &module, entry, layout, constants)
}

/// Parses and validates a WGSL module once, for pipelines that specialise it several ways
/// ([`compile_module`]): each pipeline made from the source instead parses and validates the
/// whole module again (about a sixth of the CPU time of a 1024 x 1024 field map's pipeline
/// creation on lavapipe, `perf record`: docs/gpu.md, "Compiling side by side").
pub fn shader_module(
    ctx: &GpuContext,
    name: &str,
    source: &str,
) -> Result<wgpu::ShaderModule, GpuError> {
    let scope = ctx.device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = ctx
        .device
        .create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(name),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
    match pollster::block_on(scope.pop()) {
        Some(e) => Err(GpuError::Pipeline {
            name: name.into(),
            message: e.to_string(),
        }),
        None => Ok(module),
    }
}

/// Compiles `entry` of a parsed `module` with pipeline constants, reporting validation
/// errors as [`GpuError`].
pub fn compile_module(
    ctx: &GpuContext,
    name: &str,
    module: &wgpu::ShaderModule,
    entry: &str,
    layout: Option<&wgpu::PipelineLayout>,
    constants: &[(&str, f64)],
) -> Result<wgpu::ComputePipeline, GpuError> {
    let scope = ctx.device.push_error_scope(wgpu::ErrorFilter::Validation);
    let pipeline = ctx
        .device
        .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(name),
            layout,
            module,
            entry_point: Some(entry),
            compilation_options: wgpu::PipelineCompilationOptions {
                constants,
                ..Default::default()
            },
            cache: ctx.pipeline_cache(),
        });
    if let Some(e) = pollster::block_on(scope.pop()) {
        return Err(GpuError::Pipeline {
            name: name.into(),
            message: e.to_string(),
        });
    }
    Ok(pipeline)
}

/// The layout entries of `table` (every binding, or those named in `only`).
pub fn layout_entries(table: &[Binding], only: Option<&[u32]>) -> Vec<wgpu::BindGroupLayoutEntry> {
    table
        .iter()
        .filter(|b| only.is_none_or(|o| o.contains(&b.index)))
        .map(|b| match b.access {
            Access::Uniform => uniform_entry(b.index),
            Access::Read => storage_entry(b.index, true),
            Access::ReadWrite => storage_entry(b.index, false),
        })
        .collect()
}

/// A bind group of `(binding, resource)` pairs, the bindings named by the constants of
/// [`super::bindings`].
pub fn bind_group(
    ctx: &GpuContext,
    label: &str,
    layout: &wgpu::BindGroupLayout,
    resources: &[(u32, wgpu::BindingResource<'_>)],
) -> wgpu::BindGroup {
    let entries: Vec<wgpu::BindGroupEntry> = resources
        .iter()
        .map(|(binding, resource)| wgpu::BindGroupEntry {
            binding: *binding,
            resource: resource.clone(),
        })
        .collect();
    ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout,
        entries: &entries,
    })
}

fn uniform_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// A pipeline layout of the bind group layouts `groups`, group 0 first.
pub fn pipeline_layout(
    ctx: &GpuContext,
    label: &str,
    groups: &[&wgpu::BindGroupLayout],
) -> wgpu::PipelineLayout {
    let groups: Vec<Option<&wgpu::BindGroupLayout>> = groups.iter().copied().map(Some).collect();
    ctx.device
        .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &groups,
            immediate_size: 0,
        })
}

/// A compute-stage storage buffer at `binding`.
pub fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// `size` bytes of `buf` from `offset`, as a binding.
pub fn slice(buf: &wgpu::Buffer, offset: u64, size: u64) -> wgpu::BindingResource<'_> {
    wgpu::BindingResource::Buffer(wgpu::BufferBinding {
        buffer: buf,
        offset,
        size: std::num::NonZeroU64::new(size),
    })
}

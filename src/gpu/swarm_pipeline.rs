//! The compiled swarm kernels (shaders/swarm.wgsl: reset, plan, finalize, step and the tile
//! interpolation for a plane and a slab) with the field kernel they drive: made once per
//! device and shared by every [`super::swarm::SwarmRun`].

use super::bindings::swarm as bind;
use super::device::GpuContext;
use super::error::GpuError;
use super::field::FieldPipeline;
use super::pipeline::{compile, layout_entries};
use super::shaders::swarm_source;
use crate::swarm::field_tiles::SLAB_NODES;

/// The compiled swarm kernels and the field kernel they drive.
pub struct SwarmPipeline {
    pub(super) reset: wgpu::ComputePipeline,
    pub(super) plan: wgpu::ComputePipeline,
    pub(super) finalize: wgpu::ComputePipeline,
    pub(super) step: wgpu::ComputePipeline,
    /// Tile interpolation, for a plane (one layer of nodes) and a slab (SLAB_NODES layers).
    pub(super) apply: [wgpu::ComputePipeline; 2],
    pub(super) apply_layout: wgpu::BindGroupLayout,
    pub(super) layout: wgpu::BindGroupLayout,
    pub(super) field: FieldPipeline,
}

impl SwarmPipeline {
    /// Compiles the kernels on `ctx`'s device.
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        let entries = layout_entries(&bind::TABLE, None);
        let layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("swarm"),
                entries: &entries,
            });
        let pl = ctx
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("swarm"),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
        let src = swarm_source();
        let make = |entry: &str| compile(ctx, "swarm", &src, entry, Some(&pl), &[]);
        // The tile interpolation leaves `args` out (bind::TILE_APPLY says why).
        let apply_layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("swarm tiles"),
                entries: &layout_entries(&bind::TABLE, Some(&bind::TILE_APPLY)),
            });
        let apply_pl = ctx
            .device
            .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("swarm tiles"),
                bind_group_layouts: &[Some(&apply_layout)],
                immediate_size: 0,
            });
        let apply = |layers: usize| {
            compile(
                ctx,
                "swarm tiles",
                &src,
                "tile_apply_main",
                Some(&apply_pl),
                &[("TILE_LAYERS", layers as f64)],
            )
        };
        Ok(Self {
            reset: make("reset_main")?,
            plan: make("plan_main")?,
            finalize: make("finalize_main")?,
            step: make("step_main")?,
            apply: [apply(1)?, apply(SLAB_NODES)?],
            apply_layout,
            layout,
            field: FieldPipeline::new(ctx)?,
        })
    }
}

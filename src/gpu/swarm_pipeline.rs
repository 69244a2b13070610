//! The compiled swarm kernels (shaders/swarm.wgsl: reset, plan, finalize, step and the tile
//! interpolation for a plane and a slab) with the field kernel they drive: made once per
//! device and shared by every [`super::swarm::SwarmRun`].

use std::collections::HashMap;
use std::sync::Mutex;

use super::bindings::swarm as bind;
use super::device::GpuContext;
use super::error::GpuError;
use super::field::FieldPipeline;
use super::pipeline::{compile, layout_entries, pipeline_layout, storage_entry};
use super::shaders::swarm_source;
use crate::swarm::field_tiles::SLAB_NODES;

/// The compiled swarm kernels and the field kernel they drive.
pub struct SwarmPipeline {
    pub(super) reset: wgpu::ComputePipeline,
    pub(super) plan: wgpu::ComputePipeline,
    pub(super) finalize: wgpu::ComputePipeline,
    pub(super) step: wgpu::ComputePipeline,
    /// Advances the clock after a fused dispatch.
    pub(super) clock: wgpu::ComputePipeline,
    /// Kernels specialised by override constants, by entry point and key: the batched runs'
    /// field (every robot's own design in one dispatch) and the fused many-step kernels (far
    /// orders, or the tiles' node layers, and the step's options); compiled on first use.
    specialised: Mutex<HashMap<(&'static str, [u32; 4]), wgpu::ComputePipeline>>,
    pipeline_layout: wgpu::PipelineLayout,
    /// The fused kernel's: the swarm's bindings, then its output frames (group 1).
    fused_layout: wgpu::PipelineLayout,
    /// Group 1 of the fused kernel: the frames' states.
    pub(super) frames_layout: wgpu::BindGroupLayout,
    /// The steering kernel's: the fused kernel's, then the field points' shifts (group 2).
    steer_layout: wgpu::PipelineLayout,
    /// Group 2 of the steering kernel: the shifts of every world's field point, per step.
    pub(super) shifts_layout: wgpu::BindGroupLayout,
    /// Tile interpolation, for a plane (one layer of nodes) and a slab (SLAB_NODES layers).
    pub(super) apply: [wgpu::ComputePipeline; 2],
    pub(super) apply_layout: wgpu::BindGroupLayout,
    pub(super) layout: wgpu::BindGroupLayout,
    pub(super) field: FieldPipeline,
}

/// The swarm kernels compiled on first use, each with what it is specialised to. The step
/// kernels' `u32` is the step's options they are compiled with (`STEP_FLAGS`, bits of
/// [`super::shared::flags::STEP_OPTIONS`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Kernel {
    /// The batched field kernel (`batch_field_main`) with far-field orders.
    BatchField([u32; 3]),
    /// The fused many-step kernel (`multi_step_main`, shaders/swarm_step.wgsl) with far-field
    /// orders.
    MultiStep([u32; 3], u32),
    /// The fused many-step kernel that interpolates the field over the workspace tiles
    /// (`multi_step_tiles_main`), for tiles of this many node layers (1: a plane; SLAB_NODES:
    /// a slab).
    MultiStepTiles(usize, u32),
    /// The batched runs' tile nodes' field (`batch_nodes_main`): every design's nodes from its
    /// own magnets.
    BatchNodes,
    /// The steering kernel (`steer_steps_main`, shaders/steer_step.wgsl) with far-field orders.
    SteerSteps([u32; 3], u32),
    /// The steering kernel with the field from tiles (`steer_steps_tiles_main`), for tiles of
    /// this many node layers.
    SteerStepsTiles(usize, u32),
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
        let pl = pipeline_layout(ctx, "swarm", &[&layout]);
        let frames_layout = one_storage_buffer(ctx, "swarm frames", false);
        // The steering kernels' shifts, perturbation offsets and perturbation magnets.
        let shifts_layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("swarm steering shifts"),
                entries: &[
                    storage_entry(0, true),
                    storage_entry(1, true),
                    storage_entry(2, true),
                ],
            });
        let fused_layout = pipeline_layout(ctx, "swarm fused", &[&layout, &frames_layout]);
        let steer_layout = pipeline_layout(
            ctx,
            "swarm steering",
            &[&layout, &frames_layout, &shifts_layout],
        );
        let src = swarm_source(ctx.subgroup_lanes());
        let make = |entry: &str| compile(ctx, "swarm", &src, entry, Some(&pl), &[]);
        // The tile interpolation leaves `args` out (bind::TILE_APPLY says why).
        let apply_layout = ctx
            .device
            .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("swarm tiles"),
                entries: &layout_entries(&bind::TABLE, Some(&bind::TILE_APPLY)),
            });
        let apply_pl = pipeline_layout(ctx, "swarm tiles", &[&apply_layout]);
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
        let (reset, plan) = (make("reset_main")?, make("plan_main")?);
        let (finalize, step) = (make("finalize_main")?, make("step_main")?);
        let clock = make("clock_main")?;
        let apply = [apply(1)?, apply(SLAB_NODES)?];
        Ok(Self {
            reset,
            plan,
            finalize,
            step,
            clock,
            specialised: Mutex::new(HashMap::new()),
            pipeline_layout: pl,
            fused_layout,
            frames_layout,
            steer_layout,
            shifts_layout,
            apply,
            apply_layout,
            layout,
            field: FieldPipeline::new(ctx)?,
        })
    }

    /// The kernel `k`, compiled for its specialisation on first use.
    pub(super) fn kernel(
        &self,
        ctx: &GpuContext,
        k: Kernel,
    ) -> Result<wgpu::ComputePipeline, GpuError> {
        let (direct, fused, steer) = (
            &self.pipeline_layout,
            &self.fused_layout,
            &self.steer_layout,
        );
        match k {
            Kernel::BatchField(orders) => {
                self.orders_kernel(ctx, "batch_field_main", orders, None, direct)
            }
            Kernel::MultiStep(orders, step) => {
                self.orders_kernel(ctx, "multi_step_main", orders, Some(step), fused)
            }
            Kernel::MultiStepTiles(layers, step) => {
                self.tiles_kernel(ctx, "multi_step_tiles_main", layers, step, fused)
            }
            Kernel::BatchNodes => {
                self.specialised_with(ctx, "batch_nodes_main", [0; 4], &[], direct)
            }
            Kernel::SteerSteps(orders, step) => {
                self.orders_kernel(ctx, "steer_steps_main", orders, Some(step), steer)
            }
            Kernel::SteerStepsTiles(layers, step) => {
                self.tiles_kernel(ctx, "steer_steps_tiles_main", layers, step, steer)
            }
        }
    }

    /// Step kernel `entry` specialised to tiles of `layers` node layers and the step's options
    /// `step`.
    fn tiles_kernel(
        &self,
        ctx: &GpuContext,
        entry: &'static str,
        layers: usize,
        step: u32,
        layout: &wgpu::PipelineLayout,
    ) -> Result<wgpu::ComputePipeline, GpuError> {
        let consts = [
            ("TILE_LAYERS", layers as f64),
            ("STEP_FLAGS", f64::from(step)),
        ];
        self.specialised_with(ctx, entry, [layers as u32, 0, 0, step], &consts, layout)
    }

    /// Entry `entry` specialised to far orders `orders` and, for a step kernel, the step's
    /// options.
    fn orders_kernel(
        &self,
        ctx: &GpuContext,
        entry: &'static str,
        orders: [u32; 3],
        step: Option<u32>,
        layout: &wgpu::PipelineLayout,
    ) -> Result<wgpu::ComputePipeline, GpuError> {
        let [nx, ny, nz] = orders.map(f64::from);
        let mut consts = vec![("BATCH_NX", nx), ("BATCH_NY", ny), ("BATCH_NZ", nz)];
        consts.extend(step.map(|s| ("STEP_FLAGS", f64::from(s))));
        let [a, b, c] = orders;
        let key = [a, b, c, step.unwrap_or(0)];
        self.specialised_with(ctx, entry, key, &consts, layout)
    }

    /// Entry `entry` compiled with the override constants `consts`, cached under `key`.
    fn specialised_with(
        &self,
        ctx: &GpuContext,
        entry: &'static str,
        key: [u32; 4],
        consts: &[(&str, f64)],
        layout: &wgpu::PipelineLayout,
    ) -> Result<wgpu::ComputePipeline, GpuError> {
        let mut cache = self
            .specialised
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        if let Some(p) = cache.get(&(entry, key)) {
            return Ok(p.clone());
        }
        let p = compile(
            ctx,
            entry,
            &swarm_source(ctx.subgroup_lanes()),
            entry,
            Some(layout),
            consts,
        )?;
        cache.insert((entry, key), p.clone());
        Ok(p)
    }
}

/// A bind group layout of one storage buffer at binding 0 (the fused kernels' groups 1 and 2).
fn one_storage_buffer(ctx: &GpuContext, label: &str, read_only: bool) -> wgpu::BindGroupLayout {
    ctx.device
        .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(label),
            entries: &[storage_entry(0, read_only)],
        })
}

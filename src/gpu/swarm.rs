//! Driver of the swarm kernels (shaders/swarm.wgsl with the field kernel of field.wgsl):
//! every robot advanced by eq. 20 on the device, many steps per submission, with no readback
//! between steps. Per step: reset the indirect arguments, plan the field work per group of 64
//! robots and magnet, one indirect field dispatch per magnet and mode, then the step kernel.
//!
//! [`SwarmPipeline`] is compiled once per device; [`SwarmRun`] holds one swarm's buffers.

use glam::DVec3;

use super::bindings::{field as fbind, swarm as bind};
use super::device::GpuContext;
use super::error::GpuError;
use super::field::{from_sample, to_sample, GpuFieldValue, GROUP};
use super::layout::{DispatchParams, GpuMagnet, GpuPopulation, SwarmParams};
use super::pipeline::{bind_group, slice, ALIGN};
use super::readback::{buffer, dispatch_dims, filled, read_staging};
use super::shared::{flags as flag, force_model_params};
pub use super::swarm_pipeline::SwarmPipeline;
use super::swarm_plan::{batched_order, swarm_params, RunSizes};
pub use super::swarm_plan::{morton_order, work_lists, ListSpec, WorkLists};
pub use super::swarm_profile::{StageTime, StepProfile, StepStage};
use crate::physics::Actuator;
use crate::swarm::batch::BatchLayout;
use crate::swarm::field_tiles::{FieldTiles, MAX_TILE_NODES};

/// Most (group, tile) items a group of robots makes: it is interpolated when its robots lie in
/// a block of 2 x 2 tiles (plan_main in shaders/swarm.wgsl).
const MAX_GROUP_TILES: usize = 4;
use crate::swarm::model::{FieldEvaluation, Workspace};
use crate::swarm::run::SwarmSetup;
use crate::swarm::step::RobotState;

mod build;
mod designs;
mod fused;
mod steer_steps;
pub use fused::{check_steps_per_dispatch, default_steps_per_dispatch, MAX_STEPS_PER_DISPATCH};

/// Steps per submission: long enough to amortise a submit, short enough to keep the command
/// buffer small and the progress bar moving.
const STEPS_PER_SUBMIT: u32 = 64;

/// One swarm's buffers on the device.
pub struct SwarmRun {
    n: usize,
    /// Device slot -> robot index: robots are stored in Morton (Z-curve) order of their start
    /// positions so that each group of 64 is compact and the plan can pick low orders for it.
    order: Vec<u32>,
    /// Batched runs: the designs and the field kernel (one dispatch per step evaluates every
    /// design's field); None: one design, the field by the planned work lists.
    designs: Option<(usize, wgpu::ComputePipeline)>,
    /// Robots per design block: a robot's noise is keyed by its index within its design, so
    /// that a design's robots draw the same kicks batched or alone.
    per_design: usize,
    n_magnets: usize,
    steps_done: u64,
    /// The workspace tiling when the field is interpolated, and the workspace.
    tiles: Option<FieldTiles>,
    workspace: Workspace,
    /// The largest robot's radius (for the magnet contacts' check in `set_actuator`).
    max_radius: f64,
    params: SwarmParams,
    params_buf: wgpu::Buffer,
    mag_uniform: wgpu::Buffer,
    mag_storage: wgpu::Buffer,
    args: wgpu::Buffer,
    clock: wgpu::Buffer,
    field: wgpu::Buffer,
    qpos: wgpu::Buffer,
    qvel: wgpu::Buffer,
    /// Where the field is evaluated: the robots, then the tile nodes.
    points: wgpu::Buffer,
    staging: wgpu::Buffer,
    bind: wgpu::BindGroup,
    apply_bind: wgpu::BindGroup,
    /// Per work list: the specialised field pipeline and its bindings.
    field_lists: Vec<FieldList>,
    n_lists: usize,
    robot_dims: (u32, u32),
    plan_dims: (u32, u32),
    list_groups: u32,
    /// The far orders of the fused many-step kernel where it evaluates every robot's field
    /// directly (`fused.rs`).
    fused_orders: [u32; 3],
    /// Whether the tile nodes' field sums in `field` are those of the present magnets (the
    /// fused kernel with tiles reads them; `set_actuator` makes them stale).
    nodes_ready: bool,
    /// Steps per fused dispatch (None: the default for the run's size).
    steps_per_dispatch: Option<u32>,
    /// The fused kernel's output frames (made on its first dispatch).
    frames: Option<fused::FrameStore>,
    /// The magnets (the steering kernel's far orders follow its field points) and the
    /// steering kernel's planned shifts (made on its first dispatch).
    actuator: Actuator,
    shifts: Option<steer_steps::ShiftStore>,
    /// The steering worlds' perturbation magnets (none until set).
    disturbers: steer_steps::Disturbers,
    /// Steering segments stepped with the field from the tiles so far.
    tiled_segments: u64,
    /// Whether the device is a CPU adapter (lavapipe), whose loop budget bounds the steps of
    /// a fused dispatch.
    cpu_device: bool,
}

/// A vector and a fourth value as a float32 vec4.
fn f4(v: DVec3, w: f64) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, w as f32]
}

/// The magnets as uniform records at a 256-byte stride (each bound alone) and as one packed
/// storage array.
fn magnet_bytes(actuator: &Actuator) -> (Vec<u8>, Vec<u8>) {
    (
        GpuMagnet::aligned_records(actuator, ALIGN as usize),
        GpuMagnet::packed_records(actuator),
    )
}

/// One work list's field dispatch: the pipeline specialised to its kernel, and a bind group
/// of its magnet's record and its slice of the work items.
struct FieldList {
    pipeline: wgpu::ComputePipeline,
    bind: wgpu::BindGroup,
}

/// How a dispatch of a step gets its workgroups.
#[derive(Debug, Clone, Copy)]
enum Groups {
    /// Known on the host: `x` by `y` workgroups.
    Direct(u32, u32),
    /// Written by the finalize kernel: the arguments at this byte offset of `args`.
    Indirect(u64),
}

/// One dispatch of a swarm step ([`SwarmRun::step_dispatches`]).
struct StepDispatch<'r> {
    pipeline: &'r wgpu::ComputePipeline,
    bind: &'r wgpu::BindGroup,
    groups: Groups,
}

impl StepDispatch<'_> {
    /// Records the dispatch into `pass`; `args` holds the indirect arguments.
    fn record(&self, pass: &mut wgpu::ComputePass<'_>, args: &wgpu::Buffer) {
        pass.set_pipeline(self.pipeline);
        pass.set_bind_group(0, self.bind, &[]);
        match self.groups {
            Groups::Direct(x, y) => pass.dispatch_workgroups(x, y, 1),
            Groups::Indirect(at) => pass.dispatch_workgroups_indirect(args, at),
        }
    }
}

impl SwarmRun {
    /// Robots.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the swarm is empty (never: `new` refuses that).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Steps taken so far.
    pub fn steps_done(&self) -> u64 {
        self.steps_done
    }

    /// Replaces the magnets' poses (same number of magnets); the next step reads them. Not
    /// for batched runs (their magnets are the designs').
    pub fn set_actuator(&mut self, ctx: &GpuContext, actuator: &Actuator) -> Result<(), GpuError> {
        if self.designs.is_some() {
            return Err(GpuError::Mismatch(
                "a batched run's magnets are its designs'; they do not move".into(),
            ));
        }
        if actuator.magnets.len() != self.n_magnets {
            return Err(GpuError::Mismatch(format!(
                "the swarm was built for {} magnets, not {}",
                self.n_magnets,
                actuator.magnets.len()
            )));
        }
        let (mu, ms) = magnet_bytes(actuator);
        self.actuator = actuator.clone();
        self.nodes_ready = false;
        ctx.queue.write_buffer(&self.mag_uniform, 0, &mu);
        ctx.queue.write_buffer(&self.mag_storage, 0, &ms);
        // Magnet contacts while the workspace cuts a magnet (bit 6).
        let cuts = !self
            .workspace
            .magnets_cut(actuator, self.max_radius)
            .is_empty();
        self.set_flag(ctx, flag::MAGNET_CONTACTS, cuts);
        // The fused kernel's far orders follow the magnets (they depend on the distance to
        // the workspace).
        self.fused_orders = crate::swarm::batch::far_orders(actuator, &self.workspace);
        // Interpolate only while the tiling's error bound holds for the new poses.
        if let Some(t) = &self.tiles {
            let interp = t.holds(actuator, &self.workspace);
            self.set_flag(ctx, flag::TILES, interp);
        }
        Ok(())
    }

    /// Sets or clears one bit of the run's flags, uploading the parameters if it changed.
    fn set_flag(&mut self, ctx: &GpuContext, bit: u32, on: bool) {
        let flags = (self.params.flags & !bit) | if on { bit } else { 0 };
        if flags != self.params.flags {
            self.params.flags = flags;
            ctx.queue
                .write_buffer(&self.params_buf, 0, bytemuck::bytes_of(&self.params));
        }
    }

    /// Whether the field is interpolated over workspace tiles now (else evaluated at every
    /// robot).
    pub fn interpolating(&self) -> bool {
        self.params.flags & flag::TILES != 0
    }

    /// How the field is evaluated, for manifests and logs.
    pub fn field_evaluation(&self) -> String {
        if let Some((d, _)) = &self.designs {
            return match self.tiles {
                Some(_) => format!(
                    "interpolated over each design's own workspace tiles, {d} designs batched \
                     per dispatch"
                ),
                None => format!("direct at every robot, {d} designs batched per dispatch"),
            };
        }
        match &self.tiles {
            Some(t) if self.interpolating() => t.describe(),
            Some(_) => "direct at every robot (the tiling's bound no longer holds)".into(),
            None => "direct at every robot".into(),
        }
    }

    /// The dispatches of one step in the order they run: reset the dispatch arguments, plan,
    /// the field dispatches, the tile interpolation (the field sums at the robots are then
    /// ready) and, with `with_step`, the step kernel. The one list that the pipelined steps,
    /// the field readback and the profile ([`Self::advance_profiled`]) all record.
    fn step_dispatches<'r>(
        &'r self,
        pipe: &'r SwarmPipeline,
        with_step: bool,
    ) -> Vec<StepDispatch<'r>> {
        let direct = |pipeline, bind, dims: (u32, u32)| StepDispatch {
            pipeline,
            bind,
            groups: Groups::Direct(dims.0, dims.1),
        };
        let mut out = vec![direct(&pipe.reset, &self.bind, (self.list_groups, 1))];
        if let Some((_, batch_field)) = &self.designs {
            // Batched: every robot's own design, in one dispatch.
            out.push(direct(batch_field, &self.bind, self.robot_dims));
        } else {
            out.push(direct(&pipe.plan, &self.bind, self.plan_dims));
            out.push(direct(&pipe.finalize, &self.bind, (self.list_groups, 1)));
            for (list, l) in self.field_lists.iter().enumerate() {
                out.push(StepDispatch {
                    pipeline: &l.pipeline,
                    bind: &l.bind,
                    groups: Groups::Indirect(list as u64 * 12),
                });
            }
            if let Some(t) = &self.tiles {
                // Empty (no workgroups) while the field is evaluated directly.
                let layers = usize::from(t.nodes[2] > 1);
                out.push(StepDispatch {
                    pipeline: &pipe.apply[layers],
                    bind: &self.apply_bind,
                    groups: Groups::Indirect(self.n_lists as u64 * 12),
                });
            }
        }
        if with_step {
            out.push(direct(&pipe.step, &self.bind, self.robot_dims));
        }
        out
    }

    /// The field (float32, widened) that the per-step dispatches would use at every robot, in
    /// robot order: directly evaluated or interpolated as the run of one design does (a
    /// batched run's direct field, `batch_field_main`). Leaves the run's state and
    /// step count as they were. For checks of the field path against its f64 twin.
    pub fn current_field(
        &self,
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
    ) -> Result<Vec<crate::physics::FieldSample>, GpuError> {
        let bytes = self.n as u64 * 32;
        self.evaluate_field_sums(ctx, pipe, true);
        let mut flat: Vec<GpuFieldValue> = Vec::new();
        read_staging(ctx, &self.staging, bytes, &mut flat)?;
        let mut out = vec![crate::physics::FieldSample::nan(); self.n];
        for (v, &i) in flat.iter().zip(&self.order) {
            out[i as usize] = to_sample(v);
        }
        Ok(out)
    }

    /// Runs the per-step field dispatches (without the step): the field sums at the robots
    /// and, while interpolating, at the tile nodes; copies the robots' sums to the staging
    /// buffer when `copy`, then clears them (the step that would have read them clears them)
    /// and puts the step clock back (reset_main counted a step). The tile nodes keep theirs.
    fn evaluate_field_sums(&self, ctx: &GpuContext, pipe: &SwarmPipeline, copy: bool) {
        let bytes = self.n as u64 * 32;
        let mut enc = ctx.encode_pass("swarm field sums", |pass| {
            for d in self.step_dispatches(pipe, false) {
                d.record(pass, &self.args);
            }
        });
        if copy {
            enc.copy_buffer_to_buffer(&self.field, 0, &self.staging, 0, bytes);
        }
        enc.clear_buffer(&self.field, 0, Some(bytes));
        ctx.queue.submit([enc.finish()]);
        ctx.queue.write_buffer(
            &self.clock,
            0,
            bytemuck::cast_slice(&[self.steps_done as u32, 0, 0, 0]),
        );
    }

    /// Advances every robot by `steps` steps, submitting in batches; waits for the device.
    pub fn advance(
        &mut self,
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
        steps: u64,
    ) -> Result<(), GpuError> {
        ctx.checked("the swarm steps", || {
            self.advance_unchecked(ctx, pipe, steps)
        })
    }

    fn advance_unchecked(
        &mut self,
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
        steps: u64,
    ) -> Result<(), GpuError> {
        self.advance_fused(ctx, pipe, steps, |_, _| {})
    }

    /// As [`Self::advance`], every step its own dispatches (reset, plan, field, step),
    /// however the run's field is evaluated: the path the fused kernel is checked against.
    pub fn advance_per_step(
        &mut self,
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
        steps: u64,
    ) -> Result<(), GpuError> {
        let mut left = steps;
        while left > 0 {
            let batch = left.min(STEPS_PER_SUBMIT as u64) as u32;
            let enc = ctx.encode_pass("swarm steps", |pass| {
                let dispatches = self.step_dispatches(pipe, true);
                for _ in 0..batch {
                    for d in &dispatches {
                        d.record(pass, &self.args);
                    }
                }
            });
            ctx.queue.submit([enc.finish()]);
            ctx.wait()?;
            left -= batch as u64;
            self.steps_done += batch as u64;
        }
        Ok(())
    }

    /// As [`Self::advance`], with every dispatch submitted and waited for alone, its wall
    /// time added to its stage (`bench swarm --breakdown`): the same steps, the same states.
    pub fn advance_profiled(
        &mut self,
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
        steps: u64,
    ) -> Result<StepProfile, GpuError> {
        ctx.checked("the profiled swarm steps", || {
            self.profile_fused(ctx, pipe, steps)
        })
    }

    /// Turns the robots' contacts with the actuator's magnets on or off (steering worlds
    /// leave them out, as their f64 twin does).
    pub fn set_magnet_contacts(&mut self, ctx: &GpuContext, on: bool) {
        self.set_flag(ctx, flag::MAGNET_CONTACTS, on);
    }

    /// The robots' current states (float32 on the device, widened).
    pub fn read_states(&self, ctx: &GpuContext) -> Result<Vec<RobotState>, GpuError> {
        ctx.checked("the swarm readback", || self.read_states_unchecked(ctx))
    }

    pub(super) fn read_states_unchecked(
        &self,
        ctx: &GpuContext,
    ) -> Result<Vec<RobotState>, GpuError> {
        let enc = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("swarm readback"),
            });
        self.read_encoded(ctx, enc)
    }

    /// Appends the copy of the states to `enc`, submits it and reads them back.
    fn read_encoded(
        &self,
        ctx: &GpuContext,
        mut enc: wgpu::CommandEncoder,
    ) -> Result<Vec<RobotState>, GpuError> {
        let bytes = self.n as u64 * 16;
        enc.copy_buffer_to_buffer(&self.qpos, 0, &self.staging, 0, bytes);
        enc.copy_buffer_to_buffer(&self.qvel, 0, &self.staging, bytes, bytes);
        ctx.queue.submit([enc.finish()]);
        let mut flat: Vec<[f32; 4]> = Vec::new();
        read_staging(ctx, &self.staging, 2 * bytes, &mut flat)?;
        let (qp, qv) = flat.split_at(self.n);
        Ok(self.decode(qp.iter().copied().zip(qv.iter().copied())))
    }
}

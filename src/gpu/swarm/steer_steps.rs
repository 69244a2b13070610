//! Steering ensembles between exposures (docs/gpu.md, "Steering between exposures"): every
//! world's robot advances by the steps up to its controller's next need of the robot in one
//! dispatch of `steer_steps_main` (shaders/steer_step.wgsl), each step's field taken where the
//! host planned that world's arm and workspace to be, and every step's state comes back in one
//! readback, instead of one submission and one readback per step.

use glam::DVec3;

use super::fused::{
    loop_iterations_per_step, magnet_loop_iterations, tile_loop_iterations_per_step,
};
use super::fused::{CPU_DEVICE_LOOP_BUDGET, MAX_STEPS_PER_DISPATCH};
use super::{buffer, f4, from_sample, read_staging, RobotState};
use super::{GpuContext, GpuError, GpuMagnet, SwarmPipeline, SwarmRun};
use crate::gpu::swarm_pipeline::Kernel;
use crate::physics::{CuboidMagnet, FieldSample};
use crate::swarm::batch::{far_orders_shifted, shift_box};

/// The device's copy of a segment's planned shifts and perturbation offsets, and their bind
/// group (group 2, with the perturbation magnets).
pub(super) struct ShiftStore {
    shifts: wgpu::Buffer,
    offsets: wgpu::Buffer,
    bind: wgpu::BindGroup,
    /// Shifts it holds (steps x robots).
    capacity: u64,
}

/// The steering worlds' perturbation magnets, centred (src/steer/world/disturbance.rs):
/// `per_robot` records per robot, in slot order, on the device.
#[derive(Default)]
pub(super) struct Disturbers {
    pub(super) per_robot: usize,
    buf: Option<wgpu::Buffer>,
    /// The most loop iterations a step's perturbation magnets take (a CPU adapter's loop
    /// budget, `fused::loop_iterations_per_step`): the magnet loop, and per magnet its closed
    /// form's four and its dipole sum's nx + nx ny + nx ny nz.
    iterations: u64,
}

impl SwarmRun {
    /// The most steps [`Self::steer_steps`] takes in one call: the device's limit of a fused
    /// dispatch (on lavapipe its loop budget, for the steering kernel's orders).
    pub fn steer_steps_limit(&self) -> u32 {
        if !self.cpu_device {
            return MAX_STEPS_PER_DISPATCH;
        }
        // The orders of the nearest points beyond every magnet's switch: the most any segment
        // can need; with tiles, the tiles' count too (a segment takes either kernel); and the
        // perturbation magnets' closed forms.
        let all = DVec3::splat(f64::INFINITY);
        let worst = far_orders_shifted(&self.actuator, &self.workspace, -all, all);
        let (m, p) = (self.n_magnets, self.workspace.obstacles.len());
        let mut per_step = loop_iterations_per_step(worst, m, p);
        if let Some(t) = self.fused_tiles() {
            per_step = per_step.max(tile_loop_iterations_per_step(t.nodes_per_tile(), m, p));
        }
        per_step += self.disturbers.iterations;
        (CPU_DEVICE_LOOP_BUDGET / per_step).clamp(1, u64::from(MAX_STEPS_PER_DISPATCH)) as u32
    }

    /// Gives the steering kernels `per_robot` perturbation magnets per robot: `magnets[i
    /// per_robot + d]` is robot `i`'s magnet `d`, centred (`World::disturbance_magnets`), and
    /// `orders[i per_robot + d]` the Gauss-Legendre orders of its dipole sum beyond the switch
    /// (`World::disturbance_orders`). Their offsets come with each segment
    /// ([`Self::steer_steps`]).
    pub fn set_disturbers(
        &mut self,
        ctx: &GpuContext,
        magnets: &[CuboidMagnet],
        orders: &[[u32; 3]],
        per_robot: usize,
    ) -> Result<(), GpuError> {
        if magnets.len() != per_robot * self.n || orders.len() != magnets.len() {
            return Err(GpuError::Mismatch(format!(
                "{} perturbation magnets and {} orders for {} robots of {per_robot} each",
                magnets.len(),
                orders.len(),
                self.n
            )));
        }
        // The orders ride in the record's unused w components (shaders/steer_step.wgsl).
        let record = |k: usize| {
            let mut g = GpuMagnet::from_magnet(&magnets[k]);
            let [nx, ny, nz] = orders[k];
            (g.center[3], g.half[3], g.pol[3]) = (nx as f32, ny as f32, nz as f32);
            g
        };
        let records: Vec<GpuMagnet> = self
            .order
            .iter()
            .flat_map(|&i| (i as usize * per_robot..(i as usize + 1) * per_robot).map(record))
            .collect();
        let buf = (!records.is_empty()).then(|| {
            let b = buffer(
                ctx,
                "swarm steering perturbation magnets",
                std::mem::size_of_val(records.as_slice()) as u64,
                wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            );
            ctx.queue
                .write_buffer(&b, 0, bytemuck::cast_slice(&records));
            b
        });
        let iterations = orders
            .chunks(per_robot.max(1))
            .map(|o| 1 + o.iter().copied().map(magnet_loop_iterations).sum::<u64>())
            .max()
            .unwrap_or(0);
        self.disturbers = Disturbers {
            per_robot,
            buf,
            iterations,
        };
        // The bind group names the magnets' buffer: made again at the next segment.
        self.shifts = None;
        Ok(())
    }

    /// Sets the tile nodes' field sums to `values` (in the order of the tiling's
    /// `node_points`: the f64 field, rounded once to float32), in place of the device's own
    /// float32 evaluation: steering worlds interpolate f64 node values, so that they stay as
    /// close to their f64 twins as with the field evaluated at every robot.
    pub fn set_node_field(
        &mut self,
        ctx: &GpuContext,
        values: &[FieldSample],
    ) -> Result<(), GpuError> {
        let first = self.params.node_first as u64;
        let nodes = (self.params.n_points - self.params.node_first) as usize;
        if self.tiles.is_none() || self.designs.is_some() || values.len() != nodes {
            return Err(GpuError::Mismatch(format!(
                "{} node values for a run of {nodes} tile nodes",
                values.len()
            )));
        }
        let sums: Vec<_> = values.iter().map(from_sample).collect();
        ctx.queue
            .write_buffer(&self.field, first * 32, bytemuck::cast_slice(&sums));
        self.nodes_ready = true;
        Ok(())
    }

    /// Steering segments stepped with the field from the tiles so far (the rest evaluated it
    /// directly).
    pub fn tiled_segments(&self) -> u64 {
        self.tiled_segments
    }

    /// Whether every field point of a segment whose shifts span `lo..=hi` (plane
    /// coordinates; any robot position in the workspace, shifted by any of them) lies in the
    /// run's tiled box, and the run interpolates.
    fn shifts_in_tiles(&self, (lo, hi): (DVec3, DVec3)) -> bool {
        let Some(t) = self.fused_tiles() else {
            return false;
        };
        let h = self.workspace.half_box();
        let (box_lo, box_hi) = (t.lo, t.hi());
        let in_plane = lo.x - h.x >= box_lo[0]
            && hi.x + h.x <= box_hi[0]
            && lo.y - h.y >= box_lo[1]
            && hi.y + h.y <= box_hi[1];
        in_plane
            && if t.size[2] > 0.0 {
                lo.z - h.z >= box_lo[2] && hi.z + h.z <= box_hi[2]
            } else {
                // One layer of nodes: the field points must lie in its plane (1 nm).
                h.z == 0.0 && (lo.z - box_lo[2]).abs() <= 1e-9 && (hi.z - box_lo[2]).abs() <= 1e-9
            }
    }

    /// The shift store, grown to hold `count` shifts (and as many offsets per perturbation
    /// magnet).
    fn shifts_for(&mut self, ctx: &GpuContext, pipe: &SwarmPipeline, count: u64) {
        if self.shifts.as_ref().is_some_and(|s| s.capacity >= count) {
            return;
        }
        let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let shifts = buffer(ctx, "swarm steering shifts", count * 16, usage);
        let per = self.disturbers.per_robot.max(1) as u64;
        let offsets = buffer(ctx, "swarm steering offsets", count * per * 16, usage);
        // Without perturbation magnets the binding still needs a buffer: one empty record.
        let none;
        let magnets = match &self.disturbers.buf {
            Some(b) => b,
            None => {
                let record = std::mem::size_of::<GpuMagnet>() as u64;
                none = buffer(ctx, "swarm steering no magnets", record, usage);
                &none
            }
        };
        fn entry(binding: u32, b: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
            wgpu::BindGroupEntry {
                binding,
                resource: b.as_entire_binding(),
            }
        }
        let bind = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("swarm steering shifts"),
            layout: &pipe.shifts_layout,
            entries: &[entry(0, &shifts), entry(1, &offsets), entry(2, magnets)],
        });
        self.shifts = Some(ShiftStore {
            shifts,
            offsets,
            bind,
            capacity: count,
        });
    }

    /// The segment's shifts and offsets (robot `i`'s step `k`: `[i steps + k]`, and its
    /// magnet `d`'s offset `[(i steps + k) D + d]`) in the kernels' order: slot-major within
    /// each step, the shift in plane coordinates for the tiles (`tiled`) and else the shifted
    /// origin, added in f64 (shaders/steer_step.wgsl says why); an offset's w is 1 while its
    /// magnet is near.
    fn upload_segment(
        &mut self,
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
        (shifts, offsets): (&[DVec3], &[Option<DVec3>]),
        steps: usize,
        tiled: bool,
    ) {
        let ws = &self.workspace;
        let point = |s: DVec3| match tiled {
            true => ws.vector_to_plane(s),
            false => ws.plane.origin + s,
        };
        let per_step: Vec<[f32; 4]> = (0..steps)
            .flat_map(|k| {
                let point = &point;
                self.order
                    .iter()
                    .map(move |&i| f4(point(shifts[i as usize * steps + k]), 0.0))
            })
            .collect();
        let d = self.disturbers.per_robot;
        let per_offset: Vec<[f32; 4]> = (0..steps * (d > 0) as usize)
            .flat_map(|k| {
                self.order.iter().flat_map(move |&i| {
                    let at = (i as usize * steps + k) * d;
                    offsets[at..at + d].iter().map(|o| match o {
                        Some(o) => f4(*o, 1.0),
                        None => [0.0; 4],
                    })
                })
            })
            .collect();
        self.shifts_for(ctx, pipe, per_step.len() as u64);
        let store = self.shifts.as_ref().expect("shifts_for");
        ctx.queue
            .write_buffer(&store.shifts, 0, bytemuck::cast_slice(&per_step));
        if !per_offset.is_empty() {
            ctx.queue
                .write_buffer(&store.offsets, 0, bytemuck::cast_slice(&per_offset));
        }
    }

    /// Advances every robot by `steps` steps (1 to [`Self::steer_steps_limit`]): robot `i`'s
    /// field at step `k` is the actuator's at its plane point plus `shifts[i steps + k]`
    /// (actuator frame, m; the CPU twin's `World::field_point` less the plane point), plus
    /// its perturbation magnets' ([`Self::set_disturbers`]) at their offsets `offsets[(i steps
    /// + k) D + d]` (`World::disturbance_offsets`; empty without magnets). Returns the state
    /// after every step, `[k n + i]`, robot order. One submission and one readback.
    pub fn steer_steps(
        &mut self,
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
        shifts: &[DVec3],
        steps: u32,
        offsets: &[Option<DVec3>],
    ) -> Result<Vec<RobotState>, GpuError> {
        let n = self.n;
        let limit = self.steer_steps_limit();
        if steps == 0 || steps > limit || shifts.len() != steps as usize * n {
            return Err(GpuError::Mismatch(format!(
                "{} shifts for {steps} steering steps of {n} robots (1 to {limit} steps a call)",
                shifts.len()
            )));
        }
        let d = self.disturbers.per_robot;
        if offsets.len() != shifts.len() * d {
            return Err(GpuError::Mismatch(format!(
                "{} perturbation offsets for {} steps of {d} magnets",
                offsets.len(),
                shifts.len()
            )));
        }
        ctx.checked("the steering steps", || {
            let span = shift_box(&self.workspace, shifts.iter().copied());
            let layers = self
                .fused_tiles()
                .filter(|_| self.shifts_in_tiles(span))
                .map(|t| t.nodes[2]);
            let kernel = match layers {
                Some(layers) => {
                    self.evaluate_nodes(ctx, pipe)?;
                    self.tiled_segments += 1;
                    pipe.kernel(ctx, Kernel::SteerStepsTiles(layers, self.step_flags()))?
                }
                // The far orders of the workspace's box widened by the shifts', as the swarm's
                // own where the arm keeps the robots' field points in the workspace.
                None => {
                    let (lo, hi) = span;
                    let orders = far_orders_shifted(&self.actuator, &self.workspace, lo, hi);
                    pipe.kernel(ctx, Kernel::SteerSteps(orders, self.step_flags()))?
                }
            };
            let tiled = layers.is_some();
            self.upload_segment(ctx, pipe, (shifts, offsets), steps as usize, tiled);
            self.frames_for(ctx, pipe, steps as u64);
            let bind = &self.shifts.as_ref().expect("upload_segment").bind;
            let dims = (steps, 1, steps as u64);
            self.submit_fused(ctx, pipe, &kernel, dims, Some((bind, d as u32)));
            let store = self.frames.as_ref().expect("frames_for");
            let staging = store.staging.as_ref().expect("a recording store");
            let mut flat: Vec<[f32; 4]> = Vec::new();
            read_staging(ctx, staging, steps as u64 * n as u64 * 32, &mut flat)?;
            self.steps_done += steps as u64;
            let mut out = Vec::with_capacity(steps as usize * n);
            for step in flat.chunks_exact(2 * n) {
                out.extend(self.decode(step.chunks_exact(2).map(|qv| (qv[0], qv[1]))));
            }
            Ok(out)
        })
    }
}

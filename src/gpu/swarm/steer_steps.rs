//! Steering ensembles between exposures (docs/gpu.md, "Steering between exposures"): every
//! world's robot advances by the steps up to its controller's next need of the robot in one
//! dispatch of `steer_steps_main` (shaders/swarm_step.wgsl), each step's field taken where the
//! host planned that world's arm and workspace to be, and every step's state comes back in one
//! readback, instead of one submission and one readback per step.

use glam::DVec3;

use super::{buffer, f4, from_sample, read_staging, RobotState};
use super::{GpuContext, GpuError, SwarmPipeline, SwarmRun};
use crate::physics::FieldSample;
use crate::swarm::batch::{far_orders_shifted, shift_box};

/// The device's copy of the planned shifts of a segment and its bind group (group 2).
pub(super) struct ShiftStore {
    buf: wgpu::Buffer,
    bind: wgpu::BindGroup,
    /// Shifts it holds (steps x robots).
    capacity: u64,
}

impl SwarmRun {
    /// The most steps [`Self::steer_steps`] takes in one call: the device's limit of a fused
    /// dispatch (on lavapipe its loop budget, for the steering kernel's orders).
    pub fn steer_steps_limit(&self) -> u32 {
        // The orders of the nearest points beyond every magnet's switch: the most any segment
        // can need; with tiles, the tiles' limit too (a segment takes either kernel).
        let all = DVec3::splat(f64::INFINITY);
        let worst = far_orders_shifted(&self.actuator, &self.workspace, -all, all);
        let direct = self.steps_per_dispatch_limit_for(worst);
        match self.fused_tiles() {
            Some(_) => direct.min(self.steps_per_dispatch_limit()),
            None => direct,
        }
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

    /// The shift store, grown to hold `count` shifts.
    fn shifts_for(&mut self, ctx: &GpuContext, pipe: &SwarmPipeline, count: u64) {
        if self.shifts.as_ref().is_some_and(|s| s.capacity >= count) {
            return;
        }
        let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST;
        let buf = buffer(ctx, "swarm steering shifts", count * 16, usage);
        let bind = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("swarm steering shifts"),
            layout: &pipe.shifts_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: buf.as_entire_binding(),
            }],
        });
        self.shifts = Some(ShiftStore {
            buf,
            bind,
            capacity: count,
        });
    }

    /// Advances every robot by `steps` steps (1 to [`Self::steer_steps_limit`]): robot `i`'s
    /// field at step `k` is the actuator's at its plane point plus `shifts[i steps + k]`
    /// (actuator frame, m; the CPU twin's `World::field_point` less the plane point),
    /// with `extra[i]` added at the first step (perturbation magnets). Returns the state after
    /// every step, `[k n + i]`, robot order. One submission and one readback.
    pub fn steer_steps(
        &mut self,
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
        shifts: &[DVec3],
        steps: u32,
        extra: Option<&[FieldSample]>,
    ) -> Result<Vec<RobotState>, GpuError> {
        let n = self.n;
        let limit = self.steer_steps_limit();
        if steps == 0 || steps > limit || shifts.len() != steps as usize * n {
            return Err(GpuError::Mismatch(format!(
                "{} shifts for {steps} steering steps of {n} robots (1 to {limit} steps a call)",
                shifts.len()
            )));
        }
        if extra.is_some_and(|e| e.len() != n) {
            return Err(GpuError::Mismatch(
                "steering steps need one extra field per robot".into(),
            ));
        }
        ctx.checked("the steering steps", || {
            let s = steps as usize;
            let span = shift_box(&self.workspace, shifts.iter().copied());
            let layers = self
                .fused_tiles()
                .filter(|_| self.shifts_in_tiles(span))
                .map(|t| t.nodes[2]);
            let kernel = match layers {
                Some(layers) => {
                    self.evaluate_nodes(ctx, pipe)?;
                    self.tiled_segments += 1;
                    pipe.steer_steps_tiles(ctx, layers)?
                }
                // The far orders of the workspace's box widened by the shifts', as the swarm's
                // own where the arm keeps the robots' field points in the workspace.
                None => {
                    let (lo, hi) = span;
                    pipe.steer_steps(
                        ctx,
                        far_orders_shifted(&self.actuator, &self.workspace, lo, hi),
                    )?
                }
            };
            // Per step and slot: the shift in plane coordinates for the tiles, else the
            // shifted origin, added in f64 (shaders/swarm_step.wgsl says why).
            let ws = &self.workspace;
            let point = |s: DVec3| match layers {
                Some(_) => ws.vector_to_plane(s),
                None => ws.plane.origin + s,
            };
            let per_step: Vec<[f32; 4]> = (0..s)
                .flat_map(|k| {
                    let point = &point;
                    self.order
                        .iter()
                        .map(move |&i| f4(point(shifts[i as usize * s + k]), 0.0))
                })
                .collect();
            self.shifts_for(ctx, pipe, per_step.len() as u64);
            let store = self.shifts.as_ref().expect("shifts_for");
            ctx.queue
                .write_buffer(&store.buf, 0, bytemuck::cast_slice(&per_step));
            if let Some(extra) = extra {
                let sums: Vec<_> = self
                    .order
                    .iter()
                    .map(|&i| from_sample(&extra[i as usize]))
                    .collect();
                ctx.queue
                    .write_buffer(&self.field, 0, bytemuck::cast_slice(&sums));
            }
            self.frames_for(ctx, pipe, steps as u64);
            let bind = &self.shifts.as_ref().expect("shifts_for").bind;
            let dims = (steps, 1, steps as u64);
            self.submit_fused(ctx, pipe, &kernel, dims, Some((bind, extra.is_some())));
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

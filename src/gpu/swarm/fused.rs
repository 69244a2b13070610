//! Many steps per dispatch (docs/gpu.md, "Many steps per dispatch"): where every robot's
//! field is evaluated directly (a batched run, or a run without workspace tiles), one dispatch
//! of `multi_step_main` (shaders/swarm_step.wgsl) advances every robot by many steps, its state
//! in registers, instead of three to six dispatches per step. The steps are those of the
//! per-step kernels (`batch_field_main` then `step_main`), bit for bit.

use glam::DVec3;

use super::{buffer, dispatch_dims, read_staging, RobotState};
use super::{GpuContext, GpuError, StepProfile, StepStage, SwarmPipeline, SwarmRun};
use crate::gpu::shared::{flags, GROUP};
use crate::gpu::swarm_pipeline::Kernel;
use crate::swarm::field_tiles::FieldTiles;

/// Bytes of output frames one fused dispatch may hold on the device (and read back at once).
const FRAME_BYTES_PER_DISPATCH: u64 = 64 << 20;

/// The device's copy of the output frames of a fused dispatch, and its readback buffer.
pub(super) struct FrameStore {
    buf: wgpu::Buffer,
    pub(super) staging: Option<wgpu::Buffer>,
    bind: wgpu::BindGroup,
    /// Frames it holds.
    capacity: u64,
}

/// Robot-steps one fused dispatch aims at: about 0.2-0.5 s of lavapipe on two cores (4-10 M
/// robot-steps/s measured by `bench swarm`), milliseconds on a discrete GPU, far below the
/// watchdogs that end a long dispatch (two seconds on Windows' TDR).
pub const ROBOT_STEPS_PER_DISPATCH: u64 = 1 << 21;

/// The fewest steps a fused dispatch with tiles takes by default: each invocation copies its
/// robot's tile's nodes at the dispatch's first step (without subgroups a gather of 72 values
/// on llvmpipe, some 1.3-2 us against 0.2 us for a whole step; with them a subgroup reads them
/// once, `gpu::tile_copy`), so a dispatch of a few steps (10^6 robots share
/// [`ROBOT_STEPS_PER_DISPATCH`] in 2) would spend most of its time copying. Measured here
/// (`bench swarm --robots 1000000 --steps 64 --field interpolated --steps-per-dispatch K`):
/// 2.9 M robot-steps/s at K = 8, 4.0 M at 32.
pub const MIN_TILE_STEPS_PER_DISPATCH: u32 = 32;

/// The most steps one dispatch may take (`--steps-per-dispatch`): a single robot's run then
/// still stays far below a watchdog on a slow device.
pub const MAX_STEPS_PER_DISPATCH: u32 = 1 << 16;

/// Loop iterations a shader invocation may run on lavapipe: llvmpipe's gallivm ends every loop
/// of an invocation, silently, once all its loops together have run this many iterations
/// (`LP_MAX_TGSI_LOOP_ITERATIONS`, "shared between every loop" of a shader). Measured here: on
/// the default actuator the fused kernel's robots left their twins after 512 steps in one
/// dispatch (520 steps failed `fused_steps_are_the_per_step_kernels_bit_for_bit`, 500 passed).
pub const CPU_DEVICE_LOOP_BUDGET: u64 = 65_535;

/// Loop iterations of one fused step, bounded from the kernel's loops (shaders/swarm_step.wgsl
/// and cuboid.wgsl): per magnet the near closed form's 4 and the dipole sum's nx + nx ny +
/// nx ny nz (a group of lanes may take both), the magnet loops of the field and the contacts,
/// the posts' loops (the first contact, four push-out sweeps, the overlap check), the step's.
pub fn loop_iterations_per_step(orders: [u32; 3], magnets: usize, posts: usize) -> u64 {
    let (m, p) = (magnets as u64, posts as u64);
    1 + m * magnet_loop_iterations(orders) + 2 * (m + 1) + 6 * p + 10
}

/// Loop iterations of one magnet's field at a point, at most: its turn of the magnet loop, the
/// near closed form's 4 and the dipole sum's nx + nx ny + nx ny nz at `orders`.
pub fn magnet_loop_iterations(orders: [u32; 3]) -> u64 {
    let [nx, ny, nz] = orders.map(u64::from);
    1 + 4 + nx + nx * ny + nx * ny * nz
}

/// The most steps of one fused dispatch on a CPU adapter: the loop budget over the bound of
/// a step's iterations (which counts the dipole sums' node loops that the compiler unrolls:
/// 218 steps on the default actuator, where the budget really ran out after 512), at least 1.
pub fn cpu_device_steps_limit(orders: [u32; 3], magnets: usize, posts: usize) -> u32 {
    let per_step = loop_iterations_per_step(orders, magnets, posts);
    (CPU_DEVICE_LOOP_BUDGET / per_step).max(1) as u32
}

/// The most steps of one fused dispatch with tiles on a CPU adapter: as
/// [`cpu_device_steps_limit`], the field's loops replaced by the copy of a tile's
/// `per_tile` nodes (counted every step, although a robot copies them only on entering a
/// tile), at least 1.
pub fn cpu_device_tile_steps_limit(per_tile: usize, magnets: usize, posts: usize) -> u32 {
    let per_step = tile_loop_iterations_per_step(per_tile, magnets, posts);
    (CPU_DEVICE_LOOP_BUDGET / per_step).clamp(1, MAX_STEPS_PER_DISPATCH as u64) as u32
}

/// Loop iterations of one fused step with tiles: [`loop_iterations_per_step`] with the field's
/// loops replaced by the copy of a tile's `per_tile` nodes.
pub fn tile_loop_iterations_per_step(per_tile: usize, magnets: usize, posts: usize) -> u64 {
    let (m, p) = (magnets as u64, posts as u64);
    1 + per_tile as u64 + 2 * (m + 1) + 6 * p + 10
}

/// The steps per fused dispatch for `n` robots: [`ROBOT_STEPS_PER_DISPATCH`] shared among
/// them, from 1 to 4096 (more steps per dispatch than that save nothing measurable, and a
/// frame or a convergence check needs the host anyway).
pub fn default_steps_per_dispatch(n: usize) -> u32 {
    (ROBOT_STEPS_PER_DISPATCH / (n.max(1) as u64)).clamp(1, 4096) as u32
}

/// Refuses a steps-per-dispatch setting of 0 or beyond [`MAX_STEPS_PER_DISPATCH`].
pub fn check_steps_per_dispatch(k: u32) -> Result<u32, String> {
    if (1..=MAX_STEPS_PER_DISPATCH).contains(&k) {
        Ok(k)
    } else {
        Err(format!(
            "is {k}; expected 1 to {MAX_STEPS_PER_DISPATCH} steps per dispatch (the device runs \
             every robot's steps of one dispatch without a pause; more would risk its watchdog)"
        ))
    }
}

impl SwarmRun {
    /// The tiling the fused steps interpolate the field over, if they do (else they evaluate
    /// it directly at every robot).
    pub(super) fn fused_tiles(&self) -> Option<&FieldTiles> {
        self.tiles.as_ref().filter(|_| self.interpolating())
    }

    /// The most steps one fused dispatch may take on this device: on a CPU adapter
    /// (lavapipe) its loop budget's ([`cpu_device_steps_limit`], or with tiles
    /// [`cpu_device_tile_steps_limit`]), else [`MAX_STEPS_PER_DISPATCH`].
    pub fn steps_per_dispatch_limit(&self) -> u32 {
        match self.fused_tiles() {
            Some(t) if self.cpu_device => cpu_device_tile_steps_limit(
                t.nodes_per_tile(),
                self.n_magnets,
                self.workspace.obstacles.len(),
            ),
            Some(_) => MAX_STEPS_PER_DISPATCH,
            None => self.steps_per_dispatch_limit_for(self.fused_orders),
        }
    }

    /// Evaluates the tile nodes' field sums unless they are those of the present magnets: a
    /// batched run's by `batch_nodes_main` (each design's from its own magnets), a run of one
    /// design's by the per-step field dispatches (the plan's orders per group of nodes),
    /// planned for the nodes alone.
    pub(super) fn evaluate_nodes(
        &mut self,
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
    ) -> Result<(), GpuError> {
        if self.nodes_ready {
            return Ok(());
        }
        if self.designs.is_none() {
            // The plan then lists no robot's group: the robots' field is the fused kernel's.
            self.set_flag(ctx, super::flag::NODES_ONLY, true);
            self.evaluate_field_sums(ctx, pipe, false);
            self.set_flag(ctx, super::flag::NODES_ONLY, false);
        } else {
            let kernel = pipe.kernel(ctx, Kernel::BatchNodes)?;
            let nodes = self.params.n_points - self.params.node_first;
            let (x, y) = dispatch_dims(nodes.div_ceil(GROUP as u32));
            let enc = ctx.encode_pass("swarm batched tile nodes", |pass| {
                pass.set_pipeline(&kernel);
                pass.set_bind_group(0, &self.bind, &[]);
                pass.dispatch_workgroups(x, y, 1);
            });
            ctx.queue.submit([enc.finish()]);
        }
        self.nodes_ready = true;
        Ok(())
    }

    /// The fused kernel for the run's field now: with tiles, the nodes' sums are evaluated
    /// first when the magnets moved since (or nothing evaluated them yet).
    fn fused_kernel(
        &mut self,
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
    ) -> Result<wgpu::ComputePipeline, GpuError> {
        if let Some(layers) = self.fused_tiles().map(|t| t.nodes[2]) {
            self.evaluate_nodes(ctx, pipe)?;
            return pipe.kernel(ctx, Kernel::MultiStepTiles(layers, self.step_flags()));
        }
        pipe.kernel(ctx, Kernel::MultiStep(self.fused_orders, self.step_flags()))
    }

    /// The step's options of this run's step kernels (their `STEP_FLAGS`): its flags' options,
    /// the posts if it has any and the perturbation magnets if its worlds have any.
    pub(super) fn step_flags(&self) -> u32 {
        let posts = if self.workspace.obstacles.is_empty() {
            0
        } else {
            flags::POSTS
        };
        let disturbers = if self.disturbers.per_robot == 0 {
            0
        } else {
            flags::DISTURBERS
        };
        (self.params.flags & flags::STEP_OPTIONS) | posts | disturbers
    }

    /// The most steps of one dispatch of a fused kernel of far orders `orders` on this device.
    pub(super) fn steps_per_dispatch_limit_for(&self, orders: [u32; 3]) -> u32 {
        if self.cpu_device {
            cpu_device_steps_limit(orders, self.n_magnets, self.workspace.obstacles.len())
                .min(MAX_STEPS_PER_DISPATCH)
        } else {
            MAX_STEPS_PER_DISPATCH
        }
    }

    /// Sets the steps per fused dispatch (None: [`default_steps_per_dispatch`] within the
    /// device's limit); the steps' results do not depend on it. A setting of 0 or beyond
    /// [`Self::steps_per_dispatch_limit`] is refused.
    pub fn set_steps_per_dispatch(&mut self, k: Option<u32>) -> Result<(), GpuError> {
        if let Some(k) = k {
            check_steps_per_dispatch(k).map_err(GpuError::Limits)?;
            let limit = self.steps_per_dispatch_limit();
            if k > limit {
                return Err(GpuError::Limits(format!(
                    "--steps-per-dispatch is {k}; this device runs at most {limit} steps of \
                     this run per dispatch \
                     (a CPU adapter ends a shader's loops after {CPU_DEVICE_LOOP_BUDGET} \
                     iterations in all; docs/gpu.md, \"Many steps per dispatch\")"
                )));
            }
        }
        self.steps_per_dispatch = k;
        Ok(())
    }

    /// The steps of one fused dispatch of this run.
    pub fn steps_per_dispatch(&self) -> u32 {
        // Within the limit of the field path of now: the magnets may have moved since the
        // setting was checked (the steps do not depend on it).
        let limit = self.steps_per_dispatch_limit();
        self.steps_per_dispatch
            .unwrap_or_else(|| {
                let k = default_steps_per_dispatch(self.n);
                match self.fused_tiles() {
                    Some(_) => k.max(MIN_TILE_STEPS_PER_DISPATCH),
                    None => k,
                }
            })
            .min(limit)
    }

    /// Output frames of `every` steps one fused dispatch takes: its steps' worth, within the
    /// frames' memory (at least one).
    pub fn frames_per_dispatch(&self, every: u64) -> u64 {
        let by_steps = self.steps_per_dispatch() as u64 / every.max(1);
        let by_memory = FRAME_BYTES_PER_DISPATCH / (self.n as u64 * 32).max(1);
        by_steps.min(by_memory).max(1)
    }

    /// The frame store, grown to hold `frames` frames (0: a placeholder for dispatches that
    /// record none).
    pub(super) fn frames_for(&mut self, ctx: &GpuContext, pipe: &SwarmPipeline, frames: u64) {
        if self.frames.as_ref().is_some_and(|f| f.capacity >= frames) {
            return;
        }
        let bytes = (frames * self.n as u64 * 32).max(32);
        let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC;
        let buf = buffer(ctx, "swarm frames", bytes, usage);
        let bind = ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("swarm frames"),
            layout: &pipe.frames_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: buf.as_entire_binding(),
            }],
        });
        let staging = (frames > 0).then(|| {
            let usage = wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST;
            buffer(ctx, "swarm frames staging", bytes, usage)
        });
        self.frames = Some(FrameStore {
            buf,
            staging,
            bind,
            capacity: frames,
        });
    }

    /// Records and submits one fused dispatch of `count` steps, a frame every `every` (0:
    /// none), and the clock's; copies its `frames` frames to the staging buffer. `steer`: the
    /// steering kernel's group 2 and its perturbation magnets per robot.
    pub(super) fn submit_fused(
        &self,
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
        kernel: &wgpu::ComputePipeline,
        (count, every, frames): (u32, u32, u64),
        steer: Option<(&wgpu::BindGroup, u32)>,
    ) {
        let store = self.frames.as_ref().expect("frames_for comes first");
        // clock[0] (steps done) is the device's own; clock[1..4] this dispatch's.
        let magnets = steer.map_or(0, |s| s.1);
        ctx.queue.write_buffer(
            &self.clock,
            4,
            bytemuck::cast_slice(&[count, every, magnets]),
        );
        let mut enc = ctx.encode_pass("swarm fused steps", |pass| {
            pass.set_pipeline(kernel);
            pass.set_bind_group(0, &self.bind, &[]);
            pass.set_bind_group(1, &store.bind, &[]);
            if let Some((shifts, _)) = steer {
                pass.set_bind_group(2, shifts, &[]);
            }
            pass.dispatch_workgroups(self.robot_dims.0, self.robot_dims.1, 1);
            pass.set_pipeline(&pipe.clock);
            pass.dispatch_workgroups(1, 1, 1);
        });
        if let (Some(staging), true) = (&store.staging, frames > 0) {
            let bytes = frames * self.n as u64 * 32;
            enc.copy_buffer_to_buffer(&store.buf, 0, staging, 0, bytes);
        }
        ctx.queue.submit([enc.finish()]);
    }

    /// Advances every robot by `steps` steps, one fused dispatch (and the clock's) per
    /// submission of at most [`Self::steps_per_dispatch`] steps; waits for the device.
    pub(super) fn advance_fused(
        &mut self,
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
        steps: u64,
        mut each: impl FnMut(u32, f64),
    ) -> Result<(), GpuError> {
        let kernel = self.fused_kernel(ctx, pipe)?;
        self.frames_for(ctx, pipe, 0);
        let k = self.steps_per_dispatch() as u64;
        let mut left = steps;
        while left > 0 {
            let count = left.min(k) as u32;
            let t = std::time::Instant::now();
            self.submit_fused(ctx, pipe, &kernel, (count, 0, 0), None);
            ctx.wait()?;
            left -= count as u64;
            self.steps_done += count as u64;
            each(count, t.elapsed().as_secs_f64());
        }
        Ok(())
    }

    /// Advances by `frames` x `every` steps and returns every robot's state at the end of each
    /// frame, in robot order. Frames are recorded on the device, as many a dispatch as
    /// [`Self::frames_per_dispatch`] allows, and read back once per dispatch; a frame longer
    /// than a dispatch is advanced in dispatches of [`Self::steps_per_dispatch`] and read back
    /// alone. No dispatch takes more steps than the device allows (on lavapipe more would cut
    /// the field's loops: [`CPU_DEVICE_LOOP_BUDGET`]).
    pub fn advance_frames(
        &mut self,
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
        frames: u64,
        every: u64,
    ) -> Result<Vec<Vec<RobotState>>, GpuError> {
        ctx.checked("the swarm's fused frames", || {
            let mut out = Vec::with_capacity(frames as usize);
            if every > self.steps_per_dispatch() as u64 {
                for _ in 0..frames {
                    self.advance_fused(ctx, pipe, every, |_, _| {})?;
                    out.push(self.read_states_unchecked(ctx)?);
                }
                return Ok(out);
            }
            let kernel = self.fused_kernel(ctx, pipe)?;
            let per_dispatch = self.frames_per_dispatch(every);
            self.frames_for(ctx, pipe, per_dispatch.min(frames));
            let mut left = frames;
            while left > 0 {
                let f = left.min(per_dispatch);
                let steps = (f * every) as u32; // at most steps_per_dispatch
                self.submit_fused(ctx, pipe, &kernel, (steps, every as u32, f), None);
                let store = self.frames.as_ref().expect("frames_for");
                let staging = store.staging.as_ref().expect("a recording store");
                let mut flat: Vec<[f32; 4]> = Vec::new();
                read_staging(ctx, staging, f * self.n as u64 * 32, &mut flat)?;
                self.steps_done += steps as u64;
                out.extend(
                    flat.chunks_exact(2 * self.n)
                        .map(|s| self.decode(s.chunks_exact(2).map(|qv| (qv[0], qv[1])))),
                );
                left -= f;
            }
            Ok(out)
        })
    }

    /// Device states (position, velocity per slot, in slot order) as robot-order states.
    pub(super) fn decode(
        &self,
        slots: impl Iterator<Item = ([f32; 4], [f32; 4])>,
    ) -> Vec<RobotState> {
        let mut out = vec![
            RobotState {
                q: DVec3::ZERO,
                vel: DVec3::ZERO,
                t_enter: -1.0,
            };
            self.n
        ];
        for ((p, v), &i) in slots.zip(&self.order) {
            out[i as usize] = RobotState {
                q: DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64),
                vel: DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64),
                t_enter: v[3] as f64,
            };
        }
        out
    }

    /// As [`Self::advance_fused`], each dispatch timed (`bench swarm --breakdown`).
    pub(super) fn profile_fused(
        &mut self,
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
        steps: u64,
    ) -> Result<StepProfile, GpuError> {
        let mut profile = StepProfile::new(self.n);
        if self.fused_tiles().is_some() && !self.nodes_ready {
            let t = std::time::Instant::now();
            self.evaluate_nodes(ctx, pipe)?;
            ctx.wait()?;
            profile.add(StepStage::TileNodes, t.elapsed().as_secs_f64());
            let nodes = (self.params.n_points - self.params.node_first) as u64;
            profile.stages[0].workgroups_last_step = nodes.div_ceil(GROUP as u64);
        }
        let groups = self.robot_dims.0 as u64 * self.robot_dims.1 as u64;
        self.advance_fused(ctx, pipe, steps, |count, seconds| {
            profile.add(StepStage::Fused, seconds);
            profile.steps += count as u64;
        })?;
        if let Some(s) = profile
            .stages
            .iter_mut()
            .find(|s| s.stage == StepStage::Fused)
        {
            s.workgroups_last_step = groups;
        }
        Ok(profile)
    }
}

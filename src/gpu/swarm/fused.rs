//! Many steps per dispatch (docs/gpu.md, "Many steps per dispatch"): where every robot's
//! field is evaluated directly (a batched run, or a run without workspace tiles), one dispatch
//! of `multi_step_main` (shaders/swarm_step.wgsl) advances every robot by many steps, its state
//! in registers, instead of three to six dispatches per step. The steps are those of the
//! per-step kernels (`batch_field_main` then `step_main`), bit for bit.

use super::{GpuContext, GpuError, StepProfile, StepStage, SwarmPipeline, SwarmRun};

/// Robot-steps one fused dispatch aims at: about 0.2-0.5 s of lavapipe on two cores (4-10 M
/// robot-steps/s measured by `bench swarm`), milliseconds on a discrete GPU, far below the
/// watchdogs that end a long dispatch (two seconds on Windows' TDR).
pub const ROBOT_STEPS_PER_DISPATCH: u64 = 1 << 21;

/// The most steps one dispatch may take (`--steps-per-dispatch`): a single robot's run then
/// still stays far below a watchdog on a slow device.
pub const MAX_STEPS_PER_DISPATCH: u32 = 1 << 16;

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
    /// Whether [`Self::advance`] runs many steps per dispatch.
    pub fn fused(&self) -> bool {
        self.fused_orders.is_some()
    }

    /// Sets the steps per fused dispatch (None: [`default_steps_per_dispatch`]); the steps'
    /// results do not depend on it.
    pub fn set_steps_per_dispatch(&mut self, k: Option<u32>) -> Result<(), GpuError> {
        if let Some(k) = k {
            check_steps_per_dispatch(k).map_err(GpuError::Limits)?;
        }
        self.steps_per_dispatch = k;
        Ok(())
    }

    /// The steps of one fused dispatch of this run.
    pub fn steps_per_dispatch(&self) -> u32 {
        self.steps_per_dispatch
            .unwrap_or_else(|| default_steps_per_dispatch(self.n))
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
        let orders = self.fused_orders.expect("advance_fused is for fused runs");
        let kernel = pipe.multi_step(ctx, orders)?;
        let k = self.steps_per_dispatch() as u64;
        let mut left = steps;
        while left > 0 {
            let count = left.min(k) as u32;
            let t = std::time::Instant::now();
            // clock[0] (steps done) is the device's own; clock[1] is this dispatch's count.
            ctx.queue
                .write_buffer(&self.clock, 4, bytemuck::cast_slice(&[count]));
            let mut enc = ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("swarm fused steps"),
                });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("swarm fused steps"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&kernel);
                pass.set_bind_group(0, &self.bind, &[]);
                pass.dispatch_workgroups(self.robot_dims.0, self.robot_dims.1, 1);
                pass.set_pipeline(&pipe.clock);
                pass.dispatch_workgroups(1, 1, 1);
            }
            ctx.queue.submit([enc.finish()]);
            ctx.wait()?;
            left -= count as u64;
            self.steps_done += count as u64;
            each(count, t.elapsed().as_secs_f64());
        }
        Ok(())
    }

    /// As [`Self::advance_fused`], each dispatch timed (`bench swarm --breakdown`).
    pub(super) fn profile_fused(
        &mut self,
        ctx: &GpuContext,
        pipe: &SwarmPipeline,
        steps: u64,
    ) -> Result<StepProfile, GpuError> {
        let mut profile = StepProfile::new(self.n);
        let groups = self.robot_dims.0 as u64 * self.robot_dims.1 as u64;
        self.advance_fused(ctx, pipe, steps, |count, seconds| {
            profile.add(StepStage::Fused, seconds);
            profile.steps += count as u64;
        })?;
        if let Some(s) = profile.stages.first_mut() {
            s.workgroups_last_step = groups;
        }
        Ok(profile)
    }
}

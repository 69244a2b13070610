//! Steering ensembles on the GPU: every world's robot is one robot of a
//! float32 swarm run (shaders/swarm.wgsl), and each world's sensors and controller stay the
//! f64 code of [`World`] on the CPU, between steps.
//!
//! Why this split: the actuator only translates, so every world's robot sits near the
//! convergence point of the same four magnets, in its own actuator frame. Per step the host
//! runs each world's controller ([`World::before_step`]), writes where each robot's field is
//! taken (`act_T_m q + R_act^T (w - e)`, [`World::field_point`]) and, while a perturbation
//! magnet is near, that magnet's f64 field at the robot (added to the sums the field kernels
//! accumulate); one submission evaluates the actuator's field at every robot, steps eq. 20 and
//! copies the states back. The step, its noise (the robot index is the world index, the step
//! index the world's) and its contacts are the swarm's, so a world on the GPU is its CPU twin
//! in float32 (the GPU tests of tests/steering.rs). The field is evaluated directly at every robot: the
//! swarm's workspace tiles are fixed in the actuator frame, and the robots' points move with
//! the arm. docs/steering.md gives the measured cost.

use rayon::prelude::*;

use super::run::{driver_of, Plan, SteerError, SteerSetup};
use super::schedule::Schedule;
use super::world::{World, WorldRecord};
use crate::gpu::swarm::{SwarmPipeline, SwarmRun};
use crate::gpu::swarm_plan::RunSizes;
use crate::gpu::{GpuContext, GpuError};
use crate::physics::FieldSample;
use crate::swarm::model::FieldEvaluation;
use crate::swarm::run::SwarmSetup;

/// Refuses an ensemble of `worlds` worlds (and `magnets` magnets) whose buffers outgrow the
/// device's binding limit, before any world or buffer exists (the host's worlds of a run too
/// large for the device would take gigabytes first).
pub fn check_worlds_fit(ctx: &GpuContext, worlds: usize, magnets: usize) -> Result<(), GpuError> {
    // One work list of one item per group: a lower bound of the run's own sizes, which
    // `SwarmRun::new` checks again in full.
    RunSizes::new(worlds, None, 1, 1, magnets, ctx.max_binding_bytes()).map(|_| ())
}

/// Runs `worlds` worlds of `setup` on `device` (the swarm kernels on it) or, with `None`, on
/// the f64 CPU path ([`SteerSetup::run_worlds`]); the arguments as there.
#[allow(clippy::too_many_arguments)]
pub fn run_worlds_on(
    setup: &SteerSetup,
    device: Option<(&GpuContext, &SwarmPipeline)>,
    worlds: usize,
    recorded: usize,
    record_every: u64,
    plan: Option<&Plan>,
    schedule: Option<(&Schedule, f64)>,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<WorldRecord>, SteerError> {
    match device {
        Some((ctx, pipe)) => run_worlds_gpu(
            setup,
            ctx,
            pipe,
            worlds,
            recorded,
            record_every,
            plan,
            schedule,
            progress,
        ),
        None => setup.run_worlds(worlds, recorded, record_every, plan, schedule, progress),
    }
}

/// Runs `worlds` worlds of `setup` as one swarm on the device `ctx`; otherwise as
/// [`SteerSetup::run_worlds`] (the same worlds, drivers and records). `progress(done)` counts
/// in worlds: those ended plus the live ones' share of their longest run.
#[allow(clippy::too_many_arguments)]
pub fn run_worlds_gpu(
    setup: &SteerSetup,
    ctx: &GpuContext,
    pipe: &SwarmPipeline,
    worlds: usize,
    recorded: usize,
    record_every: u64,
    plan: Option<&Plan>,
    schedule: Option<(&Schedule, f64)>,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<WorldRecord>, SteerError> {
    check_worlds_fit(ctx, worlds, setup.actuator.magnets.len())?;
    let ws = setup.world_setup(&setup.spec, &setup.pc);
    let driver = driver_of(plan, schedule);
    let mut all: Vec<World<'_>> = (0..worlds)
        .into_par_iter()
        .map(|i| {
            let mut w = World::new(&ws, i as u32);
            w.start(driver, if i < recorded { record_every } else { 0 });
            w
        })
        .collect();
    let mut ctx_step = setup.ctx.clone();
    ctx_step.field = FieldEvaluation::Direct;
    let swarm = SwarmSetup {
        ctx: ctx_step,
        pops: vec![setup.pc],
        pop_of: vec![0; worlds],
        initial: all.iter().map(World::state).collect(),
    };
    let mut run = SwarmRun::new(ctx, pipe, &setup.actuator, &swarm)?;
    // The worlds' f64 step leaves the actuator's magnets out of the contacts.
    run.set_magnet_contacts(ctx, false);
    let mut points = vec![glam::DVec3::ZERO; worlds];
    let zero = FieldSample {
        b: glam::DVec3::ZERO,
        jacobian: glam::DMat3::ZERO,
    };
    let mut extra = vec![zero; worlds];
    // Progress in worlds: the ended ones, and the live ones by the share of their longest
    // possible run done (the worlds advance together, so none would end for a long time).
    let longest = all
        .first()
        .map_or(setup.ctx.dt, World::latest_end)
        .max(setup.ctx.dt);
    let mut reported = 0usize;
    let mut step = 0u64;
    loop {
        let live: Vec<bool> = all
            .par_iter_mut()
            .map(|w| w.before_step())
            .collect::<Result<_, _>>()?;
        let n_live = live.iter().filter(|l| **l).count();
        let share = (step as f64 * setup.ctx.dt / longest).min(1.0);
        let done = if n_live == 0 {
            worlds
        } else {
            ((worlds - n_live) + (n_live as f64 * share) as usize).min(worlds - 1)
        };
        if done > reported {
            progress(done);
            reported = done;
        }
        if n_live == 0 {
            break;
        }
        step += 1;
        // An ended world keeps its last point (its robot still steps; nothing reads it).
        let disturbed = points
            .par_iter_mut()
            .zip(extra.par_iter_mut())
            .zip(all.par_iter())
            .zip(live.par_iter())
            .map(|(((p, e), w), live)| {
                if !live {
                    return false;
                }
                *p = w.field_point();
                match w.disturbance_field(*p) {
                    Some(f) => {
                        *e = f;
                        true
                    }
                    None => {
                        *e = zero;
                        false
                    }
                }
            })
            .reduce(|| false, |a, b| a || b);
        run.set_field_points(ctx, &points, disturbed.then_some(&extra[..]))?;
        let states = run.step_and_read(ctx, pipe)?;
        all.par_iter_mut()
            .zip(states.into_par_iter())
            .zip(live.par_iter())
            .for_each(|((w, s), live)| {
                if *live {
                    w.set_state(s);
                    w.after_step();
                }
            });
    }
    Ok(all.into_iter().map(World::finish).collect())
}

//! Steering ensembles on the GPU: every world's robot is one robot of a float32 swarm run
//! (shaders/steer_step.wgsl, `steer_steps_main`), and each world's sensors and controller
//! stay the f64 code of [`World`] on the CPU.
//!
//! Why this split: the actuator only translates, so every world's robot sits near the
//! convergence point of the same four magnets, in its own actuator frame. The controller needs
//! the robot only at a microscope exposure, so the host plans each world's steps up to the
//! next one (where each step's field is taken, `act_T_m q + R_act^T (w - e)`,
//! [`World::field_point`], with the arm and the workspace moving as they will), one dispatch
//! steps every robot through them and one readback returns every step's state: one round trip
//! per exposure (per 33 steps at 30 frames/s and 1 ms), not per step. Open-loop plans and
//! replays need no exposure: their segments are as long as the device allows. Perturbation
//! magnets are evaluated on the device too, each world's centred magnets at offsets the host
//! plans with the shifts (src/steer/world/disturbance.rs). The step, its noise (the robot index is the world
//! index, the step index the world's) and its contacts are the swarm's, so a world on the GPU
//! is its CPU twin in float32 (the GPU tests of tests/steering.rs). The field is interpolated
//! over a tiling of the box the worlds' field points take (the workspace widened by the worlds'
//! shifts at the start and a margin, [`STEER_TILE_MARGIN`]) for every segment whose field
//! points lie in it, else evaluated directly at every robot with far orders planned for the
//! workspace's box widened by the segment's shifts (`far_orders_shifted`). docs/gpu.md,
//! "Steering between exposures", gives the cost.

use std::time::Instant;

use glam::DVec3;

use rayon::prelude::*;

use super::run::{Ensemble, SteerError, SteerSetup};
use super::world::{SegmentPlan, World, WorldRecord};
use crate::gpu::swarm::{SwarmPipeline, SwarmRun};
use crate::gpu::{GpuContext, GpuError};
use crate::physics::FieldSample;
use crate::swarm::batch::shift_box;
use crate::swarm::field_tiles::{FieldTiles, MAX_TILE_NODES};
use crate::swarm::model::Confinement;
use crate::swarm::model::FieldEvaluation;
use crate::swarm::run::SwarmSetup;

/// Runs the ensemble's worlds of `setup` on `device` (the swarm kernels on it) or, with `None`,
/// on the f64 CPU path ([`SteerSetup::run_worlds`]).
pub fn run_worlds_on(
    setup: &SteerSetup,
    device: Option<(&GpuContext, &SwarmPipeline)>,
    e: &Ensemble<'_>,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<WorldRecord>, SteerError> {
    match device {
        Some(device) => run_worlds_gpu(setup, device, e, progress),
        None => setup.run_worlds(e, progress),
    }
}

/// Where the time of a GPU ensemble went (`bench steer --breakdown`), s.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SteerProfile {
    /// Segments (one dispatch and one readback each).
    pub segments: u64,
    /// Of them, those whose field came from the tiles of the worlds' field points (the rest
    /// evaluated it directly: a field point left the tiled box).
    pub tiled_segments: u64,
    /// Steps of the device's clock.
    pub steps: u64,
    /// The worlds' sensors, controllers and arms, planned ahead (host, all cores).
    pub plan_s: f64,
    /// Upload of the shifts, the dispatch, the kernel and the readback of every step's state.
    pub device_s: f64,
    /// The records filled in from the states (host, all cores).
    pub records_s: f64,
}

/// Runs the ensemble's worlds of `setup` as one swarm on the device; otherwise as
/// [`SteerSetup::run_worlds`] (the same worlds, drivers and records). `progress(done)` counts
/// in worlds: those ended plus the live ones' share of their longest run.
///
/// The worlds advance together in segments: each world's controller plans the steps up to its
/// next need of the robot (`World::plan_segment`: up to the next exposure in closed loop), one
/// dispatch steps every robot through its world's plan, and one readback brings every step's
/// state back for the records (`World::finish_segment`).
pub fn run_worlds_gpu(
    setup: &SteerSetup,
    device: (&GpuContext, &SwarmPipeline),
    e: &Ensemble<'_>,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<WorldRecord>, SteerError> {
    let mut profile = SteerProfile::default();
    run_segments(setup, device, e, progress, &mut profile)
}

/// As [`run_worlds_gpu`] with no world recorded and no progress, timed.
pub fn run_worlds_gpu_profiled(
    setup: &SteerSetup,
    device: (&GpuContext, &SwarmPipeline),
    e: &Ensemble<'_>,
) -> Result<(Vec<WorldRecord>, SteerProfile), SteerError> {
    let mut profile = SteerProfile::default();
    let e = Ensemble {
        recorded: 0,
        record_every: 0,
        ..*e
    };
    let records = run_segments(setup, device, &e, &|_| {}, &mut profile)?;
    Ok((records, profile))
}

fn run_segments(
    setup: &SteerSetup,
    (ctx, pipe): (&GpuContext, &SwarmPipeline),
    e: &Ensemble<'_>,
    progress: &(dyn Fn(usize) + Sync),
    profile: &mut SteerProfile,
) -> Result<Vec<WorldRecord>, SteerError> {
    let worlds = e.worlds;
    crate::gpu::swarm_plan::check_worlds_fit(ctx, worlds, setup.actuator.magnets.len())?;
    let ws = setup.world_setup(&setup.spec, &setup.pc);
    let mut all: Vec<World<'_>> = (0..worlds)
        .into_par_iter()
        .map(|i| {
            let mut w = World::new(&ws, i as u32);
            w.start(e.driver(), e.every_of(i));
            w
        })
        .collect();
    let mut run = swarm_of(setup, (ctx, pipe), &all)?;
    // Each world's perturbation magnets, centred: their offsets come with every segment.
    let n_dist = all.first().map_or(0, World::disturbance_count);
    if n_dist > 0 {
        let magnets: Vec<_> = all.iter().flat_map(World::disturbance_magnets).collect();
        let orders: Vec<_> = all.iter().flat_map(World::disturbance_orders).collect();
        run.set_disturbers(ctx, &magnets, &orders, n_dist)?;
    }
    let limit = segment_limit(&run, worlds);
    let mut shifts = vec![DVec3::ZERO; worlds * limit as usize];
    // A world's offsets: its steps' perturbation magnets (chunks of at least one, so that the
    // worlds keep their places in the zip below when there is no magnet).
    let mut offsets = vec![None; worlds * (limit as usize * n_dist).max(1)];
    // Progress in worlds: the ended ones, and the live ones by the share of their longest
    // possible run done (the worlds advance together, so none would end for a long time).
    let longest = all
        .first()
        .map_or(setup.ctx.dt, World::latest_end)
        .max(setup.ctx.dt);
    let mut reported = 0usize;
    loop {
        let t = Instant::now();
        let k = all
            .iter()
            .map(|w| w.segment_bound(limit))
            .min()
            .unwrap_or(1);
        let per = k as usize * n_dist;
        let plans: Vec<SegmentPlan> = all
            .par_iter_mut()
            .zip(shifts.par_chunks_mut(k as usize))
            .zip(offsets.par_chunks_mut(per.max(1)))
            .map(|((w, s), o)| w.plan_segment(s, &mut o[..per]))
            .collect::<Result<_, _>>()?;
        let n_live = plans.iter().filter(|p| p.steps > 0).count();
        profile.plan_s += t.elapsed().as_secs_f64();
        if n_live > 0 {
            let t = Instant::now();
            let shifts = &shifts[..worlds * k as usize];
            let offsets = &offsets[..worlds * per];
            let states = run.steer_steps(ctx, pipe, shifts, k as u32, offsets)?;
            profile.device_s += t.elapsed().as_secs_f64();
            profile.segments += 1;
            profile.steps += k;
            let t = Instant::now();
            all.par_iter_mut()
                .zip(plans.par_iter())
                .enumerate()
                .for_each(|(i, (w, p))| w.finish_segment(p, |j| states[j * worlds + i]));
            profile.records_s += t.elapsed().as_secs_f64();
        } else {
            for (w, p) in all.iter_mut().zip(&plans) {
                w.finish_segment(p, |_| unreachable!("no steps"));
            }
        }
        let share = (run.steps_done() as f64 * setup.ctx.dt / longest).min(1.0);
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
    }
    profile.tiled_segments = run.tiled_segments();
    Ok(all.into_iter().map(World::finish).collect())
}

/// How far beyond the shifts its path asks for the tiled box of field points reaches in the
/// plane, m (the robot's lag behind the convergence point, an overshoot); a segment that
/// leaves the box evaluates its field directly.
pub const STEER_TILE_MARGIN: f64 = 2e-3;

/// The tiling of the box the worlds' field points take: the workspace (robot centres) shifted
/// by every world's shift at the start ([`World::field_shift`], in plane coordinates) and by
/// the shifts that follow its path (the arm keeps the convergence point near the robot, so a
/// shift moves opposite to the robot: the goals' box about the first goal, reversed), widened
/// by [`STEER_TILE_MARGIN`] in the plane; across it one layer where every shift lies in one
/// plane parallel to the workspace (a plane workspace, the arm moving within that plane),
/// else the slab's range widened by 1 mm. None where no tiling meets the bound.
fn steering_tiles(setup: &SteerSetup, all: &[World<'_>]) -> Option<FieldTiles> {
    let ws = &setup.ctx.workspace;
    let (lo, hi) = shift_box(ws, all.iter().map(World::field_shift));
    let goals = &setup.spec.goals;
    let g0 = goals.first().copied().unwrap_or(DVec3::ZERO);
    let (d_lo, d_hi) = goals
        .iter()
        .fold((DVec3::ZERO, DVec3::ZERO), |(lo, hi), g| {
            (lo.min(*g - g0), hi.max(*g - g0))
        });
    // Either way along each axis: where the arm starts relative to the first goal varies.
    let ext = DVec3::new(d_hi.x - d_lo.x, d_hi.y - d_lo.y, 0.0);
    let (lo, hi) = (lo - ext, hi + ext);
    let h = ws.half_box();
    let m = STEER_TILE_MARGIN;
    let (w_lo, w_hi) = match ws.confinement {
        Confinement::Plane if hi.z - lo.z <= 1e-12 => (lo.z, lo.z),
        _ => (lo.z - h.z - 1e-3, hi.z + h.z + 1e-3),
    };
    let box_lo = [lo.x - h.x - m, lo.y - h.y - m, w_lo];
    let box_hi = [hi.x + h.x + m, hi.y + h.y + m, w_hi];
    FieldTiles::plan_in_box(&setup.actuator, ws, (box_lo, box_hi), MAX_TILE_NODES)
}

/// The swarm of the worlds' robots on the device, the field from the tiles of their field
/// points ([`steering_tiles`]) or directly at every robot.
fn swarm_of(
    setup: &SteerSetup,
    (ctx, pipe): (&GpuContext, &SwarmPipeline),
    all: &[World<'_>],
) -> Result<SwarmRun, GpuError> {
    let mut ctx_step = setup.ctx.clone();
    ctx_step.field = FieldEvaluation::Direct;
    // One population per world when an ensemble draws each world's robot, else one for all.
    let (pops, pop_of) = if setup.spec.uncertainty.is_some() {
        (
            all.iter().map(World::constants).collect(),
            (0..all.len() as u32).collect(),
        )
    } else {
        (vec![setup.pc], vec![0; all.len()])
    };
    let swarm = SwarmSetup {
        ctx: ctx_step,
        pops,
        pop_of,
        initial: all.iter().map(World::state).collect(),
    };
    let tiles = steering_tiles(setup, all);
    // The nodes' field in f64 on the host, rounded once to float32: the worlds then stay within
    // a few nanometres of their f64 twins (tests/steering.rs; 0.02-0.06 um with the float32
    // field at every robot, 0.2-0.7 um with nodes the device evaluated, where a closed-loop
    // world reached a goal an exposure earlier than its twin).
    let ws = &setup.ctx.workspace;
    let values: Option<Vec<FieldSample>> = tiles.as_ref().map(|t| {
        let points = t.node_points(ws);
        points
            .par_iter()
            .map(|p| setup.actuator.field(*p))
            .collect()
    });
    let mut run = SwarmRun::new_steering(ctx, pipe, &setup.actuator, &swarm, tiles)?;
    if let Some(v) = values {
        run.set_node_field(ctx, &v)?;
    }
    // The worlds' f64 step leaves the actuator's magnets out of the contacts.
    run.set_magnet_contacts(ctx, false);
    Ok(run)
}

/// The most steps of one segment: the device's limit for the steering kernel, within the
/// default robot-steps of a fused dispatch and 64 MiB of returned states.
fn segment_limit(run: &SwarmRun, worlds: usize) -> u64 {
    let by_memory = (64u64 << 20) / (worlds.max(1) as u64 * 32);
    let by_work = crate::gpu::swarm::default_steps_per_dispatch(worlds) as u64;
    (run.steer_steps_limit() as u64)
        .min(by_memory)
        .min(by_work)
        .max(1)
}

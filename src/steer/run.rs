//! A steering run on the f64 CPU path: the set-up from a scene, the open-loop plan (eq. 20
//! on the planner's model), the convergence-point calibration of section 4.1 (eq. 14), and
//! ensembles of independent worlds on all cores.

use glam::DVec3;
use rayon::prelude::*;

use super::drift::DriftModel;
use super::ensemble::RobotPrior;
use super::schedule::Schedule;
use super::spec::{Control, Law, SteerSpec};
use super::track::TrackPlan;
use super::world::{Driver, World, WorldError, WorldRecord, WorldSetup};
use crate::physics::{Actuator, MagnetizationModel};
use crate::swarm::model::SwarmSpec;
use crate::swarm::run::workspace_convergence_point;
use crate::swarm::step::{PopConstants, StepContext};

/// Why a steering run cannot start or finish.
#[derive(Debug, thiserror::Error)]
pub enum SteerError {
    /// The actuator makes no convergence point in the workspace.
    #[error(
        "the actuator makes no local maximum of |B| within the workspace plane and boundary \
         ([workspace]); steering moves a convergence point, so place the workspace where the \
         actuator has one (magswarm cpoint)"
    )]
    NoConvergencePoint,
    /// The planner cannot reach a goal.
    #[error(transparent)]
    World(#[from] WorldError),
    /// The robot would start inside or touching a magnet.
    #[error(
        "the steered robot's start (goal 0 plus steering.start_offset, within \
         steering.start_spread; radius {radius} m) lies inside or touches {magnet}; move the \
         path's start, the offset or the magnet"
    )]
    StartInMagnet {
        /// The magnet's scene key.
        magnet: String,
        /// The robot's radius, m.
        radius: f64,
    },
    /// The tracking law cannot follow the path (`steer::track`).
    #[error(transparent)]
    Track(#[from] super::track::TrackError),
    /// The device refused or failed the ensemble (`steer::gpu`).
    #[error(transparent)]
    Gpu(#[from] crate::gpu::GpuError),
}

/// The plan of an open-loop run: when each goal is commanded (or, for a tracking plan,
/// passed by the planner's reference), the end, and a tracking plan's effector trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Command time of each goal, s.
    pub times: Vec<f64>,
    /// End of the run, s.
    pub end: f64,
    /// `law = "track"`: the effector's translation from its scene pose, sampled at
    /// [`PLAN_RATE`] (the `--schedule` format).
    pub schedule: Option<Schedule>,
    /// `law = "track"`: the planner's reference point (micro-workspace frame) at the same
    /// times.
    pub reference: Option<Schedule>,
}

/// Samples per second of an open-loop tracking plan's effector trajectory: a robot arm's
/// command rate (100 Hz); the arm's own limits smooth the trajectory on a far longer scale.
pub const PLAN_RATE: f64 = 100.0;

/// What drives the worlds of a run: the schedule of a replay, else the open-loop plan, else
/// the closed loop.
/// A steering ensemble to run: how many worlds (each its own noise and start), how many of the
/// first keep a frame and how often, and what drives the arm: a plan (open loop), or a schedule
/// with its duration in place of the controller; neither, the scene's controller.
#[derive(Debug, Clone, Copy)]
pub struct Ensemble<'a> {
    /// Worlds.
    pub worlds: usize,
    /// The first worlds that keep frames.
    pub recorded: usize,
    /// Steps between their frames.
    pub record_every: u64,
    /// Open loop's plan.
    pub plan: Option<&'a Plan>,
    /// A replay's schedule and duration, s.
    pub schedule: Option<(&'a Schedule, f64)>,
}

impl<'a> Ensemble<'a> {
    /// `worlds` worlds under the scene's controller, none keeping frames.
    pub fn of(worlds: usize) -> Self {
        Self {
            worlds,
            recorded: 0,
            record_every: 0,
            plan: None,
            schedule: None,
        }
    }

    /// The first `recorded` worlds keep a frame every `every` steps.
    pub fn recording(self, recorded: usize, every: u64) -> Self {
        Self {
            recorded,
            record_every: every,
            ..self
        }
    }

    /// Driven by `plan` (open loop) where given.
    pub fn with_plan(self, plan: Option<&'a Plan>) -> Self {
        Self { plan, ..self }
    }

    /// Driven by `schedule` (and its duration) in place of the controller, where given.
    pub fn with_schedule(self, schedule: Option<(&'a Schedule, f64)>) -> Self {
        Self { schedule, ..self }
    }

    /// What drives the arm: the schedule where there is one, else the plan (planned steps
    /// where it has them, else its goal times), else the controller on what it observes.
    pub(crate) fn driver(&self) -> Driver<'a> {
        match (self.schedule, self.plan) {
            (Some((s, d)), _) => Driver::Schedule(s, d),
            (None, Some(p)) => match (&p.schedule, &p.reference) {
                (Some(s), Some(r)) => Driver::Planned(s, &p.times, p.end, r),
                _ => Driver::Timed(&p.times, p.end),
            },
            (None, None) => Driver::Observed,
        }
    }

    /// How often world `i` keeps a frame (0: never).
    pub(crate) fn every_of(&self, i: usize) -> u64 {
        if i < self.recorded {
            self.record_every
        } else {
            0
        }
    }
}

/// The scene key of a magnet that the robot (radius `radius`) would start inside or touching:
/// an actuator magnet (actuator frame), or a perturbation magnet on at t = 0 (base frame). A
/// start spread widens the robot by its radius (any start in the disc counts).
fn start_in_magnet(spec: &SteerSpec, actuator: &Actuator, radius: f64) -> Option<String> {
    let start_m = spec.goals[0] + spec.start_offset;
    let reach = radius + spec.start_spread;
    let p_act = spec.act_t_m.transform_point3(start_m);
    if let Some(i) = actuator
        .magnets
        .iter()
        .position(|m| m.distance_to(p_act) < reach)
    {
        return Some(format!("actuator.magnet[{i}]"));
    }
    let rob_t_act = spec.truth.rob_t_act(&spec.truth.rob_t_eff);
    let p_base = (rob_t_act * spec.act_t_m).transform_point3(start_m);
    spec.disturbances
        .iter()
        .enumerate()
        .find_map(|(k, d)| match d {
            super::spec::Disturbance::Magnet { magnet, on, off }
                if *on <= 0.0 && *off > 0.0 && magnet.distance_to(p_base) < reach =>
            {
                Some(format!(
                    "steering.disturbance[{k}] (a perturbation magnet, on from {on} s to {off} s)"
                ))
            }
            _ => None,
        })
}

/// When the planner's world left each goal: goal 0 at the start, goal `k` when it left goal
/// `k - 1` (the last goal's leaving is the end).
fn goal_times(rec: &WorldRecord) -> Vec<f64> {
    let mut times = vec![0.0];
    times.extend(
        rec.goals
            .iter()
            .take(rec.goals.len().saturating_sub(1))
            .map(|g| g.t),
    );
    times
}

/// Everything the worlds share.
pub struct SteerSetup {
    /// The run.
    pub spec: SteerSpec,
    /// The actuator.
    pub actuator: Actuator,
    /// The step settings (the scene's workspace, dt, dynamics; no convergence test).
    pub ctx: StepContext,
    /// The true robot.
    pub pc: PopConstants,
    /// The robot the open-loop planner believes in.
    pub planner_pc: PopConstants,
    /// The convergence point of the actuator's field, actuator frame.
    pub act_x_cp: DVec3,
    /// The tracking law's plan, with the planner's robot as its model (`law = "track"`).
    pub track: Option<TrackPlan>,
    /// The scene's robot, fluid and simulation, which an ensemble's worlds draw theirs about.
    pub prior: RobotPrior,
}

impl SteerSetup {
    /// The set-up of `spec` with `actuator` and the scene's swarm (its first population is the
    /// steered robot).
    pub fn new(
        spec: &SteerSpec,
        actuator: &Actuator,
        swarm: &SwarmSpec,
    ) -> Result<Self, SteerError> {
        let radius = swarm.populations[0].radius;
        if let Some(magnet) = start_in_magnet(spec, actuator, radius) {
            return Err(SteerError::StartInMagnet { magnet, radius });
        }
        let cp = workspace_convergence_point(actuator, &swarm.workspace)
            .ok_or(SteerError::NoConvergencePoint)?;
        let sim = &swarm.simulation;
        let ctx = StepContext::of(swarm, None);
        let pop = &swarm.populations[0];
        let pc = PopConstants::new(pop, &swarm.medium, sim);
        let mut ppop = pop.clone();
        let mut pmedium = swarm.medium;
        let pl = spec.planner;
        if let Some(r) = pl.radius {
            ppop.radius = r;
        }
        if let (Some(ms), MagnetizationModel::SaturatedAligned { .. }) = (pl.ms, ppop.model) {
            ppop.model = MagnetizationModel::SaturatedAligned { ms };
        }
        if let Some(v) = pl.viscosity {
            pmedium.viscosity = v;
        }
        let planner_pc = PopConstants::new(&ppop, &pmedium, sim);
        let track = match spec.control.track() {
            Some(params) => {
                let model = DriftModel::new(actuator, &ctx, &planner_pc, cp.position);
                Some(TrackPlan::new(model, &spec.goals, params, &spec.motion)?)
            }
            None => None,
        };
        Ok(Self {
            spec: spec.clone(),
            actuator: actuator.clone(),
            ctx,
            pc,
            planner_pc,
            act_x_cp: cp.position,
            track,
            prior: RobotPrior {
                pop: pop.clone(),
                medium: swarm.medium,
                sim: *sim,
            },
        })
    }

    /// What the worlds of `spec` share, with the robot `pc` (the truth's or the planner's).
    pub fn world_setup<'a>(&'a self, spec: &'a SteerSpec, pc: &'a PopConstants) -> WorldSetup<'a> {
        WorldSetup {
            spec,
            actuator: &self.actuator,
            ctx: &self.ctx,
            pc,
            act_x_cp: self.act_x_cp,
            // An open loop's tracking plan is the planner's (`plan`); its run replays it.
            track: self
                .track
                .as_ref()
                .filter(|_| matches!(spec.control, Control::ClosedLoop { .. })),
            prior: Some(&self.prior),
        }
    }

    /// The open-loop plan (section 4.2): the planner's model of the robot (eq. 20 with the
    /// planner's viscosity, Ms and radius) in the estimated frames, noise-free and
    /// undisturbed, commanded goal by goal; each goal is held until that robot is within
    /// `arrive` of it, plus `margin` of the time it took. With `law = "track"`, that robot
    /// follows the tracking law's reference instead, seen exactly every step, and the plan is
    /// the effector's trajectory ([`Plan::schedule`]).
    pub fn plan(&self) -> Result<Plan, SteerError> {
        let Control::OpenLoop {
            arrive,
            margin,
            track,
        } = self.spec.control
        else {
            return Ok(Plan {
                times: Vec::new(),
                end: 0.0,
                schedule: None,
                reference: None,
            });
        };
        let (mut nominal, ctx) = self.nominal();
        if let Some(params) = track {
            return self.plan_track(&mut nominal, &ctx, params, arrive);
        }
        let ws = WorldSetup {
            ctx: &ctx,
            ..self.world_setup(&nominal, &self.planner_pc)
        };
        let rec = World::new(&ws, 0).run(Driver::Exact { arrive, margin }, 0)?;
        Ok(Plan {
            times: goal_times(&rec),
            end: rec.end + self.spec.hold,
            schedule: None,
            reference: None,
        })
    }

    /// The planner's world: the estimated frames as the truth, no disturbance, no noise, no
    /// Brownian motion, one start.
    fn nominal(&self) -> (SteerSpec, StepContext) {
        let mut nominal = self.spec.clone();
        nominal.truth = nominal.estimate;
        // The planner's actuator makes its convergence point where the controller believes it
        // is (a calibrated eff_x_cp moves it there).
        if let Some(x) = nominal.eff_x_cp {
            let model = nominal.truth.eff_t_act.transform_point3(self.act_x_cp);
            nominal.truth.eff_t_act.translation += x - model;
        }
        nominal.disturbances.clear();
        nominal.uncertainty = None;
        nominal.start_spread = 0.0;
        nominal.hold = 0.0;
        nominal.motion.repeatability = 0.0;
        nominal.camera.translation_noise = 0.0;
        nominal.camera.rotation_noise = 0.0;
        let mut ctx = self.ctx.clone();
        ctx.brownian = false;
        (nominal, ctx)
    }

    /// The tracking plan: the planner's robot under the tracking law, seen exactly at every
    /// step (no latency, no noise), so that the law's model robot is the planner's robot;
    /// the effector's position every 1 / [`PLAN_RATE`] s is the plan.
    fn plan_track(
        &self,
        nominal: &mut SteerSpec,
        ctx: &StepContext,
        params: super::spec::TrackParams,
        arrive: f64,
    ) -> Result<Plan, SteerError> {
        let plan = self
            .track
            .as_ref()
            .expect("SteerSetup::new makes the tracking plan");
        nominal.control = Control::ClosedLoop {
            tolerance: arrive,
            law: Law::Track(params),
        };
        nominal.microscope.rate = 1.0 / ctx.dt;
        nominal.microscope.latency = 0.0;
        nominal.microscope.noise_px = 0.0;
        nominal.microscope.fov_half = f64::INFINITY;
        let ws = WorldSetup {
            ctx,
            track: Some(plan),
            ..self.world_setup(nominal, &self.planner_pc)
        };
        let every = ((1.0 / (PLAN_RATE * ctx.dt)).round() as u64).max(1);
        let rec = World::new(&ws, 0).run(Driver::Observed, every)?;
        let a0 = rec.frames[0].actuator;
        let t: Vec<f64> = rec.frames.iter().map(|f| f.t).collect();
        let schedule = Schedule {
            t: t.clone(),
            d: rec.frames.iter().map(|f| f.actuator - a0).collect(),
        };
        let reference = Schedule {
            t,
            d: rec
                .frames
                .iter()
                .map(|f| f.reference_m.unwrap_or(DVec3::ZERO))
                .collect(),
        };
        Ok(Plan {
            times: goal_times(&rec),
            end: rec.end + self.spec.hold,
            schedule: Some(schedule),
            reference: Some(reference),
        })
    }

    /// Runs the ensemble's worlds in parallel on the f64 CPU path; `progress(done)` is called
    /// as worlds finish.
    pub fn run_worlds(
        &self,
        e: &Ensemble<'_>,
        progress: &(dyn Fn(usize) + Sync),
    ) -> Result<Vec<WorldRecord>, SteerError> {
        let ws = self.world_setup(&self.spec, &self.pc);
        let done = std::sync::atomic::AtomicUsize::new(0);
        let driver = e.driver();
        (0..e.worlds)
            .into_par_iter()
            .map(|i| {
                let r = World::new(&ws, i as u32).run(driver, e.every_of(i));
                progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
                r.map_err(SteerError::from)
            })
            .collect()
    }

    /// Section 4.1 (eq. 14): with the actuator held at its start, a robot released `offset`
    /// (micro-workspace frame) from the convergence point converges for `settle` seconds; the
    /// microscopes measure it and the camera the target, and the estimated chain turns the
    /// measurement into `eff_x_cp`. Returns the measured and the true `eff_x_cp`.
    pub fn calibrate_convergence_point(&self, offset: DVec3, settle: f64) -> (DVec3, DVec3) {
        let ws = self.world_setup(&self.spec, &self.pc);
        let cp_m =
            crate::steer::frames::rigid_inverse(&self.spec.act_t_m).transform_point3(self.act_x_cp);
        let world = World::new(&ws, 0).with_start(DVec3::new(cp_m.x, cp_m.y, 0.0) + offset);
        let measured = world.measure_convergence_point(settle);
        let truth = self.spec.truth.eff_t_act.transform_point3(self.act_x_cp);
        (measured, truth)
    }
}

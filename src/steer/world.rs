//! One steering world on the f64 CPU path: a robot in the workspace, the actuator on the
//! arm, the sensors and the controller, advanced by the swarm's step of eq. 20
//! ([`step_robot`]) with the actuator's pose changing every step.
//!
//! The robot's state lives in the micro-workspace's plane coordinates (the frame the fluid
//! and the dish move with). The actuator and the workspace only translate in the base frame,
//! so the field at the robot is the actuator's field at
//! `p_act = act_T_m q + R_act^T (w(t) - e(t))`, with `e` the effector's translation and `w`
//! the workspace's (docs/steering.md); a perturbation magnet fixed in the base frame is
//! carried into the actuator frame the same way (world/disturbance.rs).

use std::collections::VecDeque;

use glam::{DAffine3, DMat3, DVec3};

use super::ensemble::RobotPrior;
use super::frames::rigid_inverse;
use super::frames::FrameChain;
use super::motion::Effector;
use super::path::distance_to_polyline;
use super::schedule::Schedule;
use super::spec::{Control, SteerSpec};
use super::stats::{ErrorStats, LogHistogram, RunningStats};
use super::track::TrackPlan;
use crate::physics::{Actuator, FieldSample};
use crate::swarm::noise::{noise_u32, normal_pair, unit_open};
use crate::swarm::step::{step_robot, PopConstants, RobotState, StepContext};

mod control;
mod disturbance;
mod segment;
mod sensors;
mod tracker;
pub use disturbance::{disturbance_sum, plane_vector};
pub use segment::SegmentPlan;

/// What moves the effector.
#[derive(Debug, Clone, Copy)]
pub enum Driver<'a> {
    /// Replay: the effector's translation over time; the run lasts `duration`.
    Schedule(&'a Schedule, f64),
    /// Open loop: goal `k` from time `times[k]`; the run ends at `end`.
    Timed(&'a [f64], f64),
    /// Closed loop on the microscope's observations (the spec's `Control::ClosedLoop`).
    Observed,
    /// An open-loop tracking plan: the effector's translation over time, goal `k` counted
    /// from `times[k]`, the run ending at `end`, and the planner's reference point over time
    /// (micro-workspace frame, for the records).
    Planned(&'a Schedule, &'a [f64], f64, &'a Schedule),
    /// The planner's own rule: the next goal once the (noise-free) robot is within `arrive`,
    /// held a further `margin` of the time taken; refused past the goal timeout.
    Exact {
        /// m.
        arrive: f64,
        /// Fraction of the time taken.
        margin: f64,
    },
}

/// One recorded instant of a world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathFrame {
    /// Time, s.
    pub t: f64,
    /// The robot, base frame, m.
    pub robot: DVec3,
    /// The current goal, base frame, m.
    pub goal: DVec3,
    /// The actuator frame's origin, base frame, m.
    pub actuator: DVec3,
    /// The convergence point of the actuator's own field, base frame, m.
    pub cp: DVec3,
    /// The robot as the controller last saw it, base frame (closed loop).
    pub observed: Option<DVec3>,
    /// The tracking law's reference point, base frame.
    pub reference: Option<DVec3>,
    /// The robot, micro-workspace frame, m.
    pub robot_m: DVec3,
    /// The convergence point, micro-workspace frame, m.
    pub cp_m: DVec3,
    /// The tracking law's reference point, micro-workspace frame, m.
    pub reference_m: Option<DVec3>,
}

/// A goal point's outcome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalEvent {
    /// Goal index.
    pub goal: usize,
    /// When the controller left it for the next (or the run ended), s.
    pub t: f64,
    /// Distance from the robot to the goal then, micro-workspace frame, m.
    pub error: f64,
    /// Whether the controller's rule was met (closed loop: seen within the tolerance; open
    /// loop: always; missed goals timed out).
    pub reached: bool,
}

/// Everything a world produced.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WorldRecord {
    /// Frames every `record_every` steps (empty if not recorded).
    pub frames: Vec<PathFrame>,
    /// One event per goal visited.
    pub goals: Vec<GoalEvent>,
    /// Distance from the robot to the planned polyline over every step after the first goal
    /// was left, m (p95 only for recorded worlds, NaN for the others).
    pub path_error: ErrorStats,
    /// Time at the end, s.
    pub end: f64,
    /// Whether `steering.max_time` ended the run (before its path, plan or replay did).
    pub stopped_at_max_time: bool,
}

/// Why a world could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorldError {
    /// The planner's robot did not reach a goal within the timeout.
    #[error(
        "goal {goal} at ({u:.6}, {v:.6}) m is not reached within steering.goal_timeout = \
         {timeout} s by the planner's model (distance left {left:.3e} m); the arm's \
         steering.motion limits or the robot's force are too small for this path"
    )]
    Unreachable {
        /// Goal index.
        goal: usize,
        /// Goal u, m.
        u: f64,
        /// Goal v, m.
        v: f64,
        /// s.
        timeout: f64,
        /// m.
        left: f64,
    },
}

/// The fixed inputs of a world.
pub struct WorldSetup<'a> {
    /// The run.
    pub spec: &'a SteerSpec,
    /// The actuator's magnets, actuator frame.
    pub actuator: &'a Actuator,
    /// The step settings (workspace in the actuator frame at the start, dt, dynamics).
    pub ctx: &'a StepContext,
    /// The robot's constants.
    pub pc: &'a PopConstants,
    /// The convergence point of the actuator's field, actuator frame.
    pub act_x_cp: DVec3,
    /// The tracking law's plan (`law = "track"`), else `None`.
    pub track: Option<&'a TrackPlan>,
    /// What an ensemble's worlds draw their robot about (`[steering.uncertainty]`).
    pub prior: Option<&'a RobotPrior>,
}

/// Noise streams of a world (event counters keep them independent of the step count).
const STREAM_START: u32 = 0;
const STREAM_MICROSCOPE: u32 = 1;
const STREAM_CAMERA: u32 = 2;
const STREAM_ARM: u32 = 3;

/// A world in progress.
pub struct World<'a> {
    s: &'a WorldSetup<'a>,
    index: u32,
    seed: u64,
    /// The world's true frames (the scene's, or drawn for an ensemble).
    truth: FrameChain,
    /// The world's true robot (the scene's, or drawn for an ensemble).
    pc: PopConstants,
    /// Actuator rotation in the base, and the actuator origin at the start (truth).
    r_act: DMat3,
    a0: DVec3,
    /// rob_T_m at the start (truth).
    rob_t_m0: DAffine3,
    eff_x_cp: DVec3,
    state: RobotState,
    eff: Effector,
    arm_error: DVec3,
    step: u64,
    goal: usize,
    goal_since: f64,
    integral: DVec3,
    /// Observations on their way to the controller: (time available, m frame, base frame).
    pending: VecDeque<(f64, DVec3, DVec3)>,
    observed: Option<(DVec3, DVec3)>,
    markers: DAffine3,
    events: [u32; 4],
    /// The tracking law's controller (`law = "track"`).
    track: Option<tracker::Tracker<'a>>,
    /// The run in progress (set by `start`).
    run: RunState<'a>,
}

/// The per-run state of the loop: what drives the world, what it has recorded, and the
/// controller's timers.
struct RunState<'a> {
    driver: Option<Driver<'a>>,
    record_every: u64,
    rec: WorldRecord,
    /// Every step's path error, kept only by recorded worlds (for the exact 95th percentile).
    path_errors: Vec<f64>,
    path_stats: RunningStats,
    /// An ensemble's unrecorded world: its path errors' histogram (for the 95th percentile).
    path_hist: Option<LogHistogram>,
    cam_every: u64,
    mic_every: u64,
    /// Closed loop: the tolerance; open loop: the planner's arrival distance, m.
    tol: f64,
    /// The planner's rule: the time the current goal is held until.
    hold_until: Option<f64>,
    /// Closed loop: the end once the last goal is reached and `hold` has passed.
    end_at: Option<f64>,
    ended: bool,
    /// While a segment is planned without the robot (`segment.rs`): the records that wait for
    /// the robot's state at their step.
    deferred: Option<Vec<segment::Deferred>>,
}

impl Default for RunState<'_> {
    fn default() -> Self {
        Self {
            driver: None,
            record_every: 0,
            rec: WorldRecord::default(),
            path_errors: Vec::new(),
            path_stats: RunningStats::default(),
            path_hist: None,
            cam_every: 1,
            mic_every: 1,
            tol: 0.0,
            hold_until: None,
            end_at: None,
            ended: false,
            deferred: None,
        }
    }
}

impl<'a> World<'a> {
    /// World `index` of the run, at the start.
    pub fn new(s: &'a WorldSetup<'a>, index: u32) -> Self {
        let spec = s.spec;
        let seed = spec.seed ^ 0x5354_4545_5200_0000;
        let (truth, pc) = match (spec.uncertainty, s.prior) {
            (Some(u), Some(prior)) => {
                let d = prior.draw(&u, &spec.truth, seed, index);
                (d.truth, d.pc)
            }
            _ => (spec.truth, *s.pc),
        };
        let rob_t_act = truth.rob_t_act(&truth.rob_t_eff);
        let mut w = Self {
            s,
            index,
            seed,
            truth,
            pc,
            r_act: rob_t_act.matrix3,
            a0: rob_t_act.translation,
            rob_t_m0: rob_t_act * spec.act_t_m,
            eff_x_cp: spec
                .eff_x_cp
                .unwrap_or_else(|| spec.estimate.eff_t_act.transform_point3(s.act_x_cp)),
            state: RobotState {
                q: DVec3::ZERO,
                vel: DVec3::ZERO,
                t_enter: -1.0,
            },
            eff: Effector::default(),
            arm_error: DVec3::ZERO,
            step: 0,
            goal: 0,
            goal_since: 0.0,
            integral: DVec3::ZERO,
            pending: VecDeque::new(),
            observed: None,
            markers: DAffine3::IDENTITY,
            events: [0; 4],
            track: s.track.map(|p| tracker::Tracker::new(p, spec.goals[0])),
            run: RunState::default(),
        };
        let mut start = spec.goals[0] + spec.start_offset;
        if let Some(&own) = spec.world_starts.get(index as usize) {
            start = own;
        } else if spec.start_spread > 0.0 {
            // Uniform in the disc: a direction from a normal pair, the radius from sqrt(U).
            let [a, b] = w.normals(STREAM_START);
            let u = unit_open(noise_u32(w.seed, index, u32::MAX, 0));
            let dir = glam::DVec2::new(a, b).normalize_or_zero();
            start += DVec3::new(dir.x, dir.y, 0.0) * spec.start_spread * u.sqrt();
        }
        w.state.q = DVec3::new(start.x, start.y, 0.0);
        w.markers = w.measure_markers();
        w
    }

    fn normals(&mut self, stream: u32) -> [f64; 2] {
        let k = self.events[stream as usize];
        self.events[stream as usize] += 1;
        normal_pair(self.seed ^ (stream as u64) << 40, self.index, k, 0)
    }

    fn normal3(&mut self, stream: u32) -> [f64; 3] {
        let [a, b] = self.normals(stream);
        let [c, _] = self.normals(stream);
        [a, b, c]
    }

    /// Time now, s.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.s.ctx.dt
    }

    /// The workspace's displacement at `t` (base frame).
    fn workspace_shift(&self, t: f64) -> DVec3 {
        self.s
            .spec
            .disturbances
            .iter()
            .map(|d| d.workspace_shift(t))
            .sum()
    }

    /// The true effector pose now.
    fn rob_t_eff(&self) -> DAffine3 {
        DAffine3::from_translation(self.eff.pos) * self.truth.rob_t_eff
    }

    /// A base-frame point of the micro-workspace frame at time `t`.
    fn m_to_rob(&self, t: f64, p: DVec3) -> DVec3 {
        self.workspace_shift(t) + self.rob_t_m0.transform_point3(p)
    }

    /// Where the actuator's field acts on the robot now, actuator frame:
    /// `act_T_m q + R_act^T (w(t) - e(t))` (docs/steering.md).
    pub fn field_point(&self) -> DVec3 {
        self.s.ctx.workspace.from_plane(self.state.q) + self.field_shift()
    }

    /// [`Self::field_point`] less the robot's plane point: `R_act^T (w(t) - e(t))`.
    pub fn field_shift(&self) -> DVec3 {
        self.r_act.transpose() * (self.workspace_shift(self.time()) - self.eff.pos)
    }

    /// The field at the robot now: the actuator's and every active perturbation magnet's,
    /// in the actuator frame.
    fn field(&self) -> FieldSample {
        let p = self.field_point();
        let mut f = self.s.actuator.field(p);
        if let Some(g) = self.disturbance_field() {
            f.b += g.b;
            f.jacobian += g.jacobian;
        }
        f
    }

    /// One step of eq. 20 for the robot in the field at the start of the step (the swarm's
    /// step, docs/swarm.md), on the f64 CPU path.
    fn step_robot(&mut self) {
        let field = self.field();
        step_robot(
            self.s.ctx,
            &self.pc,
            &field,
            &[],
            &mut self.state,
            self.index,
            self.step as u32,
        );
    }

    /// Moves on to goal `k`, recording the outcome of the goal left.
    fn advance_goal(&mut self, reached: bool) {
        let t = self.time();
        self.run.rec.goals.push(GoalEvent {
            goal: self.goal,
            t,
            error: (self.state.q - self.s.spec.goals[self.goal]).length(),
            reached,
        });
        self.defer(segment::Fill::Goal(self.run.rec.goals.len() - 1));
        self.goal += 1;
        self.goal_since = t;
        self.integral = DVec3::ZERO;
        if self.goal < self.s.spec.goals.len() && self.track.is_none() {
            self.command(self.s.spec.goals[self.goal], true);
        }
    }

    fn frame(&self) -> PathFrame {
        let t = self.time();
        let g = self.s.spec.goals[self.goal.min(self.s.spec.goals.len() - 1)];
        let a = self.a0 + self.eff.pos;
        let cp = a + self.r_act * self.s.act_x_cp;
        PathFrame {
            t,
            robot: self.m_to_rob(t, self.state.q),
            goal: self.m_to_rob(t, g),
            actuator: a,
            cp,
            observed: self.observed.map(|o| o.1),
            reference: self.reference_now().map(|r| self.m_to_rob(t, r)),
            robot_m: self.state.q,
            cp_m: rigid_inverse(&self.rob_t_m0).transform_point3(cp - self.workspace_shift(t)),
            reference_m: self.reference_now(),
        }
    }

    /// Runs the world to its end under `driver` on the f64 CPU path, recording a frame every
    /// `record_every` steps (0: none).
    pub fn run(mut self, driver: Driver<'a>, record_every: u64) -> Result<WorldRecord, WorldError> {
        self.start(driver, record_every);
        while self.before_step()? {
            self.step_robot();
            self.after_step();
        }
        Ok(self.finish())
    }

    /// Starts a run under `driver`, recording a frame every `record_every` steps (0: none).
    /// An engine then calls, per step, [`Self::before_step`] (sensors and controller), moves
    /// the robot in the field at [`Self::field_point`] (plus [`Self::disturbance_field`]),
    /// hands it back with [`Self::set_state`], and calls [`Self::after_step`]; [`Self::run`]
    /// does so on the CPU, `steer::gpu` for a whole ensemble on the device.
    pub fn start(&mut self, driver: Driver<'a>, record_every: u64) {
        let spec = self.s.spec;
        let dt = self.s.ctx.dt;
        let every = |rate: f64| ((1.0 / (rate * dt)).round() as u64).max(1);
        self.run = RunState {
            driver: Some(driver),
            record_every,
            cam_every: every(spec.camera.rate),
            mic_every: every(spec.microscope.rate),
            path_hist: (spec.uncertainty.is_some() && record_every == 0)
                .then(LogHistogram::default),
            tol: match spec.control {
                Control::ClosedLoop { tolerance, .. } => tolerance,
                Control::OpenLoop { arrive, .. } => arrive,
            },
            ..RunState::default()
        };
        if !matches!(driver, Driver::Schedule(..) | Driver::Planned(..)) {
            self.command(spec.goals[0], true);
        }
    }

    /// The end of the longest run its driver allows, s (a replay's duration, the open-loop
    /// plan's end, else `steering.max_time`; never past `max_time`).
    pub fn latest_end(&self) -> f64 {
        let max = self.s.spec.max_time;
        match self.run.driver {
            Some(Driver::Schedule(_, d)) => d.min(max),
            Some(Driver::Timed(_, end) | Driver::Planned(_, _, end, _)) => end.min(max),
            _ => max,
        }
    }

    /// Whether the world has ended.
    pub fn ended(&self) -> bool {
        self.run.ended
    }

    /// The sensors, the controller and the records at the start of a step. Returns whether
    /// the world goes on (false once it has ended; the robot must then not be moved).
    pub fn before_step(&mut self) -> Result<bool, WorldError> {
        if self.run.ended {
            return Ok(false);
        }
        let go = self.control()?;
        if !go {
            self.run.ended = true;
            return Ok(false);
        }
        let r = &self.run;
        if r.record_every > 0 && self.step % r.record_every == 0 {
            let f = self.frame();
            self.run.rec.frames.push(f);
            self.defer(segment::Fill::Frame(self.run.rec.frames.len() - 1));
        }
        let spec = self.s.spec;
        if self.goal >= 1 && self.goal < spec.goals.len() && !self.defer(segment::Fill::Path) {
            self.count_path_error(self.state.q);
        }
        Ok(true)
    }

    /// Counts the robot at `q` (at this step) in the path error's statistics.
    fn count_path_error(&mut self, q: DVec3) {
        let d = distance_to_polyline(&self.s.spec.goals, q);
        self.run.path_stats.push(d);
        if let Some(h) = self.run.path_hist.as_mut() {
            h.push(d);
        }
        if self.run.record_every > 0 {
            self.run.path_errors.push(d);
        }
    }

    /// The robot's state after the step, from an engine other than this world's own.
    pub fn set_state(&mut self, state: RobotState) {
        self.state = state;
    }

    /// The end of a step: the arm moves, the clock advances.
    pub fn after_step(&mut self) {
        if !matches!(
            self.run.driver,
            Some(Driver::Schedule(..) | Driver::Planned(..))
        ) {
            self.eff.step(&self.s.spec.motion, self.s.ctx.dt);
        }
        self.step += 1;
    }

    /// The record of the run, at its end.
    pub fn finish(mut self) -> WorldRecord {
        let spec = self.s.spec;
        let n_goals = spec.goals.len();
        let timed = matches!(
            self.run.driver,
            Some(Driver::Timed(..) | Driver::Planned(..))
        );
        if self.goal < n_goals {
            let t = self.time();
            self.run.rec.goals.push(GoalEvent {
                goal: self.goal,
                t,
                error: (self.state.q - spec.goals[self.goal]).length(),
                reached: timed,
            });
        }
        if self.run.record_every > 0 {
            let f = self.frame();
            self.run.rec.frames.push(f);
        }
        let mut rec = std::mem::take(&mut self.run.rec);
        rec.end = self.time();
        // Recorded worlds: from every value (the mean and std summed in sorted order); the
        // others from the running sums, with no 95th percentile (NaN).
        rec.path_error = if self.run.record_every > 0 {
            ErrorStats::of(&mut self.run.path_errors)
        } else {
            let p95 = self
                .run
                .path_hist
                .as_ref()
                .map_or(f64::NAN, |h| h.quantile(0.95));
            self.run.path_stats.stats(p95)
        };
        rec
    }

    /// The world's true robot (the robot constants its engine steps it with).
    pub fn constants(&self) -> PopConstants {
        self.pc
    }

    /// The robot's state now (plane coordinates of the micro-workspace).
    pub fn state(&self) -> RobotState {
        self.state
    }

    /// The same world with the robot starting at `q` (micro-workspace plane coordinates).
    pub fn with_start(mut self, q: DVec3) -> Self {
        self.state.q = q;
        self
    }
}

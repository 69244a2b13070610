//! The tracking law in a world (`law = "track"`, docs/steering.md "The tracking law").
//!
//! Every step, the controller
//! 1. advances its model of the robot (`q^`, `v^`) by eq. 20 towards the drift `V(q^ - c)`
//!    (`steer::drift`), with `c` where it believes the convergence point is (its last command,
//!    less the part of the arm's move still to come), less the integral's velocity (what the
//!    model gets wrong);
//! 2. at each microscope observation (taken `latency` ago) replaces `q^` by the observation
//!    carried to now by the model, `x_obs + q^(now) - q^(exposure)`;
//! 3. advances the reference `r` along the path (`steer::track::Reference`);
//! 4. asks for the velocity `w = v_ref + kp e + ki integral(e)`, `e = r - q^`, the correction
//!    clamped to `max_correction` (the integral frozen while it is: anti-windup; what the first
//!    approach to the start wound up is dropped once the robot is near);
//! 5. puts the point where the model's robot at `q^` drifts at `w` plus the lead its inertia
//!    needs (`tau dv_ref/dt`, `tau = m / gamma`): `c = q^ - d`, `V(d) = w + tau dv_ref/dt`.
//!
//! With the model exact and no noise, `q^` is the robot and its velocity is `w`: the error obeys
//! `de/dt = -kp e - ki integral(e)` and vanishes; the feedforward `d` alone removes the lag
//! (the robot's needed displacement behind the point). The controller needs no robot state
//! between exposures, so the GPU engine's segments (`segment.rs`) plan it like any closed loop.

use std::collections::VecDeque;

use glam::{DAffine3, DMat2, DVec2, DVec3};

use super::{Driver, World};
use crate::steer::drift::PEAK_REACH;
use crate::steer::frames::effector_translation;
use crate::steer::track::{governor, Reference, TrackPlan, GOVERNOR_STOP};

/// How long every observation must see the robot within the tolerance of the start before
/// the reference leaves, s: a robot passing through the start at the first approach's speed
/// (millimetres a second) crosses 20 um in a few milliseconds.
const START_HOLD: f64 = 0.3;

/// The arm's first move counts as over once its target is this close, m: after it the
/// feedback's corrections move the arm by tens of micrometres each frame, which is no move.
const ARM_ARRIVED: f64 = 100e-6;

/// A world's tracking controller.
#[derive(Debug, Clone)]
pub(super) struct Tracker<'a> {
    plan: &'a TrackPlan,
    reference: Reference,
    /// The model's robot now (u, v), micro-workspace frame; `None` before the first
    /// observation.
    q_hat: Option<DVec2>,
    /// The model robot's velocity (u, v), m/s.
    v_hat: DVec2,
    /// The reference's speed at the last step, m/s (its change is the acceleration the drift
    /// must lead by the robot's relaxation time; the turn at a corner, at the corner's low
    /// speed, is left to the feedback).
    v_ref: f64,
    /// `q^` at the recent steps, to carry an observation over the latency.
    history: VecDeque<(u64, DVec2)>,
    integral: DVec2,
    /// The feedforward offset (robot - point) of the last step, the next Newton guess.
    d: DVec2,
    jac: Option<DMat2>,
    /// The point's last command (u, v).
    command: DVec2,
    /// Where the controller believes the point was during the last step (u, v).
    believed: DVec2,
    /// The reference has left the first goal.
    moving: bool,
    /// The model robot has come within [`GOVERNOR_STOP`] of the reference once.
    approached: bool,
    /// Since when every observation has seen the robot within the tolerance of the start, s.
    within_since: Option<f64>,
    /// The arm's first move is over ([`ARM_ARRIVED`]).
    arm_arrived: bool,
    /// Eq. 13 from the camera's last frame: `eff_T_m`, with the effector's position and the
    /// arm's error then.
    eff_t_m: Option<(DAffine3, DVec3, DVec3)>,
}

impl<'a> Tracker<'a> {
    /// At the start of a run: the point commanded on `first` (the first goal).
    pub(super) fn new(plan: &'a TrackPlan, first: DVec3) -> Self {
        Self {
            plan,
            reference: plan.reference.clone(),
            q_hat: None,
            v_hat: DVec2::ZERO,
            v_ref: 0.0,
            history: VecDeque::new(),
            integral: DVec2::ZERO,
            d: DVec2::ZERO,
            jac: None,
            command: first.truncate(),
            believed: first.truncate(),
            moving: false,
            approached: false,
            within_since: None,
            arm_arrived: false,
            eff_t_m: None,
        }
    }
}

impl World<'_> {
    /// The tracking law's reference point now (micro-workspace frame), if the law is on.
    pub(super) fn track_reference(&self) -> Option<DVec3> {
        let r = self.track.as_ref()?.reference.position();
        Some(DVec3::new(r.x, r.y, 0.0))
    }

    /// The tracking law's reference point now (micro-workspace frame): the world's own, or
    /// the planner's under an open-loop tracking plan.
    pub(super) fn reference_now(&self) -> Option<DVec3> {
        match self.run.driver {
            Some(Driver::Planned(_, _, _, r)) => Some(r.at(self.time())),
            _ => self.track_reference(),
        }
    }

    /// The tracking law's sensors, controller and goal events at the start of a step; false
    /// when the run ends.
    pub(super) fn control_track(&mut self, t: f64) -> bool {
        let spec = self.s.spec;
        if self.run.end_at.is_some_and(|e| t >= e) {
            return false;
        }
        self.track_propagate();
        if self.sense() {
            if let Some(tr) = self.track.as_mut() {
                tr.eff_t_m = None;
                tr.jac = None;
            }
        }
        let fresh = self.track_observe();
        let new_goal = self.track_goals(t, fresh);
        if self.goal == spec.goals.len() && self.run.end_at.is_none() {
            self.run.end_at = Some(t + spec.hold);
        }
        self.track_command(new_goal);
        true
    }

    /// Step 1: the model's robot over the step just taken.
    fn track_propagate(&mut self) {
        let step = self.step;
        let latency_steps = (self.s.spec.microscope.latency / self.s.ctx.dt).ceil() as u64;
        let Some(tr) = self.track.as_mut() else {
            return;
        };
        let Some(q) = tr.q_hat else {
            return;
        };
        // The integral's velocity is what the model gets wrong (the robot moves at the model's
        // drift less it): carried into the model robot, so that a wrong model does not bias
        // the prediction over the latency.
        let (q, v) = tr.plan.model.advance(q, tr.v_hat, tr.believed);
        let q = q - tr.integral * (tr.plan.params.ki * self.s.ctx.dt);
        tr.q_hat = Some(q);
        tr.v_hat = v;
        tr.history.push_back((step, q));
        while tr
            .history
            .front()
            .is_some_and(|h| h.0 + latency_steps + 2 < step)
        {
            tr.history.pop_front();
        }
    }

    /// Step 2: the observations that arrive now; whether one did.
    fn track_observe(&mut self) -> bool {
        let t = self.time();
        let dt = self.s.ctx.dt;
        let latency = self.s.spec.microscope.latency;
        let mut fresh = false;
        while self.pending.front().is_some_and(|o| o.0 <= t) {
            let o = self.pending.pop_front().expect("checked");
            self.observed = Some((o.1, o.2));
            fresh = true;
            let exposed = ((o.0 - latency) / dt).round() as u64;
            let Some(tr) = self.track.as_mut() else {
                continue;
            };
            let seen = o.1.truncate();
            let now = match tr.q_hat {
                Some(q) => {
                    let then = tr.history.iter().find(|h| h.0 == exposed).map(|h| h.1);
                    seen + then.map_or(DVec2::ZERO, |p| q - p)
                }
                None => seen,
            };
            let shift = now - tr.q_hat.unwrap_or(now);
            for h in tr.history.iter_mut() {
                h.1 += shift;
            }
            tr.q_hat = Some(now);
        }
        fresh
    }

    /// Step 3: the reference and the goal events (the reference passing a goal; the first
    /// and the last goal reached when the robot is seen within the tolerance of it). Returns
    /// whether a goal was left (the arm draws its repeatability error for the new move).
    fn track_goals(&mut self, t: f64, fresh: bool) -> bool {
        let spec = self.s.spec;
        let n = spec.goals.len();
        let tol = self.run.tol;
        // In the plane: a calibration error puts the observation off the plane (w), which a
        // robot held in the plane cannot follow.
        let seen = |w: &Self, k: usize| {
            fresh
                && w.observed
                    .is_some_and(|o| (o.0 - spec.goals[k]).truncate().length() < tol)
        };
        let timed_out = t - self.goal_since > spec.goal_timeout;
        let before = self.goal;
        let Some(moving) = self.track.as_ref().map(|tr| tr.moving) else {
            return false;
        };
        if !moving {
            // The reference leaves once every observation for START_HOLD has seen the robot on
            // the start (at rest there, not passing through) and the arm's first move (across
            // the workspace, to put the point on the start) is over.
            let remaining = (self.eff.target - self.eff.pos).length();
            let arm_there = self.track.as_mut().is_some_and(|tr| {
                tr.arm_arrived |= remaining < ARM_ARRIVED;
                tr.arm_arrived
            });
            let within = seen(self, 0);
            let held = fresh
                && self.track.as_mut().is_some_and(|tr| {
                    if within {
                        t - *tr.within_since.get_or_insert(t) >= START_HOLD
                    } else {
                        tr.within_since = None;
                        false
                    }
                });
            let at_start = held && arm_there;
            if at_start || timed_out {
                // The integral is kept: it holds what the model gets wrong (a mounting error, a
                // wrong viscosity), which the reference's motion does not change.
                if let Some(tr) = self.track.as_mut().filter(|_| n > 1) {
                    tr.moving = true;
                }
                self.advance_goal(at_start);
            }
            return self.goal != before;
        }
        let dt = self.s.ctx.dt;
        let Some((arc, done)) = self.track.as_mut().map(|tr| {
            // The governor belongs to the model-based law; the point on the reference
            // (no feedforward) is the naive rule it is compared with, at the set speed.
            let e = tr
                .q_hat
                .filter(|_| tr.plan.params.feedforward)
                .map_or(0.0, |q| (tr.reference.position() - q).length());
            tr.reference.advance(dt, governor(e));
            (tr.reference.arc(), tr.reference.done())
        }) else {
            return false;
        };
        while self.goal + 1 < n {
            let k = self.goal;
            let at = self
                .track
                .as_ref()
                .map_or(f64::INFINITY, |tr| tr.reference.arc_of(k));
            if arc < at {
                break;
            }
            self.advance_goal(true);
        }
        if self.goal + 1 == n && done {
            if seen(self, n - 1) {
                self.advance_goal(true);
            } else if timed_out {
                self.advance_goal(false);
            }
        }
        self.goal != before
    }

    /// Steps 4 and 5: the point's new place, and the arm's target that puts it there.
    fn track_command(&mut self, new_goal: bool) {
        let dt = self.s.ctx.dt;
        let Some(tr) = self.track.as_mut() else {
            return;
        };
        let r = tr.reference.position();
        let p = tr.plan.params;
        let cp = match tr.q_hat {
            None => tr.command,
            Some(_) if !p.feedforward => r,
            Some(q) => {
                let e = r - q;
                let fb = e * p.kp + tr.integral * p.ki;
                // Before the reference leaves, the robot is brought onto the start as fast as
                // the force allows with headroom.
                let most = if tr.moving {
                    tr.plan.max_correction
                } else {
                    tr.plan.max_correction.max(tr.plan.start_speed)
                };
                let fb = if fb.length() > most {
                    fb * (most / fb.length())
                } else {
                    // Anti-windup: the integral grows only while the correction is not clamped;
                    // what the first approach to the start wound up (hundreds of um for a
                    // second) is dropped once the robot first comes within the governor's
                    // reach, else it would overshoot. A robot the model's bias holds farther
                    // keeps it (it is what pulls the robot in).
                    if !tr.approached && e.length() < GOVERNOR_STOP {
                        tr.approached = true;
                        tr.integral = DVec2::ZERO;
                    }
                    tr.integral += e * dt;
                    fb
                };
                let speed = tr.reference.speed();
                let along = tr.reference.direction();
                let lead = along * ((speed - tr.v_ref) * tr.plan.model.tau() / dt);
                tr.v_ref = speed;
                let w = tr.reference.velocity() + lead + fb;
                tr.d = tr.plan.model.offset_for(w, tr.d, &mut tr.jac, PEAK_REACH);
                q - tr.d
            }
        };
        self.command_point(cp, new_goal);
    }

    /// Eq. 12-16 for the tracking law: the arm's target that puts the point on `cp` (u, v),
    /// from the camera's last frame (measured once a frame, not every step); `new_goal` draws
    /// the arm's repeatability error for the move. Records where the point is believed to
    /// be during this step.
    fn command_point(&mut self, cp: DVec2, new_goal: bool) {
        let spec = self.s.spec;
        let cached = self.track.as_ref().and_then(|tr| tr.eff_t_m);
        let (eff_t_m, eff_at, err_at) = match cached {
            Some(c) => c,
            None => {
                let target = self.measured(self.truth.cam_t_target(&self.rob_t_eff()));
                let c = (
                    spec.estimate.eff_t_m(&target, &self.markers),
                    self.eff.pos,
                    self.arm_error,
                );
                if let Some(tr) = self.track.as_mut() {
                    tr.eff_t_m = Some(c);
                }
                c
            }
        };
        let rob_t_eff_at = DAffine3::from_translation(eff_at) * self.truth.rob_t_eff;
        let goal = DVec3::new(cp.x, cp.y, 0.0);
        let delta = effector_translation(&rob_t_eff_at, &eff_t_m, goal, self.eff_x_cp);
        if new_goal && spec.motion.repeatability > 0.0 {
            self.arm_error =
                DVec3::from_array(self.normal3(super::STREAM_ARM)) * spec.motion.repeatability;
        }
        self.eff.target = eff_at + delta + (self.arm_error - err_at);
        // The base-frame displacement still to come, in the micro-workspace frame.
        let to_m = (rob_t_eff_at.matrix3 * eff_t_m.matrix3).transpose();
        let left = (to_m * (self.eff.target - self.eff.pos)).truncate();
        if let Some(tr) = self.track.as_mut() {
            tr.command = cp;
            tr.believed = cp - left;
        }
    }
}

//! A world's steps planned ahead of its robot (docs/gpu.md, "Steering between exposures").
//!
//! Between two microscope exposures the controller needs nothing from the robot: the arm moves
//! to its last command, the workspace moves as its disturbance says, and observations already
//! taken arrive after their latency. So the host plans every step up to the next exposure
//! (where each step's field acts, [`World::field_shift`]), an engine steps the robot through
//! all of them at once, and the records that need the robot at a step (the path error, the
//! recorded frames, a goal's error) wait for its states and are filled in, in step order.
//! The result is the per-step loop's ([`World::run`]) to the bit, given the same robot states.

use glam::DVec3;

use super::{Driver, World, WorldError};
use crate::physics::FieldSample;
use crate::steer::spec::Disturbance;
use crate::swarm::step::RobotState;

/// A record made while the robot's state was not at hand: its step and what it fills.
pub(super) struct Deferred {
    step: u64,
    fill: Fill,
}

/// What a deferred record fills in once the robot at its step is known.
pub(super) enum Fill {
    /// The robot's position in recorded frame `i`.
    Frame(usize),
    /// The step's path error (counted in the statistics in step order).
    Path,
    /// The error of goal event `i`.
    Goal(usize),
}

/// What a world's controller planned for one segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentPlan {
    /// The step at the segment's start.
    pub first: u64,
    /// Steps the robot moves (fewer than the segment's when the world ends within it).
    pub steps: u64,
    /// The perturbation magnets' field at the robot's first field point (actuator frame), when
    /// one is on: the segment is then one step, since that field depends on the robot.
    pub extra: Option<FieldSample>,
}

impl World<'_> {
    /// Defers a record of this step while a segment is planned; false otherwise (the caller
    /// then makes it at once).
    pub(super) fn defer(&mut self, fill: Fill) -> bool {
        match &mut self.run.deferred {
            Some(d) => {
                d.push(Deferred {
                    step: self.step,
                    fill,
                });
                true
            }
            None => false,
        }
    }

    /// The most steps from now, at most `limit` (at least 1), that the controller can plan
    /// without the robot: up to the next microscope exposure in closed loop; one while a
    /// perturbation magnet is on (its field depends on where the robot is) or under the
    /// planner's own rule (it watches the robot every step); otherwise up to the next time a
    /// perturbation magnet comes on. An ended world does not bound the others: `limit`.
    pub fn segment_bound(&self, limit: u64) -> u64 {
        let mut k = limit.max(1);
        if self.run.ended {
            return k;
        }
        match self.run.driver {
            Some(Driver::Observed) => {
                let every = self.run.mic_every;
                k = k.min(every - self.step % every);
            }
            Some(Driver::Exact { .. }) | None => return 1,
            Some(Driver::Schedule(..) | Driver::Timed(..) | Driver::Planned(..)) => {}
        }
        let t = self.time();
        for d in &self.s.spec.disturbances {
            if let Disturbance::Magnet { on, off, .. } = d {
                if t >= *on && t < *off {
                    return 1;
                }
                if t < *on {
                    k = k.min(self.steps_before(*on).max(1));
                }
            }
        }
        k
    }

    /// Steps from now whose time (the world's clock, step x dt) is before `t_event`.
    fn steps_before(&self, t_event: f64) -> u64 {
        let dt = self.s.ctx.dt;
        let at = |k: u64| (self.step + k) as f64 * dt;
        let mut k = ((t_event / dt).ceil().max(0.0) as u64).saturating_sub(self.step);
        while k > 0 && at(k - 1) >= t_event {
            k -= 1;
        }
        while at(k) < t_event {
            k += 1;
        }
        k
    }

    /// Plans the next `shifts.len()` steps (at most [`Self::segment_bound`]): the sensors, the
    /// controller and the arm of each, without the robot beyond the first; `shifts[k]` gets
    /// the actuator-frame shift of step `k`'s field point from the robot's plane point (the
    /// world's current shift for the steps after it ends). The robot must then be stepped
    /// through the plan's steps and handed back with [`Self::finish_segment`].
    pub fn plan_segment(&mut self, shifts: &mut [DVec3]) -> Result<SegmentPlan, WorldError> {
        let mut plan = SegmentPlan {
            first: self.step,
            steps: 0,
            extra: None,
        };
        self.run.deferred = Some(Vec::new());
        for shift in shifts.iter_mut() {
            if !self.before_step()? {
                break;
            }
            if plan.steps == 0 {
                plan.extra = self.disturbance_field(self.field_point());
            }
            *shift = self.field_shift();
            self.after_step();
            plan.steps += 1;
        }
        let rest = self.field_shift();
        for shift in &mut shifts[plan.steps as usize..] {
            *shift = rest;
        }
        Ok(plan)
    }

    /// Ends a segment planned by [`Self::plan_segment`]: `after(k)` is the robot's state after
    /// the segment's step `k` (for `k < plan.steps`). Fills in the records that waited for the
    /// robot, in step order, and leaves the robot where the plan's last step put it.
    pub fn finish_segment(&mut self, plan: &SegmentPlan, after: impl Fn(usize) -> RobotState) {
        let deferred = self.run.deferred.take().unwrap_or_default();
        let start = self.state.q;
        let q_at = |step: u64| match step - plan.first {
            0 => start,
            k => after(k as usize - 1).q,
        };
        for d in deferred {
            let q = q_at(d.step);
            match d.fill {
                Fill::Frame(i) => {
                    let t = self.run.rec.frames[i].t;
                    let robot = self.m_to_rob(t, q);
                    let f = &mut self.run.rec.frames[i];
                    f.robot = robot;
                    f.robot_m = q;
                }
                Fill::Path => self.count_path_error(q),
                Fill::Goal(i) => {
                    let g = &mut self.run.rec.goals[i];
                    g.error = (q - self.s.spec.goals[g.goal]).length();
                }
            }
        }
        if plan.steps > 0 {
            self.state = after(plan.steps as usize - 1);
        }
    }
}

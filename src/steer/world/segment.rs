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
    /// without the robot: up to the next microscope exposure in closed loop; one under the
    /// planner's own rule (it watches the robot every step). Perturbation magnets do not bound
    /// it: their offsets per step need nothing of the robot (world/disturbance.rs). An ended
    /// world does not bound the others: `limit`.
    pub fn segment_bound(&self, limit: u64) -> u64 {
        let k = limit.max(1);
        if self.run.ended {
            return k;
        }
        match self.run.driver {
            Some(Driver::Observed) => {
                let every = self.run.mic_every;
                k.min(every - self.step % every)
            }
            Some(Driver::Exact { .. }) | None => 1,
            Some(Driver::Schedule(..) | Driver::Timed(..) | Driver::Planned(..)) => k,
        }
    }

    /// Plans the next `shifts.len()` steps (at most [`Self::segment_bound`]): the sensors, the
    /// controller and the arm of each, without the robot beyond the first; `shifts[k]` gets
    /// the actuator-frame shift of step `k`'s field point from the robot's plane point (the
    /// world's current shift for the steps after it ends), and `offsets[k n .. (k + 1) n]`
    /// the perturbation magnets' offsets of step `k` ([`Self::disturbance_offsets`], `n` =
    /// [`Self::disturbance_count`]; `None` after the world ends). The robot must then be
    /// stepped through the plan's steps and handed back with [`Self::finish_segment`].
    pub fn plan_segment(
        &mut self,
        shifts: &mut [DVec3],
        offsets: &mut [Option<DVec3>],
    ) -> Result<SegmentPlan, WorldError> {
        let n = self.disturbance_count();
        assert_eq!(
            offsets.len(),
            shifts.len() * n,
            "one perturbation offset per magnet and step"
        );
        let mut plan = SegmentPlan {
            first: self.step,
            steps: 0,
        };
        self.run.deferred = Some(Vec::new());
        for (k, shift) in shifts.iter_mut().enumerate() {
            if !self.before_step()? {
                break;
            }
            *shift = self.field_shift();
            self.disturbance_offsets(&mut offsets[k * n..(k + 1) * n]);
            self.after_step();
            plan.steps += 1;
        }
        let rest = self.field_shift();
        for shift in &mut shifts[plan.steps as usize..] {
            *shift = rest;
        }
        offsets[plan.steps as usize * n..].fill(None);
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

//! What drives a world at the start of each step: a replay's schedule, an open-loop plan
//! (timed goals, or a tracking plan's effector trajectory), the planner's own rule, or the
//! closed loop on the microscopes (the paper's and the lead law here, the tracking law in
//! `tracker.rs`). docs/steering.md, "Controllers".

use super::{Driver, World, WorldError};
use crate::steer::spec::{Control, Law};

impl World<'_> {
    /// The sensors and the controller now; false when the run ends.
    pub(super) fn control(&mut self) -> Result<bool, WorldError> {
        let spec = self.s.spec;
        let t = self.time();
        let driver = self.run.driver.expect("World::start comes first");
        if t >= spec.max_time && !matches!(driver, Driver::Exact { .. }) {
            self.run.rec.stopped_at_max_time = true;
            return Ok(false);
        }
        let n_goals = spec.goals.len();
        match driver {
            Driver::Schedule(s, duration) => {
                if t >= duration {
                    return Ok(false);
                }
                self.eff.pos = s.at(t);
            }
            Driver::Planned(s, times, end, _) => {
                if t >= end {
                    return Ok(false);
                }
                if self.goal + 1 < n_goals && t >= times[self.goal + 1] {
                    self.advance_goal(true);
                }
                // The arm lands each goal's stretch off by its repeatability error.
                self.eff.pos = s.at(t) + self.arm_error;
            }
            Driver::Timed(times, end) => {
                if t >= end {
                    return Ok(false);
                }
                if self.goal + 1 < n_goals && t >= times[self.goal + 1] {
                    self.advance_goal(true);
                } else if self.step % self.run.cam_every == 0 && spec.compensate {
                    self.command(spec.goals[self.goal], false);
                }
            }
            Driver::Exact { arrive, margin } => return self.control_exact(t, arrive, margin),
            Driver::Observed if self.track.is_some() => return Ok(self.control_track(t)),
            Driver::Observed => return Ok(self.control_observed(t)),
        }
        Ok(true)
    }

    /// The closed loop's sensors at the start of a step: a microscope exposure on its frames,
    /// the markers re-measured on the camera's (with compensation, eq. 16). Returns whether
    /// this is a camera frame.
    pub(super) fn sense(&mut self) -> bool {
        if self.step % self.run.mic_every == 0 {
            self.expose();
        }
        let camera = self.step % self.run.cam_every == 0;
        if camera && self.s.spec.compensate {
            self.markers = self.measure_markers();
        }
        camera
    }

    /// The planner's own rule: the next goal once the noise-free robot is within `arrive`,
    /// held a further `margin` of the time taken; an error past the goal timeout.
    fn control_exact(&mut self, t: f64, arrive: f64, margin: f64) -> Result<bool, WorldError> {
        let spec = self.s.spec;
        let g = spec.goals[self.goal];
        if let Some(h) = self.run.hold_until {
            if t >= h {
                self.run.hold_until = None;
                self.advance_goal(true);
                if self.goal == spec.goals.len() {
                    return Ok(false);
                }
            }
        } else if (self.state.q - g).length() < arrive {
            self.run.hold_until = Some(t + (t - self.goal_since) * margin);
        } else if t - self.goal_since > spec.goal_timeout {
            return Err(WorldError::Unreachable {
                goal: self.goal,
                u: g.x,
                v: g.y,
                timeout: spec.goal_timeout,
                left: (self.state.q - g).length(),
            });
        }
        Ok(true)
    }

    /// The closed loop of Fig. 18 under the paper's or the lead law: each fresh observation
    /// leaves the goal once the robot is seen within the tolerance, else puts the point on
    /// the goal (plus the lead law's correction).
    fn control_observed(&mut self, t: f64) -> bool {
        let spec = self.s.spec;
        let n_goals = spec.goals.len();
        if self.run.end_at.is_some_and(|e| t >= e) {
            return false;
        }
        self.sense();
        let mut fresh = false;
        while self.pending.front().is_some_and(|o| o.0 <= t) {
            let o = self.pending.pop_front().expect("checked");
            self.observed = Some((o.1, o.2));
            fresh = true;
        }
        if !fresh || self.goal >= n_goals {
            return true;
        }
        let g = spec.goals[self.goal];
        let obs = self.observed.expect("fresh").0;
        if (obs - g).length() < self.run.tol {
            self.advance_goal(true);
        } else if t - self.goal_since > spec.goal_timeout {
            self.advance_goal(false);
        } else if let Control::ClosedLoop {
            law:
                Law::Lead {
                    kp,
                    ki,
                    max_correction,
                },
            ..
        } = spec.control
        {
            let e = g - obs;
            self.integral += e / spec.microscope.rate;
            let c = (e * kp + self.integral * ki).clamp_length_max(max_correction);
            self.command(g + c, false);
        } else {
            self.command(g, false);
        }
        if self.goal == n_goals {
            self.run.end_at = Some(t + spec.hold);
        }
        true
    }
}

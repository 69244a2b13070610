//! How the robot arm moves the end effector: straight-line translations (the paper's
//! strategy, Fig. 8) under a speed and an acceleration limit, so that a point-to-point move
//! has the trapezoidal speed profile of an industrial arm, and a new target may replace the
//! old one mid-move (closed-loop controllers do). Optionally every commanded target lands
//! off by a repeatability error. docs/steering.md.

use glam::DVec3;

/// The arm's limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionLimits {
    /// Largest speed of the effector, m/s.
    pub speed: f64,
    /// Largest acceleration (and deceleration), m/s^2.
    pub accel: f64,
    /// Standard deviation of the position reached, per axis, m (0: exact).
    pub repeatability: f64,
}

impl Default for MotionLimits {
    /// A slow, precise arm: 5 mm/s, 50 mm/s^2, exact (docs/steering.md).
    fn default() -> Self {
        Self {
            speed: 5e-3,
            accel: 5e-2,
            repeatability: 0.0,
        }
    }
}

/// The time of a straight move of `length` from rest to rest under `limits`: a trapezoid
/// (accelerate, cruise, brake), or a triangle when the move is too short to reach full speed.
pub fn move_time(length: f64, limits: &MotionLimits) -> f64 {
    let (v, a) = (limits.speed, limits.accel);
    if length <= v * v / a {
        2.0 * (length / a).sqrt()
    } else {
        length / v + v / a
    }
}

/// The effector's translation from its starting pose (base frame) and its velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Effector {
    /// Displacement from the starting pose, m.
    pub pos: DVec3,
    /// Velocity, m/s.
    pub vel: DVec3,
    /// Where it is going (displacement), m.
    pub target: DVec3,
}

impl Effector {
    /// Advances by `dt` towards the target: the velocity turns towards the braking speed along
    /// the line to the target by at most `accel dt`, and the position moves by the new
    /// velocity times `dt`. The braking speed is the discrete one, `accel dt n` with
    /// `n (n + 1) / 2 = d / (accel dt^2)` (the fastest speed from which steps of `accel dt`
    /// less each stop within the distance left `d`), capped at `speed`: so a move from rest
    /// to rest has the trapezoidal profile step for step. Within one step of the target at a
    /// speed the brake can stop in one step, it arrives and stops.
    pub fn step(&mut self, limits: &MotionLimits, dt: f64) {
        let d = self.target - self.pos;
        let dist = d.length();
        let stop = limits.accel * dt;
        if dist <= stop * dt && self.vel.length() <= stop {
            self.pos = self.target;
            self.vel = DVec3::ZERO;
            return;
        }
        let dir = if dist > 0.0 { d / dist } else { DVec3::ZERO };
        let n = 0.5 * ((1.0 + 8.0 * dist / (stop * dt)).sqrt() - 1.0);
        let v_des = dir * limits.speed.min(stop * n);
        let dv = v_des - self.vel;
        let dv = if dv.length() > stop {
            dv * (stop / dv.length())
        } else {
            dv
        };
        self.vel += dv;
        self.pos += self.vel * dt;
    }

    /// Whether the effector is at rest on its target.
    pub fn arrived(&self) -> bool {
        self.pos == self.target && self.vel == DVec3::ZERO
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_to_rest(e: &mut Effector, lim: &MotionLimits, dt: f64) -> (f64, f64, f64) {
        let (mut t, mut vmax, mut amax) = (0.0, 0.0f64, 0.0f64);
        while !e.arrived() {
            let v0 = e.vel;
            e.step(lim, dt);
            t += dt;
            vmax = vmax.max(e.vel.length());
            if !e.arrived() {
                amax = amax.max((e.vel - v0).length() / dt);
            }
            assert!(t < 100.0, "never arrived");
        }
        (t, vmax, amax)
    }

    /// A long and a short move against the closed-form trapezoid and triangle: the limits
    /// hold at every step and the move takes the closed-form time within two steps.
    #[test]
    fn moves_follow_the_trapezoid_and_respect_the_limits() {
        let lim = MotionLimits::default();
        let dt = 1e-3;
        for target in [DVec3::new(0.02, -0.01, 0.005), DVec3::new(2e-4, 0.0, 0.0)] {
            let mut e = Effector {
                target,
                ..Default::default()
            };
            let (t, vmax, amax) = run_to_rest(&mut e, &lim, dt);
            let expect = move_time(target.length(), &lim);
            assert!((t - expect).abs() <= 2.0 * dt, "{t} s vs {expect} s");
            assert!(vmax <= lim.speed * (1.0 + 1e-12), "{vmax}");
            assert!(amax <= lim.accel * (1.0 + 1e-9), "{amax}");
            assert_eq!(e.pos, target);
        }
    }

    /// A target changed mid-move: the effector turns within its acceleration limit and ends
    /// on the new target.
    #[test]
    fn a_new_target_mid_move_is_reached_within_the_limits() {
        let lim = MotionLimits::default();
        let mut e = Effector {
            target: DVec3::new(0.01, 0.0, 0.0),
            ..Default::default()
        };
        for _ in 0..500 {
            e.step(&lim, 1e-3);
        }
        assert!(e.vel.length() > 0.9 * lim.speed);
        e.target = DVec3::new(0.0, 0.01, 0.0);
        let (_, vmax, amax) = run_to_rest(&mut e, &lim, 1e-3);
        assert!(vmax <= lim.speed * (1.0 + 1e-12));
        assert!(amax <= lim.accel * (1.0 + 1e-9));
        assert_eq!(e.pos, DVec3::new(0.0, 0.01, 0.0));
    }
}

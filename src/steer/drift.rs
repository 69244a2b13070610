//! The steering controller's model of how the robot moves near the convergence point: the
//! drift velocity of eq. 20 (the force of the actuator's field, balanced by the drag
//! `6 pi eta r v`) as a function of the robot's in-plane offset from the point, and its
//! inverse, the offset at which the robot moves at a wanted velocity. The tracking law
//! (`steer::track`, docs/steering.md "The tracking law") puts the point there.
//!
//! The map is the actuator's own field, evaluated in f64 (not its curvature at the point:
//! at the offsets a moving robot needs, some tenths of a millimetre, the force is no longer
//! linear in the offset). The actuator only translates during a run, so the map is fixed in
//! the micro-workspace's plane: offset `d` (u, v) from the point is the actuator-frame point
//! `x_cp + u d.x + v d.y`.

use glam::{DMat2, DVec2, DVec3};

use crate::physics::Actuator;
use crate::swarm::model::Dynamics;
use crate::swarm::step::{drag_step, terminal_velocity, PopConstants, StepContext};

/// Step of the finite differences of the map's Jacobian, m: the map varies on the scale of
/// millimetres, so 1 um gives the derivative to about 1e-6 of itself.
const JACOBIAN_STEP: f64 = 1e-6;

/// The farthest offset the controller puts between the robot and the point, m: the model's
/// domain (the paper's actuator pulls harder out to at least 8 mm along both axes; a real
/// workspace ends sooner).
pub const PEAK_REACH: f64 = 8e-3;

/// How well the map is known, relative to the drift: the force near the convergence point is
/// the small difference of the four magnets' large gradients, so the f64 closed form's
/// rounding leaves about 5e-5 of it at millimetre offsets (measured: Newton's residual
/// stalls there). An inverse within this share of the wanted velocity counts as met.
pub const MAP_NOISE: f64 = 1e-4;

/// The robot as the controller believes it, near the actuator's convergence point.
#[derive(Debug, Clone)]
pub struct DriftModel {
    actuator: Actuator,
    ctx: StepContext,
    pc: PopConstants,
    /// The convergence point in the workspace's plane coordinates (w = 0 up to rounding).
    cp_plane: DVec3,
    /// The robot's velocity relaxation time `m / gamma`, s (0: overdamped dynamics).
    tau: f64,
}

/// The largest speed the force allows along a direction, and the offset (robot - point) that
/// gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// m/s.
    pub speed: f64,
    /// Length of the offset, m.
    pub offset: f64,
}

impl DriftModel {
    /// The model of a robot `pc` in the workspace of `ctx`, pulled by `actuator` whose
    /// convergence point is `act_x_cp` (actuator frame).
    pub fn new(actuator: &Actuator, ctx: &StepContext, pc: &PopConstants, act_x_cp: DVec3) -> Self {
        let mut ctx = ctx.clone();
        ctx.brownian = false;
        let tau = match ctx.dynamics {
            Dynamics::Inertial if pc.decay < 1.0 => pc.relax / (1.0 - pc.decay),
            _ => 0.0,
        };
        Self {
            actuator: actuator.clone(),
            cp_plane: ctx.workspace.to_plane(act_x_cp),
            ctx,
            pc: *pc,
            tau,
        }
    }

    /// The robot's velocity relaxation time, s (0 when overdamped): the drift must lead the
    /// wanted velocity by `tau` times its rate of change.
    pub fn tau(&self) -> f64 {
        self.tau
    }

    /// One time step (the model's `dt`) of the robot at `q` with velocity `v` (u, v), the
    /// point at `c`: eq. 20 with the force held over the step, as `swarm::step` integrates it
    /// (exactly for the drag). Returns the new position and velocity.
    pub fn advance(&self, q: DVec2, v: DVec2, c: DVec2) -> (DVec2, DVec2) {
        let vt = self.velocity(q - c).extend(0.0);
        let (q, v) = drag_step(&self.ctx, &self.pc, q.extend(0.0), v.extend(0.0), vt);
        (q.truncate(), v.truncate())
    }

    /// The drift velocity (u, v), m/s, of a robot at offset `d` (u, v), m, from the point.
    pub fn velocity(&self, d: DVec2) -> DVec2 {
        let q = DVec3::new(self.cp_plane.x + d.x, self.cp_plane.y + d.y, 0.0);
        let field = self.actuator.field(self.ctx.workspace.from_plane(q));
        let v = terminal_velocity(&self.ctx, &self.pc, &field, q);
        DVec2::new(v.x, v.y)
    }

    /// The Jacobian of [`Self::velocity`] at `d`, 1/s (central differences).
    pub fn jacobian(&self, d: DVec2) -> DMat2 {
        let h = JACOBIAN_STEP;
        let du = (self.velocity(d + DVec2::X * h) - self.velocity(d - DVec2::X * h)) / (2.0 * h);
        let dv = (self.velocity(d + DVec2::Y * h) - self.velocity(d - DVec2::Y * h)) / (2.0 * h);
        DMat2::from_cols(du, dv)
    }

    /// The offset at which the robot drifts at `w` (u, v), m/s: Newton's method from `guess`
    /// with the Jacobian `jac` (kept between calls, the chord method, and refreshed here when
    /// `None` or when its step fails to shrink the residual), each step at most a quarter of
    /// `reach` and halved until the residual shrinks (a line search: far from the point the
    /// map is far from linear); the offset stays within `reach` (the model's domain,
    /// [`PEAK_REACH`] for the controller). Stops below `1e-6 |w|` (plus 1e-12 m/s) or after 60 steps, with the
    /// best offset found.
    pub fn offset_for(&self, w: DVec2, guess: DVec2, jac: &mut Option<DMat2>, reach: f64) -> DVec2 {
        let tol = 1e-6 * w.length() + 1e-12;
        let max_step = 0.25 * reach;
        let mut d = guess.clamp_length_max(reach);
        let mut r = w - self.velocity(d);
        let mut fresh = jac.is_none();
        for _ in 0..60 {
            if r.length() <= tol {
                break;
            }
            let j = *jac.get_or_insert_with(|| self.jacobian(d));
            if j.determinant().abs() < 1e-30 {
                break;
            }
            let mut step = (j.inverse() * r).clamp_length_max(max_step);
            let mut better = None;
            for _ in 0..12 {
                let next = (d + step).clamp_length_max(reach);
                let r_next = w - self.velocity(next);
                if r_next.length() < r.length() {
                    better = Some((next, r_next));
                    break;
                }
                step *= 0.5;
            }
            match better {
                Some((next, r_next)) => {
                    d = next;
                    r = r_next;
                    fresh = false;
                }
                None if !fresh => {
                    *jac = Some(self.jacobian(d));
                    fresh = true;
                }
                None => break,
            }
        }
        d
    }

    /// The largest drift speed along `dir` (a unit vector, u, v) that an offset within
    /// [`PEAK_REACH`] gives, on the branch of solutions that starts at the point: the wanted
    /// speed doubled from 10 um/s while [`Self::offset_for`] meets it (warm-started from the
    /// last solution), then bisected twelve times. The map is anisotropic (the paper's
    /// actuator pulls about five times harder along its stiff axis) and skewed (a robot behind
    /// the point along one axis is also pulled across it), so the speed along a direction is
    /// not the peak of the pull along the ray. A wanted speed above it cannot be held.
    pub fn peak_along(&self, dir: DVec2) -> Peak {
        let solve = |speed: f64, guess: DVec2| {
            let w = dir * speed;
            let d = self.offset_for(w, guess, &mut None, PEAK_REACH);
            let met = (self.velocity(d) - w).length() <= MAP_NOISE * speed;
            (met && d.length() < PEAK_REACH * (1.0 - 1e-9)).then_some(d)
        };
        let (mut lo, mut at) = (0.0, DVec2::ZERO);
        let mut hi = None;
        let mut speed = 1e-5;
        for _ in 0..40 {
            match solve(speed, at) {
                Some(d) => {
                    (lo, at) = (speed, d);
                    speed *= 2.0;
                }
                None => {
                    hi = Some(speed);
                    break;
                }
            }
        }
        if let Some(mut hi) = hi {
            for _ in 0..12 {
                let mid = 0.5 * (lo + hi);
                match solve(mid, at) {
                    Some(d) => (lo, at) = (mid, d),
                    None => hi = mid,
                }
            }
        }
        Peak {
            speed: lo,
            offset: at.length(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;
    use crate::swarm::run::workspace_convergence_point;

    fn model() -> DriftModel {
        let scene = Scene::load(Some(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenes/steer_fig18_closed_loop.toml"
        ))))
        .expect("scene");
        let swarm = scene.swarm.clone().expect("swarm");
        let cp = workspace_convergence_point(&scene.actuator, &swarm.workspace).expect("cp");
        let pc = PopConstants::new(&swarm.populations[0], &swarm.medium, &swarm.simulation);
        DriftModel::new(
            &scene.actuator,
            &crate::swarm::step::StepContext::of(&swarm, None),
            &pc,
            cp.position,
        )
    }

    /// At the point the drift vanishes (it is the force's zero); in every direction the
    /// inverse returns an offset whose drift is the wanted velocity out to 80 % of the largest
    /// speed along it, with the robot behind the point, and misses it at 120 % (the largest
    /// speed is the model's limit, not an underestimate).
    #[test]
    fn the_inverse_gives_the_wanted_drift_up_to_the_largest_speed() {
        let m = model();
        let v0 = m.velocity(DVec2::ZERO);
        assert!(v0.length() < 1e-9, "drift at the point {v0}");
        for k in 0..8 {
            let a = k as f64 * std::f64::consts::TAU / 8.0 + 0.3;
            let dir = DVec2::new(a.cos(), a.sin());
            let peak = m.peak_along(dir);
            assert!(peak.speed > 1e-4 && peak.offset > 0.0, "{peak:?}");
            let w = dir * 0.8 * peak.speed;
            let d = m.offset_for(w, DVec2::ZERO, &mut None, PEAK_REACH);
            let got = m.velocity(d);
            assert!(
                (got - w).length() <= MAP_NOISE * w.length(),
                "direction {a}: wanted {w}, got {got} at offset {d}"
            );
            assert!(d.dot(dir) < 0.0, "{d} against {dir}");
            let w = dir * 1.2 * peak.speed;
            let d = m.offset_for(w, d, &mut None, PEAK_REACH);
            let miss = (m.velocity(d) - w).length();
            assert!(
                miss > 10.0 * MAP_NOISE * w.length(),
                "direction {a}: 120 % met ({miss})"
            );
        }
    }
}

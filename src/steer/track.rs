//! The tracking law's plan (`[steering] law = "track"`, docs/steering.md "The tracking
//! law"): a reference point that moves along the polyline of the goals at `speed`, slowing at
//! the corners where the arm could not move the convergence point fast enough, and the limits
//! the controller's model (`steer::drift`) sets on the speed.
//!
//! Why the reference slows at corners: the convergence point runs ahead of the robot by
//! the offset `d(v)` at which the force balances the drag at the reference's velocity `v`
//! (0.7 mm at 0.4 mm/s with the paper's actuator). At a corner of angle `theta` that offset
//! turns with the path, so the arm must move the point by `2 |d| sin(theta / 2)`; while it
//! does (in the arm's move time `T`), the robot keeps part of its old velocity and leaves the
//! path by about `v T sin(theta / 2)`. The corner speed is the largest at which that estimate
//! stays within [`CORNER_ERROR`]; both `|d|` and `T` shrink with `v`, so slowing down helps
//! twice.

use glam::{DVec2, DVec3};

use super::drift::{DriftModel, PEAK_REACH};
use super::motion::{move_time, MotionLimits};
use super::spec::TrackParams;

/// The path error a corner may cost by the estimate above, m.
pub const CORNER_ERROR: f64 = 3e-6;

/// The share of the force's peak speed that the reference may use; the rest is the feedback's
/// (and the model's error's).
pub const FORCE_HEADROOM: f64 = 0.8;

/// The share of the arm's speed that the feedforward offset may change at while the
/// reference accelerates (`accel = share x arm speed / lag per speed`).
const ARM_SHARE: f64 = 0.2;

/// Why a tracking plan cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackError {
    /// The force cannot drive the robot at the wanted speed along some part of the path.
    #[error(
        "steering.speed = {speed} m/s is more than the actuator's force can hold along the path: \
         the model's robot reaches at most {peak:.4e} m/s along ({du:.3}, {dv:.3}) (u, v) \
         within 8 mm of the convergence point, and the \
         tracking law keeps {headroom:.0} % of that for the reference ({max:.4e} m/s); lower \
         steering.speed to at most {max:.4e}"
    )]
    TooFast {
        /// The scene's speed, m/s.
        speed: f64,
        /// The largest speed along the direction, m/s.
        peak: f64,
        /// The largest speed allowed, m/s.
        max: f64,
        /// Headroom, percent.
        headroom: f64,
        /// The direction of the path it fails along, u.
        du: f64,
        /// The same, v.
        dv: f64,
    },
}

/// What every world's tracking controller shares: the model and the reference's profile.
#[derive(Debug, Clone)]
pub struct TrackPlan {
    /// The controller's model of the robot.
    pub model: DriftModel,
    /// The law's settings.
    pub params: TrackParams,
    /// The reference at the start (each world advances its own copy).
    pub reference: Reference,
    /// The most speed the feedback asks for while the robot is brought onto the start, m/s
    /// ([`FORCE_HEADROOM`] of the slowest direction's peak).
    pub start_speed: f64,
    /// The largest velocity correction, m/s: the scene's, else what the slowest direction's
    /// peak has beyond the speed, less a tenth of the peak (a disturbance, a wrong model).
    pub max_correction: f64,
}

/// Below this error from the reference (m) the reference moves at its own speed; it slows in
/// proportion beyond, and waits from [`GOVERNOR_STOP`]: a robot held back by a disturbance is
/// not left behind by its reference (it would cut across to catch up).
pub const GOVERNOR_FREE: f64 = 25e-6;

/// The error from the reference at which it waits, m.
pub const GOVERNOR_STOP: f64 = 100e-6;

/// The share of its speed the reference keeps at an error `e` from the robot, m.
pub fn governor(e: f64) -> f64 {
    ((GOVERNOR_STOP - e) / (GOVERNOR_STOP - GOVERNOR_FREE)).clamp(0.0, 1.0)
}

/// Distinct directions of the path's segments (within 1e-6 rad), unit vectors in (u, v).
fn path_directions(goals: &[DVec3]) -> Vec<DVec2> {
    let mut dirs: Vec<DVec2> = Vec::new();
    for w in goals.windows(2) {
        let d = (w[1] - w[0]).truncate();
        if d.length() > 0.0 {
            let u = d.normalize();
            if !dirs.iter().any(|o| o.dot(u) > 1.0 - 5e-13) {
                dirs.push(u);
            }
        }
    }
    dirs
}

impl TrackPlan {
    /// The plan of `params` along `goals` (micro-workspace frame) with the arm `arm`; refuses
    /// a speed the force cannot hold ([`FORCE_HEADROOM`] of its peak along every direction of
    /// the path).
    pub fn new(
        model: DriftModel,
        goals: &[DVec3],
        params: TrackParams,
        arm: &MotionLimits,
    ) -> Result<Self, TrackError> {
        let mut dirs = path_directions(goals);
        if dirs.is_empty() {
            dirs.push(DVec2::X);
        }
        let compass = (0..8).map(|k| {
            let a = k as f64 * std::f64::consts::FRAC_PI_4;
            DVec2::new(a.cos(), a.sin())
        });
        let mut slowest = f64::INFINITY;
        for dir in compass {
            slowest = slowest.min(model.peak_along(dir).speed);
        }
        // The feedforward offset per unit speed at `speed`, the largest over the path's
        // directions, s.
        let mut lag: f64 = 0.0;
        for &dir in &dirs {
            let peak = model.peak_along(dir);
            let max = FORCE_HEADROOM * peak.speed;
            if params.speed > max {
                return Err(TrackError::TooFast {
                    speed: params.speed,
                    peak: peak.speed,
                    max,
                    headroom: 100.0 * FORCE_HEADROOM,
                    du: dir.x,
                    dv: dir.y,
                });
            }
            let d = model.offset_for(dir * params.speed, DVec2::ZERO, &mut None, PEAK_REACH);
            lag = lag.max(d.length() / params.speed);
        }
        let accel = (ARM_SHARE * arm.speed / lag.max(1e-9)).min(0.5 * arm.accel);
        let corner = |theta: f64| corner_speed(theta, params.speed, lag, arm);
        Ok(Self {
            reference: Reference::new(goals, params.speed, accel, corner),
            model,
            params,
            start_speed: FORCE_HEADROOM * slowest,
            max_correction: params
                .max_correction
                .unwrap_or((0.9 * slowest - params.speed).max(0.1 * params.speed)),
        })
    }
}

/// The largest speed at most `speed` at which a corner of angle `theta` costs at most
/// [`CORNER_ERROR`] by the module's estimate, with the feedforward offset `lag v`.
pub fn corner_speed(theta: f64, speed: f64, lag: f64, arm: &MotionLimits) -> f64 {
    let half = (0.5 * theta).sin();
    let cost = |v: f64| v * move_time(2.0 * lag * v * half, arm) * half;
    if cost(speed) <= CORNER_ERROR {
        return speed;
    }
    let (mut lo, mut hi) = (0.0, speed);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if cost(mid) <= CORNER_ERROR {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// A point moving along a polyline from rest to rest: at most `speed`, accelerating and
/// braking at `accel`, through each vertex at no more than its corner speed.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    pts: Vec<DVec2>,
    /// Arc length at each vertex, m.
    cum: Vec<f64>,
    /// Unit direction of segment k (k to k + 1); zero for an empty segment.
    dirs: Vec<DVec2>,
    /// The most speed at each vertex, m/s (braking included: each limit can be met from the
    /// next one's).
    v_lim: Vec<f64>,
    speed: f64,
    accel: f64,
    /// Arc length now, m.
    s: f64,
    /// Speed now, m/s.
    v: f64,
    /// The segment the point is on.
    seg: usize,
}

impl Reference {
    /// The reference along `goals` (u, v of each), at rest on the first; `corner(theta)` is
    /// the most speed through a vertex where the path turns by `theta`.
    pub fn new(goals: &[DVec3], speed: f64, accel: f64, corner: impl Fn(f64) -> f64) -> Self {
        let pts: Vec<DVec2> = goals.iter().map(|g| g.truncate()).collect();
        let n = pts.len();
        let mut cum = vec![0.0; n];
        let mut dirs = vec![DVec2::ZERO; n.saturating_sub(1).max(1)];
        for k in 1..n {
            let d = pts[k] - pts[k - 1];
            cum[k] = cum[k - 1] + d.length();
            dirs[k - 1] = d.normalize_or_zero();
        }
        let mut v_lim = vec![0.0; n];
        let mut last_dir = DVec2::ZERO;
        for k in 1..n.saturating_sub(1) {
            if dirs[k - 1] != DVec2::ZERO {
                last_dir = dirs[k - 1];
            }
            let next = dirs[k..].iter().find(|d| **d != DVec2::ZERO).copied();
            let theta = match next {
                Some(nd) if last_dir != DVec2::ZERO => nd.dot(last_dir).clamp(-1.0, 1.0).acos(),
                _ => 0.0,
            };
            v_lim[k] = corner(theta).min(speed);
        }
        for k in (1..n.saturating_sub(1)).rev() {
            let reach = (v_lim[k + 1].powi(2) + 2.0 * accel * (cum[k + 1] - cum[k])).sqrt();
            v_lim[k] = v_lim[k].min(reach);
        }
        Self {
            pts,
            cum,
            dirs,
            v_lim,
            speed,
            accel,
            s: 0.0,
            v: 0.0,
            seg: 0,
        }
    }

    /// The path's length, m.
    pub fn length(&self) -> f64 {
        *self.cum.last().unwrap_or(&0.0)
    }

    /// Arc length of vertex `k`, m.
    pub fn arc_of(&self, k: usize) -> f64 {
        self.cum[k.min(self.cum.len() - 1)]
    }

    /// Arc length now, m.
    pub fn arc(&self) -> f64 {
        self.s
    }

    /// Whether the point has arrived at the last vertex.
    pub fn done(&self) -> bool {
        self.s >= self.length()
    }

    /// Advances by `dt`: the speed rises by `accel dt` at most (and falls by as much at most
    /// when `share` drops), to no more than `share` of the cruising speed and the braking
    /// speed for the next vertex's limit.
    pub fn advance(&mut self, dt: f64, share: f64) {
        let end = self.length();
        if self.s >= end {
            self.v = 0.0;
            return;
        }
        let k = self.seg + 1;
        let brake = (self.v_lim[k].powi(2) + 2.0 * self.accel * (self.cum[k] - self.s).max(0.0))
            .sqrt()
            .min(self.speed);
        let cap = (share * self.speed).max(self.v - self.accel * dt);
        self.v = (self.v + self.accel * dt).min(brake).min(cap);
        self.s = (self.s + self.v * dt).min(end);
        while self.seg + 2 < self.cum.len() && self.s >= self.cum[self.seg + 1] {
            self.seg += 1;
        }
        if self.s >= end {
            self.v = 0.0;
        }
    }

    /// The point now (u, v), m.
    pub fn position(&self) -> DVec2 {
        if self.pts.len() < 2 {
            return self.pts[0];
        }
        let along = (self.s - self.cum[self.seg]).min(self.cum[self.seg + 1] - self.cum[self.seg]);
        self.pts[self.seg] + self.dirs[self.seg] * along
    }

    /// The point's velocity now (u, v), m/s.
    pub fn velocity(&self) -> DVec2 {
        if self.done() || self.pts.len() < 2 {
            DVec2::ZERO
        } else {
            self.dirs[self.seg] * self.v
        }
    }

    /// The point's speed now, m/s.
    pub fn speed(&self) -> f64 {
        if self.done() {
            0.0
        } else {
            self.v
        }
    }

    /// The unit direction of the point's segment now (zero on an empty path).
    pub fn direction(&self) -> DVec2 {
        self.dirs.get(self.seg).copied().unwrap_or(DVec2::ZERO)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Vec<DVec3> {
        [(0.0, 0.0), (1e-3, 0.0), (1e-3, 1e-3), (0.0, 1e-3)]
            .iter()
            .map(|&(u, v)| DVec3::new(u, v, 0.0))
            .collect()
    }

    /// From rest to rest along a square's three sides: the point keeps to the polyline, never
    /// exceeds its speed nor its corner limit, and arrives; its time is the cruise time plus
    /// what the ramps and corners cost.
    #[test]
    fn the_reference_keeps_its_limits_and_arrives() {
        let (speed, accel, corner_v) = (4e-4, 2e-3, 1e-4);
        let mut r = Reference::new(&square(), speed, accel, |_| corner_v);
        let dt = 1e-3;
        let mut t = 0.0;
        let mut prev = r.position();
        while !r.done() {
            r.advance(dt, 1.0);
            t += dt;
            let p = r.position();
            let on = p.x.abs() < 1e-15 || (p.x - 1e-3).abs() < 1e-15 || p.y.abs() < 1e-15;
            assert!(on || (p.y - 1e-3).abs() < 1e-15, "off the path: {p}");
            assert!((p - prev).length() <= speed * dt * (1.0 + 1e-12));
            // Within half a cruising step of a corner the speed is the braking speed from
            // the corner's limit over that distance, plus one step's acceleration.
            let window = 0.5 * speed * dt;
            let most = (corner_v * corner_v + 2.0 * accel * window).sqrt() + accel * dt;
            for k in [1usize, 2] {
                if (r.arc() - r.arc_of(k)).abs() < window {
                    assert!(r.v <= most * (1.0 + 1e-9), "corner {k}: {} > {most}", r.v);
                }
            }
            prev = p;
            assert!(t < 100.0);
        }
        assert_eq!(r.position(), DVec2::new(0.0, 1e-3));
        let cruise = 3e-3 / speed;
        assert!(
            t > cruise && t < cruise + 2.0,
            "{t} s against {cruise} s cruising"
        );
    }

    /// A corner's speed falls with its angle and is the full speed on a straight line.
    #[test]
    fn corner_speeds_fall_with_the_angle() {
        let arm = MotionLimits::default();
        let (speed, lag) = (4e-4, 1.7);
        assert_eq!(corner_speed(0.0, speed, lag, &arm), speed);
        let a = corner_speed(0.3, speed, lag, &arm);
        let b = corner_speed(std::f64::consts::FRAC_PI_2, speed, lag, &arm);
        assert!(b < a && a <= speed && b > 0.0, "{a} {b}");
        let half = (std::f64::consts::FRAC_PI_4).sin();
        let cost = b * move_time(2.0 * lag * b * half, &arm) * half;
        assert!((cost - CORNER_ERROR).abs() < 1e-3 * CORNER_ERROR, "{cost}");
    }
}

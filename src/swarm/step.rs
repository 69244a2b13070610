//! One time step of eq. 20 for one robot, in f64: the CPU twin of `step_main` in
//! shaders/swarm.wgsl, step for step.
//!
//! State lives in plane coordinates (u, v, w; w along the normal) so that walls are exact.
//! Over a step the force F is held at its value at the start (one field evaluation per step),
//! and the drag is integrated exactly (exponential integrator): with vT = F / gamma and
//! e = exp(-dt / tau),
//!   v' = vT + (v - vT) e,      x' = x + vT dt + (v - vT) tau (1 - e).
//! This is exact for a constant force at any dt / tau (the terminal-velocity test) and stable
//! for all dt; its error for a force that varies along the path is first order in dt.
//! The overdamped mode is the limit tau -> 0: v = F / gamma, x' = x + v dt.
//! Brownian motion adds the exact Ornstein-Uhlenbeck increments of (x, v) over the step
//! (variances below), so the mean-square displacement is right for any dt / tau.
//!
//! Contacts are inelastic: a robot that reaches a wall, the boundary or a post keeps only the
//! velocity along it. Friction: where a wall takes a normal force N (in-plane confinement
//! takes the whole normal component of F; a slab wall the part pushing into it), the in-plane
//! driving force is reduced by mu N and vanishes when it is smaller (Coulomb, quasi-static:
//! the drag makes the robot's velocity follow the net force within tau).

use glam::DVec3;

use super::model::{
    Boundary, Confinement, Drag, Dynamics, FieldEvaluation, Medium, Obstacle, Population,
    Simulation, Workspace, BOLTZMANN,
};
use super::noise::normal_pair;
use crate::physics::{force, CuboidMagnet, FieldSample, MagnetizationModel};

/// One robot's state, in plane coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotState {
    /// Position (u, v, w), m.
    pub q: DVec3,
    /// Velocity (du/dt, dv/dt, dw/dt), m/s.
    pub vel: DVec3,
    /// Time at which the robot last came within the tolerance of the convergence point and
    /// has stayed since, s; negative while outside.
    pub t_enter: f64,
}

/// Per-population constants for a given time step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PopConstants {
    /// Magnetisation model.
    pub model: MagnetizationModel,
    /// Volume, m^3.
    pub volume: f64,
    /// Radius, m.
    pub radius: f64,
    /// 1 / gamma, m/(N s).
    pub inv_gamma: f64,
    /// exp(-dt / tau).
    pub decay: f64,
    /// tau (1 - exp(-dt / tau)), s.
    pub relax: f64,
    /// Gravity plus buoyancy, (rho_p - rho_f) V g, actuator frame, N (zero when off).
    pub weight: DVec3,
    /// Brownian velocity increment's standard deviation, m/s (inertial).
    pub sigma_v: f64,
    /// Position increment = `noise_a` xi1 + `noise_b` xi2, m (inertial: correlated with the
    /// velocity's xi1; overdamped: `noise_a` = sqrt(2 D dt), `noise_b` = 0).
    pub noise_a: f64,
    /// See `noise_a`.
    pub noise_b: f64,
}

/// `2x - 3 + 4 e^-x - e^-2x`, with its series below x = 1e-3 (the closed form cancels there).
fn ou_position_factor(x: f64) -> f64 {
    if x < 1e-3 {
        x.powi(3) * (2.0 / 3.0 - 0.5 * x + 7.0 / 30.0 * x * x)
    } else {
        2.0 * x - 3.0 + 4.0 * (-x).exp() - (-2.0 * x).exp()
    }
}

impl PopConstants {
    /// Constants of `pop` in `medium` for the settings `sim`.
    pub fn new(pop: &Population, medium: &Medium, sim: &Simulation) -> Self {
        let drag = Drag::new(pop, medium);
        let h = sim.dt;
        let x = h / drag.tau;
        let decay = (-x).exp();
        let one_minus = -(-x).exp_m1();
        let weight = if sim.gravity {
            (pop.density - medium.density) * pop.volume() * sim.gravity_vector
        } else {
            DVec3::ZERO
        };
        let (sigma_v, noise_a, noise_b) = if !sim.brownian {
            (0.0, 0.0, 0.0)
        } else if sim.dynamics == Dynamics::Overdamped {
            (0.0, (2.0 * drag.diffusion * h).sqrt(), 0.0)
        } else {
            let kt_m = BOLTZMANN * medium.temperature / pop.mass();
            let var_v = kt_m * one_minus * (1.0 + decay);
            let cov = kt_m * drag.tau * one_minus * one_minus;
            let var_x = kt_m * drag.tau * drag.tau * ou_position_factor(x);
            let sv = var_v.sqrt();
            let a = if sv > 0.0 { cov / sv } else { 0.0 };
            (sv, a, (var_x - a * a).max(0.0).sqrt())
        };
        Self {
            model: pop.model,
            volume: pop.volume(),
            radius: pop.radius,
            inv_gamma: 1.0 / drag.gamma,
            decay,
            relax: drag.tau * one_minus,
            weight,
            sigma_v,
            noise_a,
            noise_b,
        }
    }
}

/// Settings shared by all robots of a step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepContext {
    /// The workspace.
    pub workspace: Workspace,
    /// Convergence point in plane coordinates (None: no point in the workspace).
    pub cp: Option<DVec3>,
    /// Convergence radius, m.
    pub tolerance: f64,
    /// Time step, s.
    pub dt: f64,
    /// Equations of motion.
    pub dynamics: Dynamics,
    /// Brownian kicks on.
    pub brownian: bool,
    /// Seed of the kicks.
    pub seed: u64,
    /// How the GPU engine evaluates the field.
    pub field: FieldEvaluation,
}

impl StepContext {
    /// The step settings of `spec`'s workspace and simulation, with the convergence point `cp`
    /// (actuator frame; `None`: no robot counts as converged).
    pub fn of(spec: &super::model::SwarmSpec, cp: Option<DVec3>) -> Self {
        let ws = &spec.workspace;
        let sim = &spec.simulation;
        Self {
            workspace: ws.clone(),
            cp: cp.map(|p| ws.to_plane(p)),
            tolerance: sim.tolerance,
            dt: sim.dt,
            dynamics: sim.dynamics,
            brownian: sim.brownian,
            seed: sim.seed,
            field: sim.field,
        }
    }
}

/// Relative margin of the post contacts: a centre pushed out of a post is put at
/// `(1 + margin) (R_post + r)`, and a centre counts as overlapping only inside
/// `(1 - margin) (R_post + r)`, so that float32 rounding of a pushed-out position (about 2e-6
/// of the contact radius for positions of a few cm) can neither re-trigger the push-out nor
/// leave a robot stuck at a post it merely touches. Same value in shaders/swarm.wgsl.
pub const POST_MARGIN: f64 = 4e-6;

/// Passes of the push-out loop in [`collide_posts`] (the same in shaders/swarm.wgsl).
pub const PUSH_OUT_PASSES: usize = 4;

/// Resolves a move from `p0` to `p1` (plane coordinates u, v) against the posts: the first
/// contact stops the normal part of the rest of the move (it slides along the post), and a
/// final pass pushes out any centre left inside a post (rounding, or a neighbouring post).
/// Returns the new position and velocity.
pub fn collide_posts(
    p0: [f64; 2],
    mut p1: [f64; 2],
    mut vel: [f64; 2],
    posts: &[Obstacle],
    r: f64,
) -> ([f64; 2], [f64; 2]) {
    let mut start = p0;
    for o in posts {
        let rr = o.radius + r;
        let rel = [start[0] - o.center[0], start[1] - o.center[1]];
        let d = [p1[0] - start[0], p1[1] - start[1]];
        let c0 = rel[0] * rel[0] + rel[1] * rel[1] - rr * rr;
        let a = d[0] * d[0] + d[1] * d[1];
        let b = rel[0] * d[0] + rel[1] * d[1];
        let disc = b * b - a * c0;
        if c0 < 0.0 || a <= 0.0 || b >= 0.0 || disc < 0.0 {
            continue;
        }
        let t = (-b - disc.sqrt()) / a;
        if t > 1.0 {
            continue;
        }
        let contact = [start[0] + t * d[0], start[1] + t * d[1]];
        let n = [
            (contact[0] - o.center[0]) / rr,
            (contact[1] - o.center[1]) / rr,
        ];
        let mut rest = [(1.0 - t) * d[0], (1.0 - t) * d[1]];
        let rn = rest[0] * n[0] + rest[1] * n[1];
        if rn < 0.0 {
            rest = [rest[0] - rn * n[0], rest[1] - rn * n[1]];
        }
        p1 = [contact[0] + rest[0], contact[1] + rest[1]];
        let vn = vel[0] * n[0] + vel[1] * n[1];
        if vn < 0.0 {
            vel = [vel[0] - vn * n[0], vel[1] - vn * n[1]];
        }
        start = contact;
    }
    // Pushing out of one post can push into a neighbour (a notch between two posts): a few
    // passes settle it.
    for _ in 0..PUSH_OUT_PASSES {
        let mut moved = false;
        for o in posts {
            let rr = o.radius + r;
            let rel = [p1[0] - o.center[0], p1[1] - o.center[1]];
            let dist = (rel[0] * rel[0] + rel[1] * rel[1]).sqrt();
            if dist < rr && dist > 0.0 {
                let n = [rel[0] / dist, rel[1] / dist];
                let out = rr * (1.0 + POST_MARGIN);
                p1 = [o.center[0] + out * n[0], o.center[1] + out * n[1]];
                let vn = vel[0] * n[0] + vel[1] * n[1];
                if vn < 0.0 {
                    vel = [vel[0] - vn * n[0], vel[1] - vn * n[1]];
                }
                moved = true;
            }
        }
        if !moved {
            break;
        }
    }
    (p1, vel)
}

/// Whether a robot of radius `r` at (u, v) overlaps a post (beyond [`POST_MARGIN`]).
pub fn inside_any_post(p: [f64; 2], posts: &[Obstacle], r: f64) -> bool {
    posts.iter().any(|o| {
        let (du, dv) = (p[0] - o.center[0], p[1] - o.center[1]);
        let rr = (o.radius + r) * (1.0 - POST_MARGIN);
        du * du + dv * dv < rr * rr
    })
}

/// Clamps (u, v) into the boundary for a robot of radius `r`, removing the outward velocity.
pub fn clamp_boundary(
    b: &Boundary,
    mut p: [f64; 2],
    mut vel: [f64; 2],
    r: f64,
) -> ([f64; 2], [f64; 2]) {
    match *b {
        Boundary::Rectangle { size } => {
            for k in 0..2 {
                let m = 0.5 * size[k] - r;
                if p[k] > m {
                    p[k] = m;
                    vel[k] = vel[k].min(0.0);
                } else if p[k] < -m {
                    p[k] = -m;
                    vel[k] = vel[k].max(0.0);
                }
            }
        }
        Boundary::Circle { radius } => {
            let m = radius - r;
            let rho = (p[0] * p[0] + p[1] * p[1]).sqrt();
            if rho > m {
                let n = [p[0] / rho, p[1] / rho];
                p = [m * n[0], m * n[1]];
                let vn = vel[0] * n[0] + vel[1] * n[1];
                if vn > 0.0 {
                    vel = [vel[0] - vn * n[0], vel[1] - vn * n[1]];
                }
            }
        }
    }
    (p, vel)
}

/// Relative margin (of the robot's radius) of the magnet contacts: a centre counts as
/// overlapping only inside `(1 - margin) r` of the box and is pushed out to `(1 + margin) r`,
/// so that float32 rounding of positions in the actuator frame (a few nm at a few cm) neither
/// re-triggers the contact nor reverts a valid push. 25 nm for the paper's 250 um robot. Same
/// value in shaders/swarm.wgsl.
pub const MAGNET_MARGIN: f64 = 1e-4;

/// Whether a robot of radius `r` centred at actuator-frame `p` overlaps magnet `m`'s box
/// (beyond [`MAGNET_MARGIN`]), with the overlap's depth (m) and outward unit normal (actuator
/// frame) at the box's nearest point. A centre inside the box takes the face it is nearest to.
pub fn magnet_overlap(m: &CuboidMagnet, p: DVec3, r: f64) -> Option<(f64, DVec3)> {
    let l = m.to_local(p);
    let h = 0.5 * m.dimension;
    let closest = l.clamp(-h, h);
    let d = l - closest;
    let dist = d.length();
    if dist > 0.0 {
        if dist >= r * (1.0 - MAGNET_MARGIN) {
            return None;
        }
        return Some((r - dist, m.orientation * (d / dist)));
    }
    // Inside: the face of least penetration.
    let depth = h - l.abs();
    let k = if depth.x <= depth.y && depth.x <= depth.z {
        0
    } else if depth.y <= depth.z {
        1
    } else {
        2
    };
    let mut n = DVec3::ZERO;
    n[k] = if l[k] >= 0.0 { 1.0 } else { -1.0 };
    Some((r + depth[k], m.orientation * n))
}

/// Resolves a robot's end-of-step position (u, v at plane offset `w`) against the magnets
/// the workspace cuts: a robot cannot enter a magnet. An overlapping robot is pushed out
/// within the workspace plane along the in-plane part of the box's normal, losing its inward
/// velocity (inelastic, like the walls and posts); where the normal is nearly across the plane
/// (a face parallel to the workspace) or one push leaves it overlapping (a corner between two
/// magnets), it stays where it was, at rest. Same logic in shaders/swarm.wgsl (`step_main`).
pub fn collide_magnets(
    ws: &Workspace,
    magnets: &[CuboidMagnet],
    prev: [f64; 2],
    mut p: [f64; 2],
    mut vel: [f64; 2],
    w: f64,
    r: f64,
) -> ([f64; 2], [f64; 2]) {
    let at = |p: [f64; 2]| ws.from_plane(DVec3::new(p[0], p[1], w));
    for m in magnets {
        let Some((depth, n)) = magnet_overlap(m, at(p), r) else {
            continue;
        };
        let nn = [n.dot(ws.plane.u), n.dot(ws.plane.v)];
        let len = (nn[0] * nn[0] + nn[1] * nn[1]).sqrt();
        if len < MIN_IN_PLANE_NORMAL {
            return (prev, [0.0, 0.0]);
        }
        let e = [nn[0] / len, nn[1] / len];
        // Moving s along e changes the distance along n by s len.
        let push = (depth + MAGNET_MARGIN * r) / len;
        p = [p[0] + push * e[0], p[1] + push * e[1]];
        let vn = vel[0] * e[0] + vel[1] * e[1];
        if vn < 0.0 {
            vel = [vel[0] - vn * e[0], vel[1] - vn * e[1]];
        }
    }
    if magnets
        .iter()
        .any(|m| magnet_overlap(m, at(p), r).is_some())
    {
        return (prev, [0.0, 0.0]);
    }
    (p, vel)
}

/// Below this in-plane length of a magnet's contact normal a robot cannot be pushed out
/// within the plane (the face is nearly parallel to it). Same value in shaders/swarm.wgsl.
pub const MIN_IN_PLANE_NORMAL: f64 = 0.05;

/// The velocity at which the force at the start of a step drives a robot at plane point `q`
/// (u, v, w; plane coordinates), `F / gamma`, after the walls have taken their normal force
/// and friction its share (the rules above): the drift of eq. 20 that [`step_robot`] relaxes
/// towards, and the model a steering controller inverts (docs/steering.md, "The tracking law").
pub fn terminal_velocity(
    ctx: &StepContext,
    pc: &PopConstants,
    field: &FieldSample,
    q: DVec3,
) -> DVec3 {
    let ws = &ctx.workspace;
    let (eu, ev, en) = (ws.plane.u, ws.plane.v, ws.plane.normal());
    let f = force(&pc.model, pc.volume, field) + pc.weight;
    let mut fq = DVec3::new(f.dot(eu), f.dot(ev), f.dot(en));
    let [lo, hi] = ws.w_limits(pc.radius);
    let slab = matches!(ws.confinement, Confinement::Slab { .. });
    // Normal force taken by a wall.
    let mut normal = 0.0;
    if !slab {
        normal = fq.z.abs();
        fq.z = 0.0;
    } else if q.z <= lo && fq.z < 0.0 {
        normal = -fq.z;
        fq.z = 0.0;
    } else if q.z >= hi && fq.z > 0.0 {
        normal = fq.z;
        fq.z = 0.0;
    }
    if ws.friction > 0.0 && normal > 0.0 {
        let ft = (fq.x * fq.x + fq.y * fq.y).sqrt();
        let keep = if ft > 0.0 {
            (1.0 - ws.friction * normal / ft).max(0.0)
        } else {
            0.0
        };
        fq.x *= keep;
        fq.y *= keep;
    }
    fq * pc.inv_gamma
}

/// The drag integrated exactly over one step of `ctx.dt` towards the terminal velocity `vt`
/// (the rule at the top of this file): the new position and velocity of a robot at `q` moving
/// at `vel`, before noise and contacts.
pub fn drag_step(
    ctx: &StepContext,
    pc: &PopConstants,
    q: DVec3,
    vel: DVec3,
    vt: DVec3,
) -> (DVec3, DVec3) {
    let h = ctx.dt;
    match ctx.dynamics {
        Dynamics::Inertial => (
            q + vt * h + (vel - vt) * pc.relax,
            vt + (vel - vt) * pc.decay,
        ),
        Dynamics::Overdamped => (q + vt * h, vt),
    }
}

/// Advances `s` (robot `robot`) by one step `step` (0-based) in the field `field` at its
/// position; the time after the step is `(step + 1) dt`. `magnets` are the magnets the
/// workspace cuts ([`Workspace::magnets_cut`]): obstacles.
pub fn step_robot(
    ctx: &StepContext,
    pc: &PopConstants,
    field: &FieldSample,
    magnets: &[CuboidMagnet],
    s: &mut RobotState,
    robot: u32,
    step: u32,
) {
    let ws = &ctx.workspace;
    let [lo, hi] = ws.w_limits(pc.radius);
    let slab = matches!(ws.confinement, Confinement::Slab { .. });
    let vt = terminal_velocity(ctx, pc, field, s.q);
    let h = ctx.dt;
    let (mut q, mut vel) = drag_step(ctx, pc, s.q, s.vel, vt);
    if ctx.brownian {
        let [n0, n1] = normal_pair(ctx.seed, robot, step, 0);
        let [n2, n3] = normal_pair(ctx.seed, robot, step, 1);
        let [n4, n5] = normal_pair(ctx.seed, robot, step, 2);
        let xi1 = DVec3::new(n0, n2, n4);
        let xi2 = DVec3::new(n1, n3, n5);
        q += pc.noise_a * xi1 + pc.noise_b * xi2;
        if ctx.dynamics == Dynamics::Inertial {
            vel += pc.sigma_v * xi1;
        }
    }
    if !slab {
        q.z = 0.0;
        vel.z = 0.0;
    } else if q.z < lo {
        q.z = lo;
        vel.z = vel.z.max(0.0);
    } else if q.z > hi {
        q.z = hi;
        vel.z = vel.z.min(0.0);
    }
    let (p2, v2) = collide_posts(
        [s.q.x, s.q.y],
        [q.x, q.y],
        [vel.x, vel.y],
        &ws.obstacles,
        pc.radius,
    );
    let (mut p2, mut v2) = clamp_boundary(&ws.boundary, p2, v2, pc.radius);
    // A robot still overlapping a post (a notch the push-out did not settle, or a post at
    // the boundary) stays where it was, at rest: the previous position was valid.
    if inside_any_post(p2, &ws.obstacles, pc.radius) {
        p2 = [s.q.x, s.q.y];
        v2 = [0.0, 0.0];
    }
    if !magnets.is_empty() {
        (p2, v2) = collide_magnets(ws, magnets, [s.q.x, s.q.y], p2, v2, q.z, pc.radius);
    }
    s.q = DVec3::new(p2[0], p2[1], q.z);
    s.vel = DVec3::new(v2[0], v2[1], vel.z);
    let t_new = (step as f64 + 1.0) * h;
    let inside = ctx.cp.is_some_and(|cp| (s.q - cp).length() < ctx.tolerance);
    if !inside {
        s.t_enter = -1.0;
    } else if s.t_enter < 0.0 {
        s.t_enter = t_new;
    }
}

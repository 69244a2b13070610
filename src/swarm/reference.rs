//! The f64 reference for trajectories: adaptive Dormand-Prince 5(4) (Dormand & Prince 1980,
//! the pair behind MATLAB's ode45 and SciPy's RK45) on eq. 20 for a robot held in the
//! workspace plane, away from walls and posts, without Brownian kicks. Independent of the
//! fixed-step exponential integrator it checks: different method, continuous force along the
//! step, error controlled to `rtol`/`atol`.

use glam::{DVec2, DVec3};

use super::model::{Dynamics, Workspace};
use super::step::PopConstants;
use crate::physics::{force, Actuator};

/// In-plane force (u, v components) on a robot at plane coordinates `q` (w = 0).
fn plane_force(actuator: &Actuator, ws: &Workspace, pc: &PopConstants, q: DVec2) -> DVec2 {
    let p = ws.from_plane(DVec3::new(q.x, q.y, 0.0));
    let f = force(&pc.model, pc.volume, &actuator.field(p)) + pc.weight;
    DVec2::new(f.dot(ws.plane.u), f.dot(ws.plane.v))
}

/// State: position and velocity in the plane.
type State = [DVec2; 2];

/// How one robot moves: `tau` is m / gamma, `dynamics` picks the equations, (q0, v0) its
/// plane position and velocity at t = 0.
#[derive(Debug, Clone, Copy)]
pub struct Motion {
    /// m / gamma, s.
    pub tau: f64,
    /// Inertial or overdamped equations.
    pub dynamics: Dynamics,
    /// Position at t = 0, plane coordinates, m.
    pub q0: DVec2,
    /// Velocity at t = 0, m/s.
    pub v0: DVec2,
}

/// Trajectory of one robot of the population `pc` moving as `motion` in the field of
/// `actuator` over the workspace `ws`, sampled at `times` (ascending, s): plane coordinates
/// (u, v) and velocities.
pub fn reference_trajectory(
    (actuator, ws, pc): (&Actuator, &Workspace, &PopConstants),
    motion: Motion,
    times: &[f64],
    rtol: f64,
) -> Vec<(DVec2, DVec2)> {
    let force = |_: f64, q: DVec2| plane_force(actuator, ws, pc, q);
    driven_trajectory(&force, pc.inv_gamma, motion, times, rtol)
}

/// The same integration for any in-plane force `force(t, q)` (N, the u and v components at
/// time `t` and plane coordinates `q`): a moving actuator (steering's replays) is a force that
/// depends on time. `inv_gamma` is 1 / (6 pi eta r).
pub fn driven_trajectory(
    force: &dyn Fn(f64, DVec2) -> DVec2,
    inv_gamma: f64,
    motion: Motion,
    times: &[f64],
    rtol: f64,
) -> Vec<(DVec2, DVec2)> {
    let Motion {
        tau,
        dynamics,
        q0,
        v0,
    } = motion;
    let rhs = |t: f64, y: &State| -> State {
        let f = force(t, y[0]);
        match dynamics {
            Dynamics::Inertial => [y[1], (f * inv_gamma - y[1]) / tau],
            Dynamics::Overdamped => [f * inv_gamma, DVec2::ZERO],
        }
    };
    let mut y: State = [q0, v0];
    if dynamics == Dynamics::Overdamped {
        y[1] = force(0.0, q0) * inv_gamma;
    }
    let mut t = 0.0;
    let mut h = 1e-4 * times.last().copied().unwrap_or(1.0).max(1e-9);
    let mut out = Vec::with_capacity(times.len());
    // Absolute scales of the tolerance: 1 mm, 1 mm/s.
    let (scale_q, scale_v) = (1e-3, 1e-3);
    for &t_out in times {
        while t < t_out {
            let step = h.min(t_out - t);
            let (y5, err) = dormand_prince_step(&rhs, t, &y, step, rtol, (scale_q, scale_v));
            if err <= 1.0 || step < 1e-12 {
                t += step;
                y = y5;
                if dynamics == Dynamics::Overdamped {
                    y[1] = force(t, y[0]) * inv_gamma;
                }
            }
            let fac = if err > 0.0 { 0.9 * err.powf(-0.2) } else { 5.0 };
            h = step * fac.clamp(0.2, 5.0);
        }
        out.push((y[0], y[1]));
    }
    out
}

/// One Dormand-Prince step of `step` from `y` at `t`: the 5th-order state and its error
/// estimate relative to the tolerance `rtol` (absolute scales `scale_q`, `scale_v` added to
/// the state's size), at most 1 where the step is accepted.
fn dormand_prince_step(
    rhs: &dyn Fn(f64, &State) -> State,
    t: f64,
    y: &State,
    step: f64,
    rtol: f64,
    (scale_q, scale_v): (f64, f64),
) -> (State, f64) {
    let mut k: [State; 7] = [[DVec2::ZERO; 2]; 7];
    k[0] = rhs(t, y);
    for s in 1..7 {
        let mut ys = *y;
        for (j, kj) in k.iter().enumerate().take(s) {
            ys[0] += kj[0] * (step * DP_A[s][j]);
            ys[1] += kj[1] * (step * DP_A[s][j]);
        }
        k[s] = rhs(t + DP_C[s] * step, &ys);
    }
    let mut y5 = *y;
    let mut err: f64 = 0.0;
    for c in 0..2 {
        let mut d5 = DVec2::ZERO;
        let mut d4 = DVec2::ZERO;
        for s in 0..7 {
            d5 += k[s][c] * DP_B5[s];
            d4 += k[s][c] * DP_B4[s];
        }
        y5[c] += d5 * step;
        let e = ((d5 - d4) * step).length();
        let sc = if c == 0 {
            rtol * (scale_q + y[0].length())
        } else {
            rtol * (scale_v + y[1].length())
        };
        err = err.max(e / sc);
    }
    (y5, err)
}

/// The Dormand-Prince tableau: stage coefficients, 5th- and 4th-order weights, nodes.
const DP_A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    // The last stage is the 5th-order solution (first same as last).
    [DP_B5[0], DP_B5[1], DP_B5[2], DP_B5[3], DP_B5[4], DP_B5[5]],
];
const DP_B5: [f64; 7] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
    0.0,
];
const DP_B4: [f64; 7] = [
    5179.0 / 57600.0,
    0.0,
    7571.0 / 16695.0,
    393.0 / 640.0,
    -92097.0 / 339200.0,
    187.0 / 2100.0,
    1.0 / 40.0,
];
const DP_C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];

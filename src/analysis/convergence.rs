//! The convergence point: a local maximum of |B| *within* a plane (docs/conventions.md).
//!
//! |B| has no strict local maximum in free 3D space (|B|^2 is subharmonic), so the search is
//! always restricted to a plane; the curvature across the plane is reported and is expected to
//! be positive (a saddle in 3D), which is why robots must be confined to the workspace plane.
//!
//! Method: a scan of |B| on a grid of the region finds the cells that beat their 8 neighbours;
//! each is refined by Newton's method on the in-plane gradient of |B| (analytic:
//! `grad|B| = J^T B / |B|`), with the Hessian from central differences of that analytic gradient.

use glam::DVec3;
use rayon::prelude::*;

use super::plane::Plane;
use crate::physics::Actuator;

/// A local maximum of |B| within a plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvergencePoint {
    /// Position in the actuator frame, m.
    pub position: DVec3,
    /// In-plane coordinates (s, t), m.
    pub plane_coords: [f64; 2],
    /// |B| there, tesla.
    pub b_magnitude: f64,
    /// The in-plane Hessian of |B|, [[d2/ds2, d2/dsdt], [.., d2/dt2]], T/m^2.
    pub hessian: [[f64; 2]; 2],
    /// Eigenvalues of that Hessian, ascending, T/m^2 (both negative at a maximum).
    pub hessian_eigenvalues: [f64; 2],
    /// d2|B|/dn2 across the plane, T/m^2 (positive: |B| rises off the plane).
    pub curvature_across: f64,
    /// |in-plane gradient of |B|| at the returned point, T/m.
    pub gradient_residual: f64,
}

fn grad_mag(actuator: &Actuator, p: DVec3) -> DVec3 {
    actuator.field(p).grad_magnitude()
}

/// In-plane gradient (d/ds, d/dt) of |B|.
fn grad2(actuator: &Actuator, plane: &Plane, s: f64, t: f64) -> [f64; 2] {
    let g = grad_mag(actuator, plane.point(s, t));
    [g.dot(plane.u), g.dot(plane.v)]
}

/// Second derivative of |B| along unit `a` then `b` at `p`, by a central difference of the
/// analytic gradient (J^T B / |B|) with step `h`, m: truncation O(h^2), round-off
/// O(eps |J| / h).
pub fn second_derivative(actuator: &Actuator, p: DVec3, a: DVec3, b: DVec3, h: f64) -> f64 {
    (grad_mag(actuator, p + b * h) - grad_mag(actuator, p - b * h)).dot(a) / (2.0 * h)
}

fn sym_eigenvalues(h: [[f64; 2]; 2]) -> [f64; 2] {
    let m = 0.5 * (h[0][0] + h[1][1]);
    let d = (0.25 * (h[0][0] - h[1][1]).powi(2) + h[0][1] * h[0][1]).sqrt();
    [m - d, m + d]
}

/// Refines a local maximum of |B| in `plane` from the start (s, t) by Newton's method;
/// `length_scale` (m) sets the difference step and the step limit. `None` if it does not
/// converge to a maximum.
pub fn refine_convergence_point(
    actuator: &Actuator,
    plane: &Plane,
    start: [f64; 2],
    length_scale: f64,
) -> Option<ConvergencePoint> {
    let h = 1e-4 * length_scale;
    let max_step = 0.1 * length_scale;
    let [mut s, mut t] = start;
    for _ in 0..100 {
        let p = plane.point(s, t);
        let g = grad2(actuator, plane, s, t);
        let huu = second_derivative(actuator, p, plane.u, plane.u, h);
        let hvv = second_derivative(actuator, p, plane.v, plane.v, h);
        let huv = 0.5
            * (second_derivative(actuator, p, plane.u, plane.v, h)
                + second_derivative(actuator, p, plane.v, plane.u, h));
        let det = huu * hvv - huv * huv;
        // Newton step where the Hessian is negative definite, else a gradient-ascent step.
        let (mut ds, mut dt) = if huu < 0.0 && det > 0.0 {
            (
                -(hvv * g[0] - huv * g[1]) / det,
                -(-huv * g[0] + huu * g[1]) / det,
            )
        } else {
            let gn = (g[0] * g[0] + g[1] * g[1]).sqrt();
            if gn == 0.0 {
                return None;
            }
            (
                0.01 * length_scale * g[0] / gn,
                0.01 * length_scale * g[1] / gn,
            )
        };
        let len = (ds * ds + dt * dt).sqrt();
        if len > max_step {
            ds *= max_step / len;
            dt *= max_step / len;
        }
        s += ds;
        t += dt;
        if len < 1e-12 * length_scale {
            break;
        }
    }
    let p = plane.point(s, t);
    let field = actuator.field(p);
    if !field.is_finite() {
        return None;
    }
    let huu = second_derivative(actuator, p, plane.u, plane.u, h);
    let hvv = second_derivative(actuator, p, plane.v, plane.v, h);
    let huv = 0.5
        * (second_derivative(actuator, p, plane.u, plane.v, h)
            + second_derivative(actuator, p, plane.v, plane.u, h));
    let hessian = [[huu, huv], [huv, hvv]];
    let eig = sym_eigenvalues(hessian);
    if eig[1] >= 0.0 {
        return None;
    }
    let n = plane.normal();
    let g = grad2(actuator, plane, s, t);
    Some(ConvergencePoint {
        position: p,
        plane_coords: [s, t],
        b_magnitude: field.magnitude(),
        hessian,
        hessian_eigenvalues: eig,
        curvature_across: second_derivative(actuator, p, n, n, h),
        gradient_residual: (g[0] * g[0] + g[1] * g[1]).sqrt(),
    })
}

/// The `n x n` scan nodes of the region (i fastest), corners included.
pub fn scan_points(plane: &Plane, s_range: [f64; 2], t_range: [f64; 2], n: usize) -> Vec<DVec3> {
    let n = n.max(3);
    let ds = (s_range[1] - s_range[0]) / (n - 1) as f64;
    let dt = (t_range[1] - t_range[0]) / (n - 1) as f64;
    (0..n * n)
        .map(|k| {
            plane.point(
                s_range[0] + (k % n) as f64 * ds,
                t_range[0] + (k / n) as f64 * dt,
            )
        })
        .collect()
}

/// All local maxima of |B| in the region `s_range x t_range` of `plane`: a scan on an
/// `n x n` grid (f64, all cores), then [`refine_convergence_point`] from every grid maximum.
/// Points inside magnets are skipped; maxima that refine outside the region are dropped.
pub fn find_convergence_points(
    actuator: &Actuator,
    plane: &Plane,
    s_range: [f64; 2],
    t_range: [f64; 2],
    n: usize,
) -> Vec<ConvergencePoint> {
    let n = n.max(3);
    let mags: Vec<f64> = scan_points(plane, s_range, t_range, n)
        .into_par_iter()
        .map(|p| {
            if actuator.contains(p) {
                f64::NAN
            } else {
                actuator.field(p).magnitude()
            }
        })
        .collect();
    refine_scan(actuator, plane, s_range, t_range, n, &mags)
}

/// The maxima of a scan of |B| at [`scan_points`] (NaN = skipped), each refined in f64 with
/// [`refine_convergence_point`]; the scan may come from any engine (the GPU's float32 values
/// only choose the starting points).
pub fn refine_scan(
    actuator: &Actuator,
    plane: &Plane,
    s_range: [f64; 2],
    t_range: [f64; 2],
    n: usize,
    mags: &[f64],
) -> Vec<ConvergencePoint> {
    let n = n.max(3);
    assert_eq!(mags.len(), n * n, "scan size");
    let ds = (s_range[1] - s_range[0]) / (n - 1) as f64;
    let dt = (t_range[1] - t_range[0]) / (n - 1) as f64;
    refine_grid_maxima(
        actuator,
        plane,
        (s_range, t_range),
        (n, n),
        |i, j| [s_range[0] + i as f64 * ds, t_range[0] + j as f64 * dt],
        mags,
    )
}

/// The maxima of |B| sampled on any `nu x nv` grid of the region `s_range x t_range` of
/// `plane` (`mags[j * nu + i]` at plane coordinates `coords(i, j)`, NaN = skipped, e.g. inside
/// a magnet): every sample above its eight neighbours starts [`refine_convergence_point`] in
/// f64; maxima refined outside the region, and duplicates, are dropped; sorted by |B|,
/// largest first. A field map's own |B| serves (`magswarm field`'s figure): the samples only
/// choose the starting points, so float32 values give the f64 points.
pub fn refine_grid_maxima(
    actuator: &Actuator,
    plane: &Plane,
    (s_range, t_range): ([f64; 2], [f64; 2]),
    (nu, nv): (usize, usize),
    coords: impl Fn(usize, usize) -> [f64; 2],
    mags: &[f64],
) -> Vec<ConvergencePoint> {
    assert_eq!(mags.len(), nu * nv, "grid size");
    let at = |i: usize, j: usize| mags[j * nu + i];
    let scale = (s_range[1] - s_range[0])
        .abs()
        .max((t_range[1] - t_range[0]).abs());
    let mut found: Vec<ConvergencePoint> = Vec::new();
    for j in 1..nv.saturating_sub(1) {
        for i in 1..nu.saturating_sub(1) {
            let c = at(i, j);
            if !c.is_finite() {
                continue;
            }
            // Above every neighbour; a tie (float32 |B| is flat to its last bit within a few
            // samples of a shallow maximum) counts for the first sample in memory order, so
            // a plateau still starts a refinement.
            let is_max = (-1i32..=1).all(|dj| {
                (-1i32..=1).all(|di| {
                    let n = at((i as i32 + di) as usize, (j as i32 + dj) as usize);
                    (di == 0 && dj == 0) || n < c || (n == c && (dj, di) > (0, 0))
                })
            });
            if !is_max {
                continue;
            }
            let start = coords(i, j);
            let Some(cp) = refine_convergence_point(actuator, plane, start, scale) else {
                continue;
            };
            let [s, t] = cp.plane_coords;
            let inside = s >= s_range[0].min(s_range[1])
                && s <= s_range[0].max(s_range[1])
                && t >= t_range[0].min(t_range[1])
                && t <= t_range[0].max(t_range[1]);
            let duplicate = found
                .iter()
                .any(|f| (f.position - cp.position).length() < 1e-6 * scale);
            if inside && !duplicate {
                found.push(cp);
            }
        }
    }
    found.sort_by(|a, b| b.b_magnitude.total_cmp(&a.b_magnitude));
    found
}

//! The f64 reference's far field: beyond [`f64_switch_distance`] a cuboid's field is the sum of
//! point dipoles on a Gauss-Legendre tensor grid, with orders chosen so that the rule's
//! truncation stays below [`F64_TARGET`].
//!
//! Why: the closed form's corner terms cancel, so in f64 its relative error grows like
//! eps d^3 / V: measured against an 80-digit evaluation (`tests/fixtures/mpmath_far_field.json`),
//! up to 3e-11 at 5-20 sizes, 1.5e-9 at 20-100, 8e-6 at 100-1000 and of order one beyond 1e4
//! sizes (docs/physics.md has the table). The dipole sum has no cancellation; an
//! N-point rule per axis errs by about `C_N (h/d)^(2N)` ([`super::far_field::gl_error_estimate`]
//! generalised to any N here), so a few nodes per axis reach 1e-14 far out: order 6 per axis
//! at the switch of a cube (8.2 edges), 4 at 20 sizes, 2 beyond about 1e3, 1 (one dipole)
//! beyond about 1e7 sizes.
//!
//! The GPU path's float32 far field (`super::far_field`) uses the same rule with a coarser
//! target and a nearer switch; this module is for the f64 reference only.

use std::sync::OnceLock;

use glam::DVec3;

use super::cuboid::cuboid_field_local;
use super::far_field::far_field_local_with;
use super::sample::FieldSample;

/// The closed form's measured error model in f64: relative error of B and of the Jacobian
/// at most about `K eps d^3 / V` at distance `d` from the centre of a magnet of volume `V`
/// (the corner terms cancel to that order; fitted over 120 random magnets from 1.2 to 1e7
/// sizes against 80-digit values: K <= 3.9). Twice the fitted value, for margin.
pub const CLOSED_FORM_ERROR_K: f64 = 8.0;

/// The closed form is used while its modelled error stays below this (with the fitted K the
/// measured error at the switch is below 5e-13).
pub const CLOSED_FORM_TARGET: f64 = 1e-12;

/// Target of the dipole rule's truncation estimate (relative, per axis).
pub const F64_TARGET: f64 = 1e-14;

/// Highest Gauss-Legendre order the f64 reference uses.
pub const F64_MAX_ORDER: usize = 12;

/// The distance from a magnet's centre (m) beyond which the f64 reference uses the dipole
/// sum: where the closed form's modelled error reaches [`CLOSED_FORM_TARGET`] (8.2 V^(1/3):
/// 8.2 edges for a cube, 6.5 largest edges (13 cm) for the paper's 20 x 20 x 10 mm magnets, so
/// that field maps of the default actuator stay on the closed form), and at least 2 largest
/// edges (the rule converges only outside the node cloud).
pub fn f64_switch_distance(dimension: DVec3) -> f64 {
    switch_volume(dimension)
        .cbrt()
        .max(2.0 * dimension.max_element())
}

/// `(CLOSED_FORM_TARGET / (K eps)) V`: the cube of the closed form's reach, m^3.
fn switch_volume(dimension: DVec3) -> f64 {
    CLOSED_FORM_TARGET / (CLOSED_FORM_ERROR_K * f64::EPSILON)
        * (dimension.x * dimension.y * dimension.z)
}

/// Whether local point `q` lies beyond [`f64_switch_distance`], without a square or cube root
/// (this test runs for every magnet and point).
fn beyond_switch(dimension: DVec3, q: DVec3) -> bool {
    let d2 = q.length_squared();
    let c = switch_volume(dimension);
    let e = dimension.max_element();
    d2 * d2 * d2 > c * c && d2 > 4.0 * e * e
}

/// Gauss-Legendre nodes and weights on [-1, 1] of order `n` (1..=[`F64_MAX_ORDER`]), from
/// Newton's iteration on the Legendre polynomial (converged to rounding).
pub fn gauss_legendre(n: usize) -> (&'static [f64], &'static [f64]) {
    static TABLE: OnceLock<Vec<(Vec<f64>, Vec<f64>)>> = OnceLock::new();
    let t = TABLE.get_or_init(|| (1..=F64_MAX_ORDER).map(gauss_legendre_rule).collect());
    let (x, w) = &t[n.clamp(1, F64_MAX_ORDER) - 1];
    (x, w)
}

fn gauss_legendre_rule(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    let nf = n as f64;
    for i in 0..n.div_ceil(2) {
        // Tricomi's initial guess, then Newton on P_n.
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let kf = k as f64;
                let p2 = ((2.0 * kf - 1.0) * z * p1 - (kf - 1.0) * p0) / kf;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 1 { z } else { p1 };
            let pm = if n == 1 { 1.0 } else { p0 };
            dp = nf * (z * pn - pm) / (z * z - 1.0);
            let dz = pn / dp;
            z -= dz;
            if dz.abs() < 1e-17 {
                break;
            }
        }
        if n == 1 {
            z = 0.0;
            dp = 1.0;
        }
        x[i] = -z;
        x[n - 1 - i] = z;
        let wi = 2.0 / ((1.0 - z * z) * dp * dp);
        w[i] = wi;
        w[n - 1 - i] = wi;
    }
    if n % 2 == 1 {
        x[n / 2] = 0.0;
    }
    (x, w)
}

/// `C_N` of the Gauss-Legendre remainder for the dipole kernel `(d - h x)^-3` relative to its
/// integral: `2^(2N+1) (N!)^4 (2N+2)! / (4 (2N+1) ((2N)!)^3)` (2, 1.33, 0.64, ... for
/// N = 1, 2, 3: the constants of [`super::far_field::gl_error_estimate`]).
fn remainder_constant(n: usize) -> f64 {
    let fact = |k: usize| (1..=k).map(|i| i as f64).product::<f64>();
    let nf = n as f64;
    2f64.powf(2.0 * nf + 1.0) * fact(n).powi(4) * fact(2 * n + 2)
        / (4.0 * (2.0 * nf + 1.0) * fact(2 * n).powi(3))
}

/// The smallest order whose estimate for the Jacobian (the kernel's extra factor (2N+3)/3)
/// is below [`F64_TARGET`] on an axis of half-size `half` at distance `distance`; None if
/// even [`F64_MAX_ORDER`] does not reach it (a long magnet seen from near its end).
pub fn f64_order(half: f64, distance: f64) -> Option<usize> {
    let ratio = half / distance;
    (1..=F64_MAX_ORDER).find(|&n| {
        remainder_constant(n) * (2.0 * n as f64 + 3.0) / 3.0 * ratio.powi(2 * n as i32)
            <= F64_TARGET
    })
}

/// B and the Jacobian of a cuboid at local point `q` in f64: the closed form within
/// [`f64_switch_distance`] of the centre, the dipole sum beyond (once its orders reach the
/// target; until then, for long magnets, the closed form). The switch is continuous to the
/// accuracy of both sides (about 1e-13 relative, tested).
pub fn cuboid_field_reference_local(
    dimension: DVec3,
    polarization: DVec3,
    q: DVec3,
) -> FieldSample {
    let closed = || cuboid_field_local(dimension, polarization, q);
    // NaN distances (non-finite input) fail the test and take the closed form, which reports
    // them as NaN.
    if !beyond_switch(dimension, q) {
        return closed();
    }
    let d = q.length();
    let h = 0.5 * dimension;
    let (Some(ox), Some(oy), Some(oz)) = (f64_order(h.x, d), f64_order(h.y, d), f64_order(h.z, d))
    else {
        return closed();
    };
    let orders = [ox, oy, oz];
    far_field_local_with(
        dimension,
        polarization,
        q,
        [
            gauss_legendre(orders[0]),
            gauss_legendre(orders[1]),
            gauss_legendre(orders[2]),
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::far_field::{GL_MAX_ORDER, GL_NODES, GL_WEIGHTS};

    #[test]
    fn computed_rules_match_the_tabulated_ones_and_integrate_polynomials() {
        for n in 1..=GL_MAX_ORDER as usize {
            let s = n * (n - 1) / 2;
            let (x, w) = gauss_legendre(n);
            for i in 0..n {
                assert!((x[i] - GL_NODES[s + i]).abs() < 1e-15, "order {n} node {i}");
                assert!(
                    (w[i] - GL_WEIGHTS[s + i]).abs() < 1e-15,
                    "order {n} weight {i}"
                );
            }
        }
        for n in 1..=F64_MAX_ORDER {
            let (x, w) = gauss_legendre(n);
            for deg in 0..2 * n {
                let q: f64 = (0..n).map(|i| w[i] * x[i].powi(deg as i32)).sum();
                let exact = if deg % 2 == 1 {
                    0.0
                } else {
                    2.0 / (deg as f64 + 1.0)
                };
                assert!((q - exact).abs() < 1e-14, "order {n} degree {deg}: {q}");
            }
        }
    }

    #[test]
    fn remainder_constants_match_the_float32_table() {
        // The float32 table's values are rounded estimates (within 4 %); the formula is exact.
        for (n, c) in [
            (1, 2.0),
            (2, 1.333),
            (3, 0.643),
            (4, 0.258),
            (5, 0.0974),
            (6, 0.0323),
        ] {
            assert!((remainder_constant(n) / c - 1.0).abs() < 0.05, "N = {n}");
        }
    }
}

//! Interpolation of a magnet's field along a row of 64 evenly spaced points (the rows of
//! field-map grids) from its values at Chebyshev nodes: the field is smooth on the scale of a
//! row far from the magnet, so 8 evaluations stand in for 64. This f64 code is the CPU twin of
//! `interp_nodes_main` and `interp_apply_main` in shaders/field.wgsl, and holds the error
//! bound by which the plan decides where interpolation is allowed.

use glam::{DMat3, DVec3};

use super::far_field::{field_by_mode, FieldMode};
use super::magnet::CuboidMagnet;
use super::sample::FieldSample;

/// Chebyshev nodes along a group's segment.
pub const INTERP_NODES: usize = 8;

/// Points in a group (the field kernel's workgroup size).
pub const GROUP_POINTS: usize = 64;

/// The interpolation's error target (relative to |B| and |J|), far below the far field's own
/// tolerance of 1e-5.
pub const INTERP_TARGET: f64 = 1e-7;

/// Chebyshev points of the first kind on [-1, 1], `cos((2k + 1) pi / (2 S))`.
/// Keep in sync with `CHEB_X` in shaders/field.wgsl.
pub fn chebyshev_nodes() -> [f64; INTERP_NODES] {
    std::array::from_fn(|k| {
        ((2 * k + 1) as f64 * std::f64::consts::PI / (2 * INTERP_NODES) as f64).cos()
    })
}

/// `1 / prod_{j != k} (x_k - x_j)` for the nodes of [`chebyshev_nodes`] (Lagrange
/// denominators). Keep in sync with `CHEB_INV_DEN` in shaders/field.wgsl.
pub fn chebyshev_inv_denominators() -> [f64; INTERP_NODES] {
    let x = chebyshev_nodes();
    std::array::from_fn(|k| {
        1.0 / (0..INTERP_NODES)
            .filter(|&j| j != k)
            .map(|j| x[k] - x[j])
            .product::<f64>()
    })
}

/// Lagrange weights of the Chebyshev nodes at `x` in [-1, 1].
pub fn lagrange_weights(x: f64) -> [f64; INTERP_NODES] {
    let nodes = chebyshev_nodes();
    let inv = chebyshev_inv_denominators();
    std::array::from_fn(|k| {
        (0..INTERP_NODES)
            .filter(|&j| j != k)
            .map(|j| x - nodes[j])
            .product::<f64>()
            * inv[k]
    })
}

/// Whether the field of `magnet` may be interpolated along a segment of half-length
/// `half_length` (m) centred at `centre`. The field is analytic outside the magnet's
/// circumscribed sphere; with D the distance from the centre to that sphere, a singularity at
/// distance D bounds the Bernstein ellipse parameter by `r = D/L + sqrt((D/L)^2 - 1)`. On the
/// ellipse of half that parameter, rho = r/2, the field is at most ~16 times its size on the
/// segment (|J| ~ distance^-4 at half the distance), and Chebyshev interpolation in S nodes
/// errs by at most `4 M rho^-S / (rho - 1)` (Trefethen, Approximation Theory and
/// Approximation Practice, Thm. 8.2), which must be below [`INTERP_TARGET`].
pub fn interp_allowed(magnet: &CuboidMagnet, centre: DVec3, half_length: f64) -> bool {
    let d = (centre - magnet.position).length() - 0.5 * magnet.dimension.length();
    if half_length <= 0.0 || d <= half_length {
        return false;
    }
    let q = d / half_length;
    let rho = 0.5 * (q + (q * q - 1.0).sqrt());
    if rho <= 1.0 {
        return false;
    }
    4.0 * 16.0 * rho.powi(-(INTERP_NODES as i32)) / (rho - 1.0) <= INTERP_TARGET
}

/// The interpolated field at point `i` (0..64) of the evenly spaced segment from `p0` to `p1`
/// (parent frame): the field by `node_mode` (the closed form, or the dipole sum) at the
/// Chebyshev nodes of the segment, interpolated (the CPU twin of interp_nodes_main and
/// interp_apply_main in shaders/field.wgsl).
pub fn interp_field(
    magnet: &CuboidMagnet,
    p0: DVec3,
    p1: DVec3,
    node_mode: FieldMode,
    i: usize,
) -> FieldSample {
    let nodes = chebyshev_nodes();
    let x = 2.0 * i as f64 / (GROUP_POINTS - 1) as f64 - 1.0;
    let w = lagrange_weights(x);
    let mut out = FieldSample {
        b: DVec3::ZERO,
        jacobian: DMat3::ZERO,
    };
    for (k, xk) in nodes.iter().enumerate() {
        let p = p0 + (p1 - p0) * (0.5 * (xk + 1.0));
        let f = field_by_mode(magnet, p, node_mode);
        out.b += f.b * w[k];
        out.jacobian += f.jacobian * w[k];
    }
    out
}

/// Whether the points of a group lie evenly spaced on a segment (to 1e-6 of its length):
/// rows of field-map grids do.
pub fn evenly_spaced_segment(group: &[DVec3]) -> bool {
    if group.len() != GROUP_POINTS {
        return false;
    }
    let (p0, p1) = (group[0], group[GROUP_POINTS - 1]);
    let len = (p1 - p0).length();
    if len <= 0.0 {
        return false;
    }
    let tol = 1e-6 * len;
    group.iter().enumerate().all(|(i, p)| {
        let expected = p0 + (p1 - p0) * (i as f64 / (GROUP_POINTS - 1) as f64);
        (*p - expected).length() <= tol
    })
}

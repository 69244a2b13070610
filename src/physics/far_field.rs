//! Far field of a cuboid as a sum of point dipoles on Gauss-Legendre nodes, and the plan that
//! chooses, per magnet and group of points, between it and the closed form.
//!
//! Why: in float32 the closed form loses digits like eps * (distance/size)^3 to the cancellation
//! of its corner terms (docs/gpu.md: about 2e-4 at 10 sizes, 0.2 at 100), while a sum of dipole
//! fields has no such cancellation. The box's field is the volume integral of a dipole density
//! J/mu0; an N-point Gauss-Legendre rule per axis has a relative error of about
//! (h_k / d)^(2N) on an axis of half-size h_k at distance d from the centre (the integrand's
//! Taylor series in h/d; measured: 27 nodes give 1.4e-4 at 2 sizes, 1.2e-6 at 5 sizes). The
//! order is chosen per axis from the Gauss-Legendre remainder (see [`gl_error_estimate`]) so
//! that the estimate for the Jacobian, the larger of the two, stays below [`GL_TARGET`].
//!
//! This f64 code is the CPU twin of the far-field part of `shaders/cuboid.wgsl`.

use glam::{DMat3, DVec3};

use super::constants::INV_4PI;
use super::cuboid::cuboid_field_local;
use super::magnet::CuboidMagnet;
use super::sample::FieldSample;

/// Points closer than this many magnet sizes (largest edge) to a magnet's centre use the
/// closed form; farther points use the dipole sum.
pub const NEAR_SWITCH_SIZES: f64 = 2.0;

/// Target of the per-axis truncation estimate of the Jacobian when choosing the order: a tenth
/// of the GPU path's Jacobian tolerance beyond the switch (1e-4), which leaves B (whose
/// estimate is 3/(2N+3) of it per axis) below 1e-5 summed over the three axes.
pub const GL_TARGET: f64 = 1e-5;

/// Highest Gauss-Legendre order available (here and in the shader).
pub const GL_MAX_ORDER: u32 = 6;

/// Gauss-Legendre nodes on [-1, 1] for orders 1..=6, concatenated (order n starts at
/// n (n - 1) / 2). Keep in sync with `GL_NODES` in shaders/cuboid.wgsl.
#[allow(clippy::excessive_precision)] // the tabulated digits, rounded by the compiler
pub const GL_NODES: [f64; 21] = [
    0.0,
    -0.577_350_269_189_625_8,
    0.577_350_269_189_625_8,
    -0.774_596_669_241_483_4,
    0.0,
    0.774_596_669_241_483_4,
    -0.861_136_311_594_052_6,
    -0.339_981_043_584_856_3,
    0.339_981_043_584_856_3,
    0.861_136_311_594_052_6,
    -0.906_179_845_938_664,
    -0.538_469_310_105_683_1,
    0.0,
    0.538_469_310_105_683_1,
    0.906_179_845_938_664,
    -0.932_469_514_203_152_1,
    -0.661_209_386_466_264_5,
    -0.238_619_186_083_196_9,
    0.238_619_186_083_196_9,
    0.661_209_386_466_264_5,
    0.932_469_514_203_152_1,
];

/// Gauss-Legendre weights matching [`GL_NODES`] (each order's weights sum to 2).
#[allow(clippy::excessive_precision)]
pub const GL_WEIGHTS: [f64; 21] = [
    2.0,
    1.0,
    1.0,
    0.555_555_555_555_555_6,
    0.888_888_888_888_888_8,
    0.555_555_555_555_555_6,
    0.347_854_845_137_453_8,
    0.652_145_154_862_546_1,
    0.652_145_154_862_546_1,
    0.347_854_845_137_453_8,
    0.236_926_885_056_189_1,
    0.478_628_670_499_366_5,
    0.568_888_888_888_888_9,
    0.478_628_670_499_366_5,
    0.236_926_885_056_189_1,
    0.171_324_492_379_170_4,
    0.360_761_573_048_138_6,
    0.467_913_934_572_691,
    0.467_913_934_572_691,
    0.360_761_573_048_138_6,
    0.171_324_492_379_170_4,
];

/// Relative truncation error of an N-point Gauss-Legendre rule along one axis of half-size
/// `h` at distance `d`, for the Jacobian. The remainder of the rule is
/// `2^(2N+1) (N!)^4 / ((2N+1) ((2N)!)^3) f^(2N)`; for the dipole kernel `(d - h x)^-3` of B,
/// relative to its integral, that is `C_N (h/d)^(2N)` with `C_N` = 2, 1.33, 0.64, 0.26, 0.097,
/// 0.032 for N = 1..6, and the Jacobian's kernel `(d - h x)^-4` adds a factor `(2N+3)/3`.
pub fn gl_error_estimate(n: u32, ratio: f64) -> f64 {
    const C: [f64; 6] = [2.0, 1.333, 0.643, 0.258, 0.0974, 0.0323];
    let n = n.clamp(1, GL_MAX_ORDER);
    C[n as usize - 1] * (2.0 * n as f64 + 3.0) / 3.0 * ratio.powi(2 * n as i32)
}

/// The smallest order N (1..=6) whose [`gl_error_estimate`] is at most [`GL_TARGET`].
pub fn gl_order(half: f64, distance: f64) -> u32 {
    smallest_order(half, distance, GL_TARGET).unwrap_or(GL_MAX_ORDER)
}

/// The smallest order N (1..=[`GL_MAX_ORDER`]) whose [`gl_error_estimate`] along an axis of
/// half-size `half` at `distance` is at most `target`; None where none is.
fn smallest_order(half: f64, distance: f64, target: f64) -> Option<u32> {
    let ratio = half / distance;
    (1..=GL_MAX_ORDER).find(|&n| gl_error_estimate(n, ratio) <= target)
}

/// Target of the truncation estimate for the dipole sums at interpolation nodes (rows and tiles
/// of grids): a quarter of [`GL_TARGET`]. A node's truncation error passes into the
/// interpolant, to which the interpolation ([`super::interp::INTERP_TARGET`]) and the float32
/// rounding of the nodes and the weights, amplified up to the Lebesgue constant (2.4 for 8
/// nodes, 2.8 for 16), add; at [`GL_TARGET`] itself B's truncation alone may approach the GPU
/// path's 1e-5 beyond the switch, and 5 of 40 random seeds of
/// `gpu_field_on_long_grid_rows_with_16_nodes` exceeded it by 0.7-4.9 % (docs/gpu.md,
/// "Interpolation nodes take a quarter of the target").
pub const NODE_GL_TARGET: f64 = GL_TARGET / 4.0;

/// Orders per local axis for interpolation nodes at least `distance` (m) from the magnet's
/// centre: the smallest meeting [`NODE_GL_TARGET`] on every axis; None where
/// [`GL_MAX_ORDER`] does not (the points are then evaluated directly).
pub fn gl_node_orders(magnet: &CuboidMagnet, distance: f64) -> Option<[u32; 3]> {
    let h = 0.5 * magnet.dimension;
    let order = |half: f64| smallest_order(half, distance, NODE_GL_TARGET);
    Some([order(h.x)?, order(h.y)?, order(h.z)?])
}

/// Orders per local axis for points at least `distance` (m) from the magnet's centre.
pub fn gl_orders(magnet: &CuboidMagnet, distance: f64) -> [u32; 3] {
    let h = 0.5 * magnet.dimension;
    [
        gl_order(h.x, distance),
        gl_order(h.y, distance),
        gl_order(h.z, distance),
    ]
}

/// The dipole-sum field at local point `q` of a cuboid (local frame), orders `n` per axis.
/// Valid outside the node cloud only (callers use it beyond [`NEAR_SWITCH_SIZES`]).
pub fn far_field_local(
    dimension: DVec3,
    polarization: DVec3,
    q: DVec3,
    n: [u32; 3],
) -> FieldSample {
    let rule = |o: u32| {
        let s = (o * (o - 1) / 2) as usize;
        (&GL_NODES[s..s + o as usize], &GL_WEIGHTS[s..s + o as usize])
    };
    far_field_local_with(
        dimension,
        polarization,
        q,
        [rule(n[0]), rule(n[1]), rule(n[2])],
    )
}

/// The dipole-sum field at local point `q` of a cuboid, with a Gauss-Legendre rule (nodes on
/// [-1, 1], weights summing to 2) per local axis.
pub fn far_field_local_with(
    dimension: DVec3,
    polarization: DVec3,
    q: DVec3,
    rules: [(&[f64], &[f64]); 3],
) -> FieldSample {
    let h = 0.5 * dimension;
    let scale = dimension.x * dimension.y * dimension.z * INV_4PI / 8.0;
    let mut b = DVec3::ZERO;
    let mut jac = DMat3::ZERO;
    let [(nx, wx), (ny, wy), (nz, wz)] = rules;
    for (&xi, &wi) in nx.iter().zip(wx) {
        for (&yj, &wj) in ny.iter().zip(wy) {
            for (&zk, &wk) in nz.iter().zip(wz) {
                let r = q - h * DVec3::new(xi, yj, zk);
                let w = scale * wi * wj * wk;
                let r2 = r.length_squared();
                let inv_r = 1.0 / r2.sqrt();
                let inv_r3 = inv_r * inv_r * inv_r;
                let inv_r5 = inv_r3 * inv_r * inv_r;
                let jr = polarization.dot(r);
                b += w * (3.0 * jr * inv_r5 * r - polarization * inv_r3);
                let c = 3.0 * w * inv_r5;
                for kk in 0..3 {
                    let mut e = DVec3::ZERO;
                    e[kk] = 1.0;
                    let col = c
                        * (polarization * r[kk] + r * polarization[kk] + jr * e
                            - 5.0 * jr * r[kk] / r2 * r);
                    *jac.col_mut(kk) += col;
                }
            }
        }
    }
    FieldSample { b, jacobian: jac }
}

/// How the field of one magnet is evaluated for a group of points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldMode {
    /// Every point is nearer than the switch: closed form.
    Near,
    /// Every point is beyond the switch: dipole sum of these orders.
    Far([u32; 3]),
    /// Both kinds of point: each point picks by its own distance.
    Mixed([u32; 3]),
    /// Every point is beyond the switch and the group is an evenly spaced segment: the dipole
    /// sum of these orders at the Chebyshev nodes of the segment, interpolated
    /// ([`super::interp::interp_field`]; only the GPU plan chooses it, per group).
    FarInterp([u32; 3]),
    /// Every point is nearer than the switch, and the group is an evenly spaced segment far
    /// enough from the magnet ([`super::interp::interp_allowed`]): the closed form at the nodes,
    /// interpolated.
    NearInterp,
}

/// The mode for a group of points inside the ball (`centre`, `radius`), m.
pub fn plan_for_ball(magnet: &CuboidMagnet, centre: DVec3, radius: f64) -> FieldMode {
    let switch = NEAR_SWITCH_SIZES * magnet.size();
    let d = (centre - magnet.position).length();
    if d + radius < switch {
        FieldMode::Near
    } else if d - radius > switch {
        FieldMode::Far(gl_orders(magnet, d - radius))
    } else {
        FieldMode::Mixed(gl_orders(magnet, switch))
    }
}

/// One magnet's field at `p` (parent frame) by the given mode: the CPU twin of the shader.
pub fn field_by_mode(magnet: &CuboidMagnet, p: DVec3, mode: FieldMode) -> FieldSample {
    let q = magnet.to_local(p);
    let near = |q| cuboid_field_local(magnet.dimension, magnet.polarization, q);
    let far = |q, n| far_field_local(magnet.dimension, magnet.polarization, q, n);
    let local = match mode {
        FieldMode::Near | FieldMode::NearInterp => near(q),
        FieldMode::Far(n) | FieldMode::FarInterp(n) => far(q, n),
        FieldMode::Mixed(n) => {
            if q.length() < NEAR_SWITCH_SIZES * magnet.size() {
                near(q)
            } else {
                far(q, n)
            }
        }
    };
    local.rotated(DMat3::from_quat(magnet.orientation))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_tables_integrate_polynomials() {
        for n in 1..=GL_MAX_ORDER {
            let s = (n * (n - 1) / 2) as usize;
            for deg in 0..2 * n {
                let q: f64 = (0..n as usize)
                    .map(|i| GL_WEIGHTS[s + i] * GL_NODES[s + i].powi(deg as i32))
                    .sum();
                let exact = if deg % 2 == 1 {
                    0.0
                } else {
                    2.0 / (deg as f64 + 1.0)
                };
                assert!(
                    (q - exact).abs() < 1e-14,
                    "order {n} degree {deg}: {q} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn orders_follow_the_estimate() {
        // The default magnets (half-sizes 10, 10, 5 mm) at the switch, 4 cm: orders 5, 5, 3.
        assert_eq!(gl_order(0.01, 0.04), 5);
        assert_eq!(gl_order(0.005, 0.04), 3);
        assert_eq!(gl_order(0.01, 1.0), 2);
        assert_eq!(gl_order(0.01, 10.0), 1);
    }

    #[test]
    fn node_orders_meet_a_quarter_of_the_target_and_are_never_below_the_points_orders() {
        let magnet = CuboidMagnet::axis_aligned(
            DVec3::new(0.02, 0.02, 0.01),
            DVec3::new(0.0, 0.0, 1.2),
            DVec3::ZERO,
        );
        let mut raised = 0;
        for step in 0..400 {
            let distance = 0.012 * 1.01f64.powi(step);
            let points = gl_orders(&magnet, distance);
            let Some(nodes) = gl_node_orders(&magnet, distance) else {
                // Only where the largest order cannot reach the nodes' target.
                assert!(gl_error_estimate(GL_MAX_ORDER, 0.01 / distance) > NODE_GL_TARGET);
                continue;
            };
            for k in 0..3 {
                let half = 0.5 * magnet.dimension[k];
                assert!(gl_error_estimate(nodes[k], half / distance) <= NODE_GL_TARGET);
                assert!(nodes[k] >= points[k], "axis {k} at {distance} m");
                if nodes[k] > 1 {
                    // The smallest such order: one fewer misses the nodes' target.
                    assert!(gl_error_estimate(nodes[k] - 1, half / distance) > NODE_GL_TARGET);
                }
                raised += (nodes[k] > points[k]) as u32;
            }
        }
        assert!(raised > 0, "a quarter of the target raises some orders");
    }
}

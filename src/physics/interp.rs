//! Interpolation of a magnet's field along a row of 64 evenly spaced points (the rows of
//! field-map grids) from its values at Chebyshev nodes: the field is smooth on the scale of a
//! row far from the magnet, so 8 evaluations (16 on a long row) stand in for 64. This f64 code
//! is the CPU twin of `interp_nodes_main` and `interp_apply_main` in shaders/field.wgsl, and
//! holds the error bounds by which the plans decide where interpolation is allowed: along a
//! row, and over the boxes (tiles) of a swarm's workspace (`swarm::field_tiles`).

use glam::{DMat3, DVec3};

use super::far_field::{field_by_mode, FieldMode};
use super::magnet::CuboidMagnet;
use super::sample::FieldSample;

/// Chebyshev nodes along a group's segment (a row), and over each side of a tile of rows.
pub const INTERP_NODES: usize = 8;

/// Chebyshev nodes along a long row: where a row of 64 points is too long for
/// [`INTERP_NODES`] nodes at a magnet's distance (coarse grids: a row of a 256-wide slice of a
/// 4 cm box spans 1 cm, as long as the magnet is wide), 16 nodes meet the same error target
/// from about a third of the distance on (`line_error_bound`; docs/gpu.md, "Long rows: 16
/// nodes"), still a quarter of the 64 direct evaluations.
pub const LONG_ROW_NODES: usize = 16;

/// The node counts a row may be interpolated with, in the order the plan tries them.
pub const ROW_NODE_COUNTS: [usize; 2] = [INTERP_NODES, LONG_ROW_NODES];

/// Points in a group (the field kernel's workgroup size).
pub const GROUP_POINTS: usize = 64;

/// The interpolation's error target (relative to |B| and |J|): a tenth of the float32 far
/// field's own tolerance of 1e-5 (`far_field::GL_TARGET`), below the float32 path's measured
/// errors (1e-6 to 2e-5, gpu_field). The bounds below are conservative: measured
/// interpolation errors stay below 1e-9 where they allow 1e-6.
pub const INTERP_TARGET: f64 = 1e-6;

/// Chebyshev points of the first kind on [-1, 1], `cos((2k + 1) pi / (2 N))`.
pub fn chebyshev_points<const N: usize>() -> [f64; N] {
    std::array::from_fn(|k| ((2 * k + 1) as f64 * std::f64::consts::PI / (2 * N) as f64).cos())
}

/// `1 / prod_{j != k} (x_k - x_j)` for the points of [`chebyshev_points`] (Lagrange
/// denominators).
pub fn chebyshev_point_denominators<const N: usize>() -> [f64; N] {
    let x = chebyshev_points::<N>();
    std::array::from_fn(|k| {
        1.0 / (0..N)
            .filter(|&j| j != k)
            .map(|j| x[k] - x[j])
            .product::<f64>()
    })
}

/// Lagrange weights of the N Chebyshev points at `x` in [-1, 1], as products (no division
/// by `x - x_k`, so `x` may be a node).
pub fn lagrange_weights_of<const N: usize>(x: f64) -> [f64; N] {
    let nodes = chebyshev_points::<N>();
    let inv = chebyshev_point_denominators::<N>();
    std::array::from_fn(|k| {
        (0..N)
            .filter(|&j| j != k)
            .map(|j| x - nodes[j])
            .product::<f64>()
            * inv[k]
    })
}

/// The [`INTERP_NODES`] Chebyshev points of a row. Keep in sync with `CHEB_X` in
/// shaders/field.wgsl.
pub fn chebyshev_nodes() -> [f64; INTERP_NODES] {
    chebyshev_points::<INTERP_NODES>()
}

/// Lagrange denominators of [`chebyshev_nodes`]. Keep in sync with `CHEB_INV_DEN` in
/// shaders/field.wgsl.
pub fn chebyshev_inv_denominators() -> [f64; INTERP_NODES] {
    chebyshev_point_denominators::<INTERP_NODES>()
}

/// Lagrange weights of the row's Chebyshev nodes at `x` in [-1, 1].
pub fn lagrange_weights(x: f64) -> [f64; INTERP_NODES] {
    lagrange_weights_of::<INTERP_NODES>(x)
}

/// The [`LONG_ROW_NODES`] Chebyshev points of a long row. Keep in sync with `CHEB16_X` in
/// shaders/field.wgsl.
pub fn long_row_nodes() -> [f64; LONG_ROW_NODES] {
    chebyshev_points::<LONG_ROW_NODES>()
}

/// Lagrange denominators of [`long_row_nodes`]. Keep in sync with `CHEB16_INV_DEN` in
/// shaders/field.wgsl.
pub fn long_row_inv_denominators() -> [f64; LONG_ROW_NODES] {
    chebyshev_point_denominators::<LONG_ROW_NODES>()
}

/// A row's Chebyshev points and their Lagrange weights at `x` in [-1, 1], for `nodes` of
/// [`ROW_NODE_COUNTS`] (`None` for any other count).
pub fn row_nodes_and_weights(nodes: usize, x: f64) -> Option<(Vec<f64>, Vec<f64>)> {
    match nodes {
        INTERP_NODES => Some((chebyshev_nodes().to_vec(), lagrange_weights(x).to_vec())),
        LONG_ROW_NODES => Some((
            long_row_nodes().to_vec(),
            lagrange_weights_of::<LONG_ROW_NODES>(x).to_vec(),
        )),
        _ => None,
    }
}

/// How much a source's field can vary with direction at a fixed distance: a dipole's |B| by
/// 2 (sqrt(1 + 3 cos^2)), its |J| by sqrt(3). Part of the M of the bound.
pub const ANGULAR_SPREAD: f64 = 2.0;

/// Error bound (relative) of Chebyshev interpolation in `nodes` points along a segment of
/// half-length `half` (m) whose centre is `d` (m) from the magnet (its box) and whose points
/// lie at most `far` (m) from the magnet's centre.
///
/// The field is analytic outside the box (its sources, the pole densities of the faces, lie
/// in it): on the line of the segment, a source at distance s from the centre puts
/// singularities at complex positions of modulus s >= d, so the field is analytic inside the
/// Bernstein ellipse of parameter `r = d/L + sqrt((d/L)^2 - 1)` (L = half). On a smaller
/// ellipse rho = theta r, whose points reach `a = L (rho + 1/rho) / 2` from the centre, every
/// point is at least `delta = d - a` from every singularity, so the field there (|J| ~
/// distance^-4) is at most `M = 2 (far / delta)^4` times its value on the segment (which
/// falls no lower than at distance `far`, in its weakest direction: [`ANGULAR_SPREAD`]).
/// Chebyshev interpolation in S points (degree S - 1) then errs by at most
/// `4 M rho^-(S-1) / (rho - 1)` (Trefethen, Approximation Theory and Approximation Practice,
/// Thm. 8.2). The bound is smallest near theta = S / (S + 4) (minimising
/// (1 - theta)^-4 theta^-S), which is used. Infinite where the segment reaches the magnet.
pub fn line_error_bound(d: f64, half: f64, far: f64, nodes: usize) -> f64 {
    if half <= 0.0 || d <= half {
        return f64::INFINITY;
    }
    let q = d / half;
    let r = q + (q * q - 1.0).sqrt();
    let theta = nodes as f64 / (nodes as f64 + 4.0);
    let rho = theta * r;
    if rho <= 1.0 {
        return f64::INFINITY;
    }
    let delta = d - 0.5 * half * (rho + 1.0 / rho);
    if delta <= 0.0 {
        return f64::INFINITY;
    }
    let growth = ANGULAR_SPREAD * (far / delta).powi(4);
    4.0 * growth * rho.powi(1 - nodes as i32) / (rho - 1.0)
}

/// Upper bound of the Lebesgue constant of N Chebyshev points of the first kind,
/// `2/pi ln(N + 1) + 1` (Trefethen, ATAP, Thm. 15.2): how much one interpolation can amplify
/// the error of the values it is given.
pub fn lebesgue_bound(n: usize) -> f64 {
    2.0 / std::f64::consts::PI * ((n + 1) as f64).ln() + 1.0
}

/// Error bound (relative) of tensor-product Chebyshev interpolation of `magnet`'s field over
/// a box centred at `centre` with half extents `half` (m, along any three orthogonal axes)
/// and `nodes` points per axis (1: the box has no extent along that axis, and none is needed).
/// Interpolating axis by axis, `I_u I_v f - f = (I_u f - f) + I_u (I_v f - f)`: each term is a
/// 1-D interpolation along a line of the box, whose centre lies within the box's other half
/// extents `L_perp` of the box's centre, so its distance to the magnet is at least
/// `d - L_perp` ([`line_error_bound`]); each earlier axis multiplies the later terms by its
/// Lebesgue constant. Infinite where the bound does not apply.
pub fn box_error_bound(
    magnet: &CuboidMagnet,
    centre: DVec3,
    half: [f64; 3],
    nodes: [usize; 3],
) -> f64 {
    let r = (centre - magnet.position).length();
    let d = magnet.distance(centre);
    let far = r + half.iter().map(|h| h * h).sum::<f64>().sqrt();
    let mut total = 0.0;
    let mut lebesgue = 1.0;
    for k in 0..3 {
        if nodes[k] <= 1 {
            if half[k] > 0.0 {
                return f64::INFINITY;
            }
            continue;
        }
        let perp = (0..3)
            .filter(|&j| j != k)
            .map(|j| half[j] * half[j])
            .sum::<f64>()
            .sqrt();
        total += lebesgue * line_error_bound(d - perp, half[k], far, nodes[k]);
        lebesgue *= lebesgue_bound(nodes[k]);
    }
    total
}

/// Whether the field of `magnet` may be interpolated along a segment of half-length
/// `half_length` (m) centred at `centre` from `nodes` Chebyshev nodes: [`line_error_bound`]
/// at most [`INTERP_TARGET`].
pub fn interp_allowed(
    magnet: &CuboidMagnet,
    centre: DVec3,
    half_length: f64,
    nodes: usize,
) -> bool {
    let r = (centre - magnet.position).length();
    line_error_bound(magnet.distance(centre), half_length, r + half_length, nodes) <= INTERP_TARGET
}

/// Rows per tile at most: a tile is up to this many rows of a grid stacked at an even step
/// perpendicular to them, whose field is interpolated from [`INTERP_NODES`] x
/// [`INTERP_NODES`] Chebyshev nodes over the tile's rectangle instead of 8 nodes per row (a
/// 32-row tile: 64 node evaluations instead of 256; docs/gpu.md, "Tiles of rows"), or from
/// 16 x 8 where its rows are long (docs/gpu.md, "Long rows: 16 nodes").
pub const TILE_ROWS: usize = 32;

/// Rows a tile needs at least: with fewer its 64 nodes cost no less than its rows' own.
pub const TILE_MIN_ROWS: usize = INTERP_NODES + 1;

/// Whether the field of `magnet` may be interpolated over a tile (a rectangle of half sides
/// `half_u` along its rows and `half_v` across them, centred at `centre`) from tensor-product
/// Chebyshev nodes, `u_nodes` along the rows (one of [`ROW_NODE_COUNTS`]: 16 for long rows)
/// by [`INTERP_NODES`] across: [`box_error_bound`] at most [`INTERP_TARGET`].
pub fn tile_interp_allowed(
    magnet: &CuboidMagnet,
    centre: DVec3,
    half_u: f64,
    half_v: f64,
    u_nodes: usize,
) -> bool {
    box_error_bound(
        magnet,
        centre,
        [half_u, half_v, 0.0],
        [u_nodes, INTERP_NODES, 1],
    ) <= INTERP_TARGET
}

/// The field interpolated over a tile at point `i` (0..64) of its row `r` (0..`rows`): the
/// tile's rows run from `p0` to `p1` (its first row) and are stacked evenly up to the row
/// that starts at `q0`; the field by `node_mode` at the tensor-product Chebyshev nodes of the
/// rectangle (`u_nodes` along the rows, [`INTERP_NODES`] across), interpolated across the rows
/// to the row's own `row_nodes` nodes (the tile's interpolant along the row at them, where
/// they differ from its `u_nodes`) and then along the row: the CPU twin of `tile_nodes_main`,
/// `tile_expand_main` and `interp_apply_main` in shaders/field.wgsl. `None` for node counts
/// the kernel does not have (each one of [`ROW_NODE_COUNTS`], the row's no fewer than the
/// tile's).
#[allow(clippy::too_many_arguments)]
pub fn interp_tile_field(
    magnet: &CuboidMagnet,
    [p0, p1, q0]: [DVec3; 3],
    rows: usize,
    node_mode: FieldMode,
    u_nodes: usize,
    row_nodes: usize,
    r: usize,
    i: usize,
) -> Option<FieldSample> {
    if row_nodes < u_nodes {
        return None;
    }
    let x = 2.0 * i as f64 / (GROUP_POINTS - 1) as f64 - 1.0;
    let (xu, _) = row_nodes_and_weights(u_nodes, x)?;
    // Along the row: the row's interpolation at point i of the tile's interpolant at the
    // row's nodes, as weights of the tile's columns.
    let (xq, wq) = row_nodes_and_weights(row_nodes, x)?;
    let mut wu = vec![0.0; u_nodes];
    for (xr, w) in xq.iter().zip(&wq) {
        let (_, l) = row_nodes_and_weights(u_nodes, *xr)?;
        for (u, l) in wu.iter_mut().zip(l) {
            *u += w * l;
        }
    }
    let nodes = chebyshev_nodes();
    let wv = lagrange_weights(2.0 * r as f64 / (rows - 1) as f64 - 1.0);
    let mut out = FieldSample {
        b: DVec3::ZERO,
        jacobian: DMat3::ZERO,
    };
    for (j, yj) in nodes.iter().enumerate() {
        for (k, xk) in xu.iter().enumerate() {
            let p = p0 + (p1 - p0) * (0.5 * (xk + 1.0)) + (q0 - p0) * (0.5 * (yj + 1.0));
            let f = field_by_mode(magnet, p, node_mode);
            let w = wu[k] * wv[j];
            out.b += f.b * w;
            out.jacobian += f.jacobian * w;
        }
    }
    Some(out)
}

/// The interpolated field at point `i` (0..64) of the evenly spaced segment from `p0` to `p1`
/// (parent frame): the field by `node_mode` (the closed form, or the dipole sum) at the
/// `nodes` Chebyshev nodes of the segment (one of [`ROW_NODE_COUNTS`]), interpolated (the CPU
/// twin of interp_nodes_main and interp_apply_main in shaders/field.wgsl, whose `ROW_NODES`
/// is `nodes`). `None` for a node count the kernel does not have.
pub fn interp_field(
    magnet: &CuboidMagnet,
    p0: DVec3,
    p1: DVec3,
    node_mode: FieldMode,
    nodes: usize,
    i: usize,
) -> Option<FieldSample> {
    let x = 2.0 * i as f64 / (GROUP_POINTS - 1) as f64 - 1.0;
    let (nodes, w) = row_nodes_and_weights(nodes, x)?;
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
    Some(out)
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

//! The swarm's field interpolated over tiles of the workspace: the workspace box (the outline's
//! bounding rectangle, and the slab's width across) is cut into equal tiles, the field of every
//! magnet is evaluated at a tensor grid of Chebyshev points in each tile, and a robot takes its
//! B and Jacobian from the interpolant of the tile it is in. Far from the magnets the field
//! varies on the scale of the distance to them (3.4 cm and more in the default scene), so a
//! few thousand node evaluations per step stand in for one per robot: for 100,000 robots and
//! more the field costs a few per cent of evaluating it at every robot, and the interpolation
//! (36 weighted sums) is cheap next to a dipole sum.
//!
//! The tiling is chosen so that the error bound of [`box_error_bound`] holds for every tile and
//! magnet at [`INTERP_TARGET`] (1e-6 relative, a tenth of the float32 far field's own
//! tolerance; at the convergence point it shifts the equilibrium by at most 1e-6 |J| / H ~ 3 um
//! in the default scene, H the in-plane Hessian of |B|, against the float32 field's ~40 um; the
//! measured interpolation errors are below 1e-9). The GPU driver re-checks the bound when
//! the actuator moves and evaluates the field directly where it no longer holds.
//!
//! This f64 code is the CPU twin of `tile_field` in shaders/swarm.wgsl.

use glam::DVec3;

use super::model::{Boundary, Confinement, FieldEvaluation, Workspace};
use crate::physics::interp::{
    box_error_bound, chebyshev_points, lagrange_weights_of, INTERP_TARGET,
};
use crate::physics::{Actuator, FieldSample};

/// Chebyshev points per tile along each in-plane axis. Keep in sync with `TILE_NODES` in
/// shaders/swarm.wgsl.
pub const TILE_NODES: usize = 6;

/// Chebyshev points across a slab (the slab is one tile thick, spanning the range of the
/// robots' centres). Keep in sync with shaders/swarm.wgsl.
pub const SLAB_NODES: usize = 4;

/// Most node points a tiling may have (32 MB of float32 field sums on the device).
pub const MAX_TILE_NODES: usize = 1 << 20;

/// A tiling of the workspace box in plane coordinates (u, v, w).
#[derive(Debug, Clone, PartialEq)]
pub struct FieldTiles {
    /// Tiles along u, v and w (w: always 1).
    pub counts: [usize; 3],
    /// Low corner of the tiled box, plane coordinates, m.
    pub lo: [f64; 3],
    /// Tile size along each axis, m (w: the slab's width, 0 in a plane).
    pub size: [f64; 3],
    /// Chebyshev points per tile along each axis (w: 1 in a plane, [`SLAB_NODES`] in a slab).
    pub nodes: [usize; 3],
    /// The outline, to skip tiles that no robot can reach.
    boundary: Boundary,
}

impl FieldTiles {
    /// `nu x nv` tiles over `ws`'s box; across a slab the box spans the centres of robots of
    /// radius `min_radius` and larger.
    pub fn new(ws: &Workspace, nu: usize, nv: usize, min_radius: f64) -> Self {
        let [hu, hv] = ws.boundary.half_extent();
        let (hw, nw) = match ws.confinement {
            Confinement::Plane => (0.0, 1),
            Confinement::Slab { .. } => match ws.w_limits(min_radius)[1] {
                // Robots as thick as the slab: no range across it to interpolate.
                hw if hw > 0.0 => (hw, SLAB_NODES),
                _ => (0.0, 1),
            },
        };
        Self {
            counts: [nu, nv, 1],
            lo: [-hu, -hv, -hw],
            size: [2.0 * hu / nu as f64, 2.0 * hv / nv as f64, 2.0 * hw],
            nodes: [TILE_NODES, TILE_NODES, nw],
            boundary: ws.boundary,
        }
    }

    /// Tiles in all.
    pub fn n_tiles(&self) -> usize {
        self.counts.iter().product()
    }

    /// Node points per tile.
    pub fn nodes_per_tile(&self) -> usize {
        self.nodes.iter().product()
    }

    /// Node points in all.
    pub fn n_nodes(&self) -> usize {
        self.n_tiles() * self.nodes_per_tile()
    }

    /// The centre of tile (iu, iv, iw), plane coordinates.
    fn centre(&self, t: [usize; 3]) -> DVec3 {
        DVec3::from_array(std::array::from_fn(|k| {
            self.lo[k] + (t[k] as f64 + 0.5) * self.size[k]
        }))
    }

    /// Whether a robot can be in tile (iu, iv): a circle's corners are not reachable.
    fn reachable(&self, t: [usize; 3]) -> bool {
        match self.boundary {
            Boundary::Rectangle { .. } => true,
            Boundary::Circle { radius } => {
                let near = |k: usize| {
                    let a = self.lo[k] + t[k] as f64 * self.size[k];
                    let b = a + self.size[k];
                    0f64.clamp(a, b)
                };
                near(0).hypot(near(1)) <= radius
            }
        }
    }

    /// The largest error bound over the reachable tiles and the magnets of `actuator`.
    pub fn worst_bound(&self, actuator: &Actuator, ws: &Workspace) -> f64 {
        let half: [f64; 3] = std::array::from_fn(|k| 0.5 * self.size[k]);
        let mut worst: f64 = 0.0;
        for iw in 0..self.counts[2] {
            for iv in 0..self.counts[1] {
                for iu in 0..self.counts[0] {
                    let t = [iu, iv, iw];
                    if !self.reachable(t) {
                        continue;
                    }
                    let c = ws.from_plane(self.centre(t));
                    for m in &actuator.magnets {
                        worst = worst.max(box_error_bound(m, c, half, self.nodes));
                    }
                }
            }
        }
        worst
    }

    /// Whether the bound holds at [`INTERP_TARGET`] for `actuator`.
    pub fn holds(&self, actuator: &Actuator, ws: &Workspace) -> bool {
        self.worst_bound(actuator, ws) <= INTERP_TARGET
    }

    /// `nu x nv` tiles over the box `lo..=hi` of plane coordinates (every tile reachable), one
    /// layer of nodes when the box has no depth (`lo[2] == hi[2]`), else [`SLAB_NODES`]: the
    /// points a steering world's field takes, its robot's plane point shifted with its arm.
    pub fn in_box(lo: [f64; 3], hi: [f64; 3], nu: usize, nv: usize) -> Self {
        let depth = hi[2] - lo[2];
        Self {
            counts: [nu, nv, 1],
            lo,
            size: [
                (hi[0] - lo[0]) / nu as f64,
                (hi[1] - lo[1]) / nv as f64,
                depth,
            ],
            nodes: [
                TILE_NODES,
                TILE_NODES,
                if depth > 0.0 { SLAB_NODES } else { 1 },
            ],
            boundary: Boundary::Rectangle {
                size: [hi[0] - lo[0], hi[1] - lo[1]],
            },
        }
    }

    /// The high corner of the tiled box, plane coordinates.
    pub fn hi(&self) -> [f64; 3] {
        std::array::from_fn(|k| self.lo[k] + self.counts[k] as f64 * self.size[k])
    }

    /// The coarsest tiling of `ws` (near-square tiles) on which the bound holds for
    /// `actuator`, with at most `max_nodes` node points; None when there is none. Robots are
    /// at least `min_radius` in radius (it sets the range across a slab).
    pub fn plan(
        actuator: &Actuator,
        ws: &Workspace,
        min_radius: f64,
        max_nodes: usize,
    ) -> Option<Self> {
        let [hu, hv] = ws.boundary.half_extent();
        let make = |nu, nv| Self::new(ws, nu, nv, min_radius);
        Self::plan_with(actuator, ws, [hu, hv], max_nodes, make)
    }

    /// As [`Self::plan`], over the box `lo..=hi` of plane coordinates ([`Self::in_box`]).
    pub fn plan_in_box(
        actuator: &Actuator,
        ws: &Workspace,
        (lo, hi): ([f64; 3], [f64; 3]),
        max_nodes: usize,
    ) -> Option<Self> {
        let half = [0.5 * (hi[0] - lo[0]), 0.5 * (hi[1] - lo[1])];
        let make = |nu, nv| Self::in_box(lo, hi, nu, nv);
        Self::plan_with(actuator, ws, half, max_nodes, make)
    }

    /// The coarsest tiling `make(nu, nv)` of a box of half extents `[hu, hv]` on which the
    /// bound holds, within `max_nodes`.
    fn plan_with(
        actuator: &Actuator,
        ws: &Workspace,
        [hu, hv]: [f64; 2],
        max_nodes: usize,
        make: impl Fn(usize, usize) -> Self,
    ) -> Option<Self> {
        let tiling = |n: usize| {
            // n tiles along the longer side, as many along the other as keeps them square.
            let (nu, nv) = if hu >= hv {
                (n, ((n as f64 * hv / hu).ceil() as usize).max(1))
            } else {
                (((n as f64 * hu / hv).ceil() as usize).max(1), n)
            };
            make(nu, nv)
        };
        let fits = |n: usize| tiling(n).n_nodes() <= max_nodes;
        if !fits(1) {
            return None;
        }
        // The most tiles along the longer side that fit max_nodes.
        let mut n_max = 1usize;
        while n_max < 1 << 16 && fits(2 * n_max) {
            n_max *= 2;
        }
        let (mut a, mut b) = (n_max, 2 * n_max);
        while b - a > 1 {
            let mid = (a + b) / 2;
            if fits(mid) {
                a = mid;
            } else {
                b = mid;
            }
        }
        let n_max = a;
        if !tiling(n_max).holds(actuator, ws) {
            return None;
        }
        // The bound falls as the tiles shrink: the smallest n that holds.
        let (mut lo, mut hi) = (0usize, n_max);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if tiling(mid).holds(actuator, ws) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(tiling(hi))
    }

    /// The tiling a run of robots of radius `min_radius` and larger uses under `mode`:
    /// `Direct` never tiles; `Interpolated` and `Auto` tile whenever the bound can hold (None
    /// otherwise; `Interpolated` is then refused by the caller). The nodes' field is evaluated
    /// once per pose of the actuator and a robot's interpolation costs a fraction of its
    /// direct field (docs/gpu.md, "Many steps per dispatch"), so tiles pay for any swarm under
    /// an actuator that holds still for more than a few steps.
    pub fn for_run(
        actuator: &Actuator,
        ws: &Workspace,
        mode: FieldEvaluation,
        min_radius: f64,
    ) -> Option<Self> {
        match mode {
            FieldEvaluation::Direct => None,
            FieldEvaluation::Interpolated | FieldEvaluation::Auto => {
                Self::plan(actuator, ws, min_radius, MAX_TILE_NODES)
            }
        }
    }

    /// The node points in the actuator frame: tile after tile (u fastest, then v, then w),
    /// and in a tile node `a + S_u (b + S_v c)` at Chebyshev points a, b, c along u, v, w.
    pub fn node_points(&self, ws: &Workspace) -> Vec<DVec3> {
        let x = chebyshev_points::<TILE_NODES>();
        let xw = chebyshev_points::<SLAB_NODES>();
        let along = |k: usize, t: usize, i: usize| {
            let unit = match self.nodes[k] {
                1 => 0.0,
                TILE_NODES => x[i],
                _ => xw[i],
            };
            self.lo[k] + (t as f64 + 0.5 * (unit + 1.0)) * self.size[k]
        };
        let mut out = Vec::with_capacity(self.n_nodes());
        for tw in 0..self.counts[2] {
            for tv in 0..self.counts[1] {
                for tu in 0..self.counts[0] {
                    for c in 0..self.nodes[2] {
                        for b in 0..self.nodes[1] {
                            for a in 0..self.nodes[0] {
                                let q =
                                    DVec3::new(along(0, tu, a), along(1, tv, b), along(2, tw, c));
                                out.push(ws.from_plane(q));
                            }
                        }
                    }
                }
            }
        }
        out
    }

    /// The tile holding plane point `q` (clamped into the box) and `q`'s coordinates in it,
    /// each in [-1, 1].
    pub fn locate(&self, q: DVec3) -> (usize, [f64; 3]) {
        let q = q.to_array();
        let mut t = [0usize; 3];
        let mut x = [0.0; 3];
        for k in 0..3 {
            let s = if self.size[k] > 0.0 {
                (q[k] - self.lo[k]) / self.size[k]
            } else {
                0.0
            };
            t[k] = (s.floor().max(0.0) as usize).min(self.counts[k] - 1);
            x[k] = (2.0 * (s - t[k] as f64) - 1.0).clamp(-1.0, 1.0);
        }
        let tile = (t[2] * self.counts[1] + t[1]) * self.counts[0] + t[0];
        (tile, x)
    }

    /// The interpolated field at plane point `q` from the field at the node points (in the
    /// order of [`Self::node_points`]).
    pub fn interpolate(&self, node_values: &[FieldSample], q: DVec3) -> FieldSample {
        let (tile, x) = self.locate(q);
        let wu = lagrange_weights_of::<TILE_NODES>(x[0]);
        let wv = lagrange_weights_of::<TILE_NODES>(x[1]);
        let (ww, layers) = match self.nodes[2] {
            1 => ([1.0, 0.0, 0.0, 0.0], 1),
            _ => (lagrange_weights_of::<SLAB_NODES>(x[2]), SLAB_NODES),
        };
        let base = tile * self.nodes_per_tile();
        let mut out = FieldSample {
            b: DVec3::ZERO,
            jacobian: glam::DMat3::ZERO,
        };
        for (c, wc) in ww.iter().enumerate().take(layers) {
            for (b, wb) in wv.iter().enumerate() {
                for (a, wa) in wu.iter().enumerate() {
                    let w = wa * wb * wc;
                    let f = &node_values[base + a + TILE_NODES * (b + TILE_NODES * c)];
                    out.b += f.b * w;
                    out.jacobian += f.jacobian * w;
                }
            }
        }
        out
    }

    /// A line for manifests and logs.
    pub fn describe(&self) -> String {
        format!(
            "interpolated over {} x {} tiles of {:.3} x {:.3} mm, {} Chebyshev nodes each ({} nodes)",
            self.counts[0],
            self.counts[1],
            self.size[0] * 1e3,
            self.size[1] * 1e3,
            self.nodes_per_tile(),
            self.n_nodes()
        )
    }
}

//! CPU-side planning of the swarm kernels, testable without a GPU: the field work lists per
//! magnet (near, mixed, one far list per order triple the workspace can need) and the Morton
//! order in which robots are stored on the device.

use glam::DVec3;

use super::device::GpuContext;
use super::error::GpuError;
use super::field::GROUP;
use super::kernel::Kernel;
use super::layout::SwarmParams;
use super::pipeline::ALIGN;
use super::readback::dispatch_dims;
use super::shared::flags as flag;
use crate::physics::far_field::{gl_orders, NEAR_SWITCH_SIZES};
use crate::physics::Actuator;
use crate::swarm::field_tiles::FieldTiles;
use crate::swarm::model::{Boundary, Confinement, Dynamics};
use crate::swarm::run::SwarmSetup;

/// One field work list: its magnet and the kernel (near, far or mixed, with its orders).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ListSpec {
    /// Magnet index.
    pub magnet: usize,
    /// The field kernel the list is dispatched to.
    pub kernel: Kernel,
}

/// The work lists of a swarm and the table the plan kernel reads (see `lists` in
/// shaders/swarm.wgsl).
pub struct WorkLists {
    /// Lists, in dispatch order.
    pub specs: Vec<ListSpec>,
    /// Per magnet (near list, mixed list, first far class, far classes), then the far classes
    /// (nx, ny, nz, list).
    pub table: Vec<[u32; 4]>,
}

/// The work lists for robots confined to `ws`: per magnet a near list, a mixed list (the
/// orders at the switch) and one far list per distinct order triple that a point of the
/// workspace beyond the switch can need (the orders fall with distance, so these are the
/// triples of distances from the switch out to the farthest corner of the workspace), so
/// that every far dispatch runs a pipeline specialised to its orders.
pub fn work_lists(actuator: &Actuator, ws: &crate::swarm::model::Workspace) -> WorkLists {
    let DVec3 {
        x: hu,
        y: hv,
        z: hw,
    } = ws.half_box();
    let mut specs = Vec::new();
    let mut heads = Vec::new();
    let mut classes = Vec::new();
    for (m, magnet) in actuator.magnets.iter().enumerate() {
        let switch = NEAR_SWITCH_SIZES * magnet.size();
        let mut dmax: f64 = 0.0;
        for cu in [-hu, hu] {
            for cv in [-hv, hv] {
                for cw in [-hw, hw] {
                    let p = ws.from_plane(DVec3::new(cu, cv, cw));
                    dmax = dmax.max((p - magnet.position).length());
                }
            }
        }
        let dmax = dmax * 1.01 + switch;
        let mut triples: Vec<[u32; 3]> = Vec::new();
        let samples = 4000;
        for i in 0..=samples {
            let d = switch * (dmax / switch).powf(i as f64 / samples as f64);
            let n = gl_orders(magnet, d);
            if !triples.contains(&n) {
                triples.push(n);
            }
        }
        // Ascending cost: the farthest (lowest orders) first; the switch's orders last.
        triples.reverse();
        let near = specs.len();
        specs.push(ListSpec {
            magnet: m,
            kernel: Kernel::Near,
        });
        let mixed = specs.len();
        specs.push(ListSpec {
            magnet: m,
            kernel: Kernel::Mixed(gl_orders(magnet, switch)),
        });
        heads.push([
            near as u32,
            mixed as u32,
            classes.len() as u32,
            triples.len() as u32,
        ]);
        for n in triples {
            classes.push([n[0], n[1], n[2], specs.len() as u32]);
            specs.push(ListSpec {
                magnet: m,
                kernel: Kernel::Far(n),
            });
        }
    }
    let mut table = heads;
    table.extend(classes);
    WorkLists { specs, table }
}

/// Interleaves the low 16 bits of `x` and `y` (Morton code).
fn morton(x: u32, y: u32) -> u64 {
    fn spread(v: u32) -> u64 {
        let mut v = v as u64 & 0xffff;
        v = (v | (v << 8)) & 0x00ff_00ff;
        v = (v | (v << 4)) & 0x0f0f_0f0f;
        v = (v | (v << 2)) & 0x3333_3333;
        v = (v | (v << 1)) & 0x5555_5555;
        v
    }
    spread(x) | (spread(y) << 1)
}

/// Robot indices sorted by the Morton code of their start (u, v) over the workspace.
pub fn morton_order(setup: &SwarmSetup) -> Vec<u32> {
    morton_order_of(&setup.initial, &setup.ctx.workspace)
}

/// A batched run's order: each design's block of `per_design` robots in Morton order, the
/// blocks in design order (a group of 64 never mixes designs).
pub fn batched_order(layout: &crate::swarm::batch::BatchLayout) -> Vec<u32> {
    let p = layout.per_design;
    let ws = &layout.setup.ctx.workspace;
    layout
        .setup
        .initial
        .chunks(p)
        .enumerate()
        .flat_map(|(d, block)| {
            morton_order_of(block, ws)
                .into_iter()
                .map(move |i| (d * p) as u32 + i)
        })
        .collect()
}

/// Indices of `states` sorted by the Morton code of their (u, v) over `ws`.
fn morton_order_of(
    states: &[crate::swarm::step::RobotState],
    ws: &crate::swarm::model::Workspace,
) -> Vec<u32> {
    let [hu, hv] = ws.boundary.half_extent();
    let q = |x: f64, h: f64| (((x / h + 1.0) * 0.5).clamp(0.0, 1.0) * 65535.0) as u32;
    let mut keys: Vec<(u64, u32)> = states
        .iter()
        .enumerate()
        .map(|(i, s)| (morton(q(s.q.x, hu), q(s.q.y, hv)), i as u32))
        .collect();
    keys.sort_unstable();
    keys.into_iter().map(|(_, i)| i).collect()
}

/// The sizes of one swarm run's buffers: robots, then (from a group boundary) the tile nodes
/// when the field is interpolated, and the work lists padded to whole workgroups. Checked
/// against the device's binding limit here, so that a run too large for the device is a typed
/// error before any buffer exists.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunSizes {
    /// Robots.
    pub n: usize,
    /// Groups of [`GROUP`] robots.
    pub n_groups: usize,
    /// Index of the first tile node among the field points.
    pub node_first: usize,
    /// Field points: robots and tile nodes.
    pub n_points: usize,
    /// Groups of field points.
    pub total_groups: usize,
    /// Entries per work list (256-byte aligned).
    pub list_stride: usize,
    /// Work lists.
    pub n_lists: usize,
}

impl RunSizes {
    /// Sizes for `n` robots, `tile_nodes` interpolation nodes (if interpolating), `n_lists`
    /// work lists of `items_per_group` items per workgroup and `n_magnets` magnets, on a
    /// device whose largest binding is `max_binding` bytes.
    pub fn new(
        n: usize,
        tile_nodes: Option<usize>,
        n_lists: usize,
        items_per_group: usize,
        n_magnets: usize,
        max_binding: u64,
    ) -> Result<Self, GpuError> {
        let n_groups = n.div_ceil(GROUP);
        let node_first = if tile_nodes.is_some() {
            n_groups * GROUP
        } else {
            n
        };
        let n_points = node_first + tile_nodes.unwrap_or(0);
        let total_groups = n_points.div_ceil(GROUP);
        let field_bytes = n_points as u64 * 32;
        if field_bytes > max_binding {
            return Err(GpuError::Limits(format!(
                "{n} robots need a {field_bytes}-byte field buffer, over the device's \
                 {max_binding}-byte binding limit ({} robots at most)",
                max_binding / 32
            )));
        }
        // Room for every group plus the padding to whole workgroups; 256-byte aligned lists.
        let list_stride = (total_groups + items_per_group).div_ceil(16) * 16;
        let items_bytes = (n_lists * list_stride) as u64 * 16;
        if items_bytes > max_binding {
            return Err(GpuError::Limits(format!(
                "{n} robots and {n_magnets} magnets need a {items_bytes}-byte work list \
                 ({n_lists} lists of {list_stride} groups), over the device's \
                 {max_binding}-byte binding limit; use fewer robots or magnets per run, or \
                 --backend cpu"
            )));
        }
        let uniform_bytes = (n_magnets as u64) * ALIGN;
        if uniform_bytes > max_binding {
            return Err(GpuError::Limits(format!(
                "{n_magnets} magnets need {uniform_bytes} bytes of magnet records, over the \
                 device's {max_binding}-byte binding limit"
            )));
        }
        Ok(Self {
            n,
            n_groups,
            node_first,
            n_points,
            total_groups,
            list_stride,
            n_lists,
        })
    }
}

fn f4(v: DVec3, w: f64) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, w as f32]
}

/// The run's parameters (`SwarmParams` of shaders/swarm.wgsl): the workspace, the flags, the
/// tiling and the sizes, each scene value converted to float32 once, here.
pub fn swarm_params(
    setup: &SwarmSetup,
    actuator: &Actuator,
    tiles: Option<&FieldTiles>,
    sizes: &RunSizes,
    items_per_group: usize,
) -> SwarmParams {
    let ws = &setup.ctx.workspace;
    let (slab, half_gap) = match ws.confinement {
        Confinement::Plane => (false, 0.0),
        Confinement::Slab { gap } => (true, 0.5 * gap),
    };
    let (circle, bound_xy) = match ws.boundary {
        Boundary::Rectangle { size } => (false, [0.5 * size[0], 0.5 * size[1]]),
        Boundary::Circle { radius } => (true, [radius, radius]),
    };
    let bit = |on: bool, flag: u32| if on { flag } else { 0 };
    let flags = bit(slab, flag::SLAB)
        | bit(circle, flag::CIRCLE)
        | bit(setup.ctx.dynamics == Dynamics::Overdamped, flag::OVERDAMPED)
        | bit(setup.ctx.brownian, flag::BROWNIAN)
        | bit(setup.ctx.cp.is_some(), flag::HAS_CP)
        | bit(tiles.is_some(), flag::TILES)
        | bit(
            !setup.obstacle_magnets(actuator).is_empty(),
            flag::MAGNET_CONTACTS,
        );
    let cp = setup.ctx.cp.unwrap_or(DVec3::ZERO);
    SwarmParams {
        origin: f4(ws.plane.origin, 0.0),
        eu: f4(ws.plane.u, 0.0),
        ev: f4(ws.plane.v, 0.0),
        en: f4(ws.plane.normal(), 0.0),
        cp: f4(cp, setup.ctx.tolerance),
        bound: [
            bound_xy[0] as f32,
            bound_xy[1] as f32,
            ws.friction as f32,
            half_gap as f32,
        ],
        tile_lo: tiles.map_or([0.0; 4], |t| {
            [t.lo[0] as f32, t.lo[1] as f32, t.lo[2] as f32, 0.0]
        }),
        tile_scale: tiles.map_or([0.0; 4], |t| {
            let inv = |x: f64| if x > 0.0 { (1.0 / x) as f32 } else { 0.0 };
            [inv(t.size[0]), inv(t.size[1]), inv(t.size[2]), 0.0]
        }),
        tile_counts: tiles.map_or([1; 4], |t| {
            [
                t.counts[0] as u32,
                t.counts[1] as u32,
                t.counts[2] as u32,
                t.nodes[2] as u32,
            ]
        }),
        n_robots: sizes.n as u32,
        n_obstacles: ws.obstacles.len() as u32,
        n_magnets: actuator.magnets.len() as u32,
        flags,
        seed_lo: setup.ctx.seed as u32,
        seed_hi: (setup.ctx.seed >> 32) as u32,
        groups_x: dispatch_dims(sizes.n_groups as u32).0,
        list_stride: sizes.list_stride as u32,
        dt: setup.ctx.dt as f32,
        n_lists: sizes.n_lists as u32,
        items_per_group: items_per_group as u32,
        dummy_group: sizes.total_groups as u32,
        node_first: sizes.node_first as u32,
        n_points: sizes.n_points as u32,
        groups_per_design: 0,
        pad1: 0,
    }
}

/// Refuses an ensemble of `worlds` worlds (and `magnets` magnets) whose buffers outgrow the
/// device's binding limit, before any world or buffer exists (the host's worlds of a run too
/// large for the device would take gigabytes first).
pub fn check_worlds_fit(ctx: &GpuContext, worlds: usize, magnets: usize) -> Result<(), GpuError> {
    // One work list of one item per group: a lower bound of the run's own sizes, which
    // `SwarmRun::new` checks again in full.
    RunSizes::new(worlds, None, 1, 1, magnets, ctx.max_binding_bytes()).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;

    #[test]
    fn every_magnet_gets_near_mixed_and_far_lists_and_the_table_points_at_them() {
        let scene = Scene::default_scene();
        let ws = &scene.swarm.as_ref().unwrap().workspace;
        let w = work_lists(&scene.actuator, ws);
        let n = scene.actuator.magnets.len();
        for m in 0..n {
            let [near, mixed, first, count] = w.table[m];
            assert_eq!(w.specs[near as usize].magnet, m);
            assert_eq!(w.specs[near as usize].kernel, Kernel::Near);
            assert!(matches!(w.specs[mixed as usize].kernel, Kernel::Mixed(_)));
            assert!(count >= 1, "magnet {m}: no far list");
            let mut cost = 0;
            for c in 0..count {
                let [nx, ny, nz, list] = w.table[n + (first + c) as usize];
                let spec = w.specs[list as usize];
                assert_eq!(spec.magnet, m);
                assert_eq!(spec.kernel, Kernel::Far([nx, ny, nz]));
                // Ascending cost: the farthest classes (fewest dipoles) first.
                let dipoles = nx * ny * nz;
                assert!(
                    dipoles >= cost,
                    "magnet {m}: class {c} cheaper than the last"
                );
                cost = dipoles;
            }
        }
    }

    #[test]
    fn the_morton_order_is_a_permutation_that_keeps_neighbours_together() {
        let scene = Scene::default_scene();
        let spec = scene.swarm.clone().unwrap();
        let setup = SwarmSetup::new(&spec, None);
        let order = morton_order(&setup);
        let mut seen = vec![false; setup.initial.len()];
        for &i in &order {
            assert!(!seen[i as usize], "robot {i} twice");
            seen[i as usize] = true;
        }
        assert!(seen.iter().all(|s| *s));
        // Consecutive robots in Morton order are closer on average than in index order.
        let step = |a: u32, b: u32| {
            let (p, q) = (setup.initial[a as usize].q, setup.initial[b as usize].q);
            (p - q).truncate().length()
        };
        let mean = |ids: &[u32]| {
            ids.windows(2).map(|w| step(w[0], w[1])).sum::<f64>() / (ids.len() - 1) as f64
        };
        let natural: Vec<u32> = (0..setup.initial.len() as u32).collect();
        assert!(
            mean(&order) <= mean(&natural),
            "{} > {}",
            mean(&order),
            mean(&natural)
        );
    }
    #[test]
    fn run_sizes_place_tile_nodes_after_whole_groups_and_refuse_oversized_runs() {
        let s = RunSizes::new(100, Some(50), 3, 4, 4, 1 << 27).unwrap();
        assert_eq!(s.n_groups, 100usize.div_ceil(GROUP));
        assert_eq!(s.node_first, s.n_groups * GROUP);
        assert_eq!(s.n_points, s.node_first + 50);
        assert_eq!(s.list_stride % 16, 0);
        assert!(s.list_stride >= s.total_groups + 4);
        let plain = RunSizes::new(100, None, 3, 4, 4, 1 << 27).unwrap();
        assert_eq!((plain.node_first, plain.n_points), (100, 100));
        // 2^22 robots need 2^27 bytes of field values: exactly the limit passes, one more fails.
        assert!(RunSizes::new(1 << 22, None, 1, 4, 4, 1 << 27).is_ok());
        assert!(matches!(
            RunSizes::new((1 << 22) + 1, None, 1, 4, 4, 1 << 27),
            Err(GpuError::Limits(_))
        ));
        // Too many magnets for their 256-byte records.
        assert!(matches!(
            RunSizes::new(10, None, 1, 4, 1 << 20, 1 << 27),
            Err(GpuError::Limits(_))
        ));
    }
}

//! CPU-side planning of the swarm kernels, testable without a GPU: the field work lists per
//! magnet (near, mixed, one far list per order triple the workspace can need) and the Morton
//! order in which robots are stored on the device.

use glam::DVec3;

use super::kernel::Kernel;
use crate::physics::far_field::{gl_orders, NEAR_SWITCH_SIZES};
use crate::physics::Actuator;
use crate::swarm::model::Confinement;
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
    let [hu, hv] = ws.boundary.half_extent();
    let hw = match ws.confinement {
        Confinement::Plane => 0.0,
        Confinement::Slab { gap } => 0.5 * gap,
    };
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
    let [hu, hv] = setup.ctx.workspace.boundary.half_extent();
    let q = |x: f64, h: f64| (((x / h + 1.0) * 0.5).clamp(0.0, 1.0) * 65535.0) as u32;
    let mut keys: Vec<(u64, u32)> = setup
        .initial
        .iter()
        .enumerate()
        .map(|(i, s)| (morton(q(s.q.x, hu), q(s.q.y, hv)), i as u32))
        .collect();
    keys.sort_unstable();
    keys.into_iter().map(|(_, i)| i).collect()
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
}

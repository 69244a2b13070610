//! CPU-side planning of the field kernel, testable without a GPU: for each magnet, which
//! groups of 64 points go to which work list ([`PlanList`]), with their Gauss-Legendre orders.

use std::collections::BTreeSet;

use glam::DVec3;
use rayon::prelude::*;

use super::field::GROUP;
use super::kernel::{Kernel, PlanList};
use crate::physics::far_field::{gl_node_orders, plan_for_ball, FieldMode};
use crate::physics::interp::{
    evenly_spaced_segment, interp_allowed, tile_interp_allowed, INTERP_NODES, ROW_NODE_COUNTS,
    TILE_MIN_ROWS, TILE_ROWS,
};
use crate::physics::Actuator;

/// The plan of a chunk: per magnet its work lists, and the tiles of stacked rows that some
/// magnets interpolate over ([`plan_chunk`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChunkPlan {
    /// Per magnet and [`PlanList`]: `[group, nx, ny, nz]` for the group lists, `[tile, nx,
    /// ny, nz]` (an index into `tiles`) for the tile lists. A magnet's rows covered by a tile
    /// it interpolates over are in none of its group lists.
    pub lists: Vec<[Vec<[u32; 4]>; PlanList::COUNT]>,
    /// Every tile of the chunk: `[first group, group stride, rows, slot]`; its rows are the
    /// groups `first + r * stride`, r < rows, and its slot is its index here (the shader's
    /// item as it stands).
    pub tiles: Vec<[u32; 4]>,
    /// Per group, the Chebyshev nodes its row is interpolated from by every magnet that
    /// interpolates it ([`ROW_NODE_COUNTS`]: 8, or 16 for a row too long for 8; docs/gpu.md,
    /// "Long rows: 16 nodes"). The rows of a tile some magnet takes share one count.
    pub row_nodes: Vec<u32>,
    /// Per tile, the node count of its rows (all alike: the tile expands to each row's
    /// nodes), no fewer than its `tile_u`.
    pub tile_nodes: Vec<u32>,
    /// Per tile, its Chebyshev nodes along the rows (8, or 16 where rows are long; 8 across
    /// them always): the tile's node slot holds `tile_u` x 8 nodes.
    pub tile_u: Vec<u32>,
}

/// Work items of a chunk: for each magnet and mode, the workgroups (of [`GROUP`] consecutive
/// points) and their orders. Far groups whose points are an evenly spaced segment (grid rows)
/// are interpolated from Chebyshev nodes where [`interp_allowed`] says so, each row from the
/// node count (`row_nodes`) that evaluates the fewest points. The tiles of [`plan_chunk`] are
/// not used: every group is in one list of every magnet.
pub fn plan_groups(actuator: &Actuator, points: &[DVec3]) -> ChunkPlan {
    plan_with(actuator, points, false, true)
}

/// The plan of a chunk as the field kernel runs it for throughput ([`PlanGoal::Throughput`]):
/// [`plan_groups`]' lists, and where rows of a grid are stacked at an even step perpendicular
/// to them ([`chunk_tiles`]), tiles of up to [`TILE_ROWS`] rows interpolated over their
/// rectangle for the magnets far enough ([`tile_interp_allowed`]; docs/gpu.md, "Tiles of
/// rows").
pub fn plan_chunk(actuator: &Actuator, points: &[DVec3]) -> ChunkPlan {
    plan_with(actuator, points, true, true)
}

/// The plan of a chunk of a single run ([`PlanGoal::SingleRun`]): [`plan_chunk`]'s where its
/// long rows save more evaluations than the pipelines they add to the plan of rows of 8 alone
/// cost to compile ([`PIPELINE_COST_IN_EVALUATIONS`] each), else that plan. The choice
/// depends on the chunk's points alone, not on what an earlier chunk compiled, so that a
/// chunk's values are the same whichever chunks ran before it (a map resumed with `--resume`
/// writes the same bytes; docs/gpu.md, "Long rows only where they pay").
pub fn plan_chunk_paying(actuator: &Actuator, points: &[DVec3]) -> ChunkPlan {
    let long = plan_chunk(actuator, points);
    if !long.uses_long_rows() {
        return long;
    }
    let short = plan_with(actuator, points, true, false);
    let extra = long.kernels().difference(&short.kernels()).count();
    let saved = short
        .points_evaluated()
        .saturating_sub(long.points_evaluated());
    if saved > 0 && saved >= extra * PIPELINE_COST_IN_EVALUATIONS {
        long
    } else {
        short
    }
}

/// What a plan minimises, the `--plan` choice of `field` and `bench field` (docs/gpu.md, "Long
/// rows only where they pay"). [`Self::Throughput`] plans with [`plan_chunk`], for kernels run
/// again and again (benches, the Python package, the swarm), where a pipeline is compiled
/// once; [`Self::SingleRun`] with [`plan_chunk_paying`], for a CLI field map, whose process
/// compiles every pipeline it runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PlanGoal {
    /// The kernel time, as `bench field` measures it: rows of 16 nodes wherever they evaluate
    /// fewer points.
    #[default]
    Throughput,
    /// This run's wall time, compiling included: rows of 16 nodes only where they save more
    /// evaluations than their pipelines cost to compile.
    SingleRun,
}

impl PlanGoal {
    /// Every goal with its word, as on the command line, and its help.
    pub const ALL: [(Self, &'static str, &'static str); 2] = [
        (
            Self::Throughput,
            "throughput",
            "the kernel time, as `bench field` measures it: rows of 16 nodes wherever they \
             evaluate fewer points",
        ),
        (
            Self::SingleRun,
            "single-run",
            "this run's wall time, compiling included: rows of 16 nodes only where they save \
             more evaluations than their pipelines cost to compile",
        ),
    ];
}

crate::choice::named_choice!(PlanGoal, "plan");

/// What [`plan_chunk_paying`] charges for each pipeline long rows need, in evaluations of one
/// magnet's field at one point: about what compiling one pipeline costs. Measured on lavapipe
/// here (docs/gpu.md, "Long rows only where they pay"): a pipeline takes about 19 ms of wall
/// time (the 8 of the default 1024 x 1024 map's long rows, 0.15 s on two threads), an
/// evaluation 0.16-0.25 us in the node kernels and about 0.5 us over the whole kernel, so one
/// pipeline costs 40,000-120,000 evaluations. The default 1024 x 1024 and 256 x 256 maps then
/// keep the pipelines of 8 nodes (their long rows would save 68,000 and 129,000 evaluations
/// with 8 and 11 more pipelines), while the chunks of a 256^3 box take 16 (2.9-3.2 million
/// saved with 4-5 more).
pub const PIPELINE_COST_IN_EVALUATIONS: usize = 1 << 16;

impl ChunkPlan {
    /// Whether any row or tile of the plan takes 16 nodes ([`ROW_NODE_COUNTS`]).
    pub fn uses_long_rows(&self) -> bool {
        let long = ROW_NODE_COUNTS[1] as u32;
        self.row_nodes.contains(&long)
            || self.tile_u.contains(&long)
            || self.tile_nodes.contains(&long)
    }

    /// The points the plan evaluates a magnet's field at, summed over magnets: 64 for a group
    /// a magnet evaluates directly, its row's nodes for a group it interpolates, `tile_u` x 8
    /// for a tile.
    pub fn points_evaluated(&self) -> usize {
        let mut sum = 0;
        for lists in &self.lists {
            for (kind, list) in PlanList::ALL.iter().zip(lists) {
                sum += match kind {
                    PlanList::FarTile | PlanList::NearTile => list
                        .iter()
                        .map(|it| INTERP_NODES * self.tile_u[it[0] as usize] as usize)
                        .sum(),
                    PlanList::FarInterp | PlanList::NearInterp => list
                        .iter()
                        .map(|it| self.row_nodes[it[0] as usize] as usize)
                        .sum(),
                    _ => GROUP * list.len(),
                };
            }
        }
        sum
    }

    /// The nodes along the rows of an item of list `kind`, which select its pipeline with its
    /// orders ([`PlanList::kernel`]): its row's for a row, its tile's for a tile, 8 otherwise.
    pub fn item_nodes(&self, kind: PlanList, item: [u32; 4]) -> u32 {
        if kind.interpolated() {
            self.row_nodes[item[0] as usize]
        } else if kind.tiled() {
            self.tile_u[item[0] as usize]
        } else {
            INTERP_NODES as u32
        }
    }

    /// The pipelines the field kernel runs the plan with (one per kernel: the lists by their
    /// orders and nodes, the tiles' expansions, the rows' interpolations).
    pub fn kernels(&self) -> BTreeSet<Kernel> {
        let mut kernels = BTreeSet::new();
        let mut apply = BTreeSet::new();
        let mut tile_used = vec![false; self.tiles.len()];
        for lists in &self.lists {
            for (&kind, list) in PlanList::ALL.iter().zip(lists) {
                for &it in list {
                    let nodes = self.item_nodes(kind, it);
                    if kind.interpolated() {
                        apply.insert(nodes);
                    } else if kind.tiled() {
                        tile_used[it[0] as usize] = true;
                    }
                    kernels.insert(kind.kernel([it[1], it[2], it[3]], nodes));
                }
            }
        }
        for (t, _) in tile_used.iter().enumerate().filter(|(_, &used)| used) {
            kernels.insert(Kernel::TileExpand(self.tile_nodes[t], self.tile_u[t]));
            apply.insert(self.tile_nodes[t]);
        }
        kernels.extend(apply.into_iter().map(Kernel::InterpApply));
        kernels
    }
}

/// Where a magnet interpolates over a tile: the tile list and the orders.
type TileMode = Option<(PlanList, [u32; 3])>;

fn plan_with(actuator: &Actuator, points: &[DVec3], tiled: bool, long_rows: bool) -> ChunkPlan {
    let n_mag = actuator.magnets.len();
    let n_groups = points.len().div_ceil(GROUP);
    let mut plan = ChunkPlan {
        lists: (0..n_mag).map(|_| Default::default()).collect(),
        tiles: Vec::new(),
        row_nodes: vec![INTERP_NODES as u32; n_groups],
        tile_nodes: Vec::new(),
        tile_u: Vec::new(),
    };
    if n_mag == 0 {
        return plan;
    }
    // Per tile and magnet, the tile list and orders where the magnet interpolates over it.
    let tiles = if tiled {
        chunk_tiles(points)
    } else {
        Vec::new()
    };
    let mut tile_modes: Vec<TileMode> = vec![None; tiles.len() * n_mag];
    let mut tile_u = vec![INTERP_NODES as u32; tiles.len()];
    tile_modes
        .par_chunks_mut(n_mag)
        .zip(tiles.par_iter().zip(tile_u.par_iter_mut()))
        .for_each(|(out, (tile, u))| *u = tile_mode(actuator, points, *tile, long_rows, out));
    // Which groups each magnet takes from a tile.
    let mut in_tile = vec![false; n_groups * n_mag];
    for (t, tile) in tiles.iter().enumerate() {
        let [first, stride, rows, _] = *tile;
        for (m, mode) in tile_modes[t * n_mag..(t + 1) * n_mag].iter().enumerate() {
            if let Some((list, n)) = mode {
                plan.lists[m][*list as usize].push([t as u32, n[0], n[1], n[2]]);
                for r in 0..rows {
                    in_tile[(first + r * stride) as usize * n_mag + m] = true;
                }
            }
        }
    }
    // The modes of every group and magnet on all cores (the plan of a 1 Mi-point chunk took
    // 20-30 ms on one core while the device waited), then gathered into the lists in group
    // order, so that the lists do not depend on the number of threads. Each row first takes
    // the node count that is cheapest for the magnets that do not take it from a tile.
    let mut modes = vec![FieldMode::Near; n_groups * n_mag];
    let mut costs = vec![[usize::MAX; 2]; n_groups];
    modes
        .par_chunks_mut(n_mag)
        .zip(plan.row_nodes.par_iter_mut().zip(costs.par_iter_mut()))
        .zip(points.par_chunks(GROUP).zip(in_tile.par_chunks(n_mag)))
        .for_each(|((out, (nodes, cost)), (group, tiled))| {
            (*nodes, *cost) = group_modes(actuator, group, tiled, None, long_rows, out);
        });
    // A tile expands to rows of one node count (`tile_expand_main`): its rows take the count
    // cheapest summed over them, and rows of another count are planned again with it.
    let (tile_nodes, again) = tile_node_counts(
        (actuator, points),
        &tiles,
        (&tile_modes, &tile_u),
        &in_tile,
        &mut costs,
        &plan.row_nodes,
    );
    for (g, nodes) in again {
        let out = &mut modes[g * n_mag..(g + 1) * n_mag];
        let group = &points[g * GROUP..(g + 1) * GROUP]; // a tile's row: a whole group
        let tiled = &in_tile[g * n_mag..(g + 1) * n_mag];
        group_modes(actuator, group, tiled, Some(nodes), true, out);
        plan.row_nodes[g] = nodes as u32;
    }
    plan.tile_nodes = tile_nodes;
    plan.tile_u = tile_u;
    for (g, per_magnet) in modes.chunks(n_mag).enumerate() {
        for (m, mode) in per_magnet.iter().enumerate() {
            if !in_tile[g * n_mag + m] {
                let (list, n) = PlanList::of(*mode);
                plan.lists[m][list as usize].push([g as u32, n[0], n[1], n[2]]);
            }
        }
    }
    plan.tiles = tiles;
    plan
}

/// The node count of each tile's rows (the count cheapest summed over its rows; 16 for a tile
/// of 16 nodes along its rows), finding the cost of 16 for rows that lack it, and the rows
/// whose own count differs, to plan again with their tile's.
fn tile_node_counts(
    (actuator, points): (&Actuator, &[DVec3]),
    tiles: &[[u32; 4]],
    (tile_modes, tile_u): (&[TileMode], &[u32]),
    in_tile: &[bool],
    costs: &mut [[usize; 2]],
    row_nodes: &[u32],
) -> (Vec<u32>, Vec<(usize, usize)>) {
    let n_mag = actuator.magnets.len();
    let mut tile_nodes = vec![INTERP_NODES as u32; tiles.len()];
    let mut again: Vec<(usize, usize)> = Vec::new(); // (group, nodes)
    for (t, tile) in tiles.iter().enumerate() {
        if tile_modes[t * n_mag..(t + 1) * n_mag]
            .iter()
            .all(Option::is_none)
        {
            continue;
        }
        let [first, stride, rows, _] = *tile;
        let rows: Vec<usize> = (0..rows).map(|r| (first + r * stride) as usize).collect();
        // A tile of 16 nodes along its rows expands to rows of 16 only. Otherwise, rows whose
        // open magnets all take 8 nodes have no cost of 16 yet: where another row of the tile
        // wants 16, theirs is found now (on the fine grids of most maps no row does, and the
        // plan costs what it did with 8 nodes alone).
        let long_tile = tile_u[t] as usize == ROW_NODE_COUNTS[1];
        if !long_tile && rows.iter().any(|&g| costs[g][1] != usize::MAX) {
            let more = ROW_NODE_COUNTS[1];
            let mut scratch = vec![FieldMode::Near; n_mag];
            for &g in &rows {
                if costs[g][1] == usize::MAX {
                    let group = &points[g * GROUP..(g + 1) * GROUP];
                    let tiled = &in_tile[g * n_mag..(g + 1) * n_mag];
                    group_modes(actuator, group, tiled, Some(more), true, &mut scratch);
                    costs[g][1] = points_evaluated(&scratch, tiled, more);
                }
            }
        }
        let total = |k: usize| -> usize {
            rows.iter()
                .map(|&g| costs[g][k])
                .fold(0usize, usize::saturating_add)
        };
        let k = if long_tile {
            1
        } else {
            (1..ROW_NODE_COUNTS.len())
                .fold(0, |best, k| if total(k) < total(best) { k } else { best })
        };
        tile_nodes[t] = ROW_NODE_COUNTS[k] as u32;
        again.extend(
            rows.iter()
                .filter(|&&g| row_nodes[g] != tile_nodes[t])
                .map(|&g| (g, ROW_NODE_COUNTS[k])),
        );
    }
    (tile_nodes, again)
}

/// The tiles of a chunk: where group 0 is a row and the first group whose start is offset
/// from it perpendicular to the row (the next row of the grid, `stride` groups on) is the same
/// row shifted, groups are tiled by [`TILE_ROWS`] rows of the grid at that stride (column
/// blocks side by side), and every tile whose rows are all that row shifted by whole steps
/// (to 1e-6 of the row's length) and that has at least [`TILE_MIN_ROWS`] rows is kept. Points
/// in any other order (robots, random observers) have none.
pub fn chunk_tiles(points: &[DVec3]) -> Vec<[u32; 4]> {
    let n_groups = points.len() / GROUP; // whole groups only
    let row = |g: usize| -> Option<(DVec3, DVec3)> {
        let pts = &points[g * GROUP..(g + 1) * GROUP];
        evenly_spaced_segment(pts).then(|| (pts[0], pts[GROUP - 1] - pts[0]))
    };
    let Some((start0, along)) = (n_groups > 0).then(|| row(0)).flatten() else {
        return Vec::new();
    };
    let tol = 1e-6 * along.length();
    let perpendicular =
        |off: DVec3| off.length() > tol && off.dot(along).abs() <= tol * off.length();
    // The first group that starts off the line of group 0 begins the next row of the grid.
    let Some(stride) = (1..n_groups).find(|&g| {
        let off = points[g * GROUP] - start0;
        off.cross(along).length() > tol * along.length()
    }) else {
        return Vec::new();
    };
    if !perpendicular(points[stride * GROUP] - start0) {
        return Vec::new();
    }
    let grid_rows = n_groups / stride;
    // Every candidate tile (band of rows, column block) checked on all cores; collected in
    // order, so the plan does not depend on the number of threads.
    let bands: Vec<usize> = (0..grid_rows)
        .step_by(TILE_ROWS)
        .filter(|&band| TILE_ROWS.min(grid_rows - band) >= TILE_MIN_ROWS)
        .collect();
    (0..bands.len() * stride)
        .into_par_iter()
        .filter_map(|c| {
            let (band, col) = (bands[c / stride], c % stride);
            let rows = TILE_ROWS.min(grid_rows - band);
            let first = band * stride + col;
            let (p0, u) = row(first)?;
            let (p1, u1) = row(first + stride)?;
            let step = p1 - p0;
            // Rows 0 and 1 define the step; every further row must be row 0 shifted by it.
            let whole = perpendicular(step)
                && (u1 - u).length() <= tol
                && (2..rows).all(|r| {
                    row(first + r * stride).is_some_and(|(pr, ur)| {
                        (ur - u).length() <= tol && (pr - (p0 + step * r as f64)).length() <= tol
                    })
                });
            whole.then_some([first as u32, stride as u32, rows as u32, 0])
        })
        .collect::<Vec<_>>()
        .into_iter()
        .enumerate()
        .map(|(slot, [first, stride, rows, _])| [first, stride, rows, slot as u32])
        .collect()
}

/// The tile list and orders of each magnet for one tile, `None` where it is not interpolated
/// over the tile (its rows then follow their own modes), and the tile's nodes along its rows:
/// 16 where they let more magnets take the tile at a lower cost, counting 8 x `u` evaluations
/// for each magnet that takes it and 16 a row (a long row) for each that does not.
fn tile_mode(
    actuator: &Actuator,
    points: &[DVec3],
    [first, stride, rows, _slot]: [u32; 4],
    long_rows: bool,
    out: &mut [Option<(PlanList, [u32; 3])>],
) -> u32 {
    // The first row runs from p0 to p1; the last row starts at q0.
    let last_row = first as usize + (rows as usize - 1) * stride as usize;
    let start = first as usize * GROUP;
    let (p0, p1, q0) = (
        points[start],
        points[start + GROUP - 1],
        points[last_row * GROUP],
    );
    let (u, v) = (p1 - p0, q0 - p0);
    let centre = p0 + 0.5 * (u + v);
    let radius = 0.5 * (u + v).length() * (1.0 + 1e-6) + 1e-9 * centre.length();
    let mode = |magnet, u_nodes| -> Option<(PlanList, [u32; 3])> {
        if !tile_interp_allowed(magnet, centre, 0.5 * u.length(), 0.5 * v.length(), u_nodes) {
            return None;
        }
        let closest = (centre - magnet.position).length() - radius;
        match plan_for_ball(magnet, centre, radius) {
            // Beyond or across the switch: the dipole sum at every node, of the orders its
            // closest point needs at the nodes' target (far_field::NODE_GL_TARGET), where
            // they exist.
            FieldMode::Far(_) | FieldMode::Mixed(_) => {
                gl_node_orders(magnet, closest).map(|m| (PlanList::FarTile, m))
            }
            FieldMode::Near => Some((PlanList::NearTile, [0, 0, 0])),
            _ => None,
        }
    };
    let cost = |modes: &[Option<(PlanList, [u32; 3])>], u_nodes: usize| -> usize {
        modes
            .iter()
            .map(|m| {
                if m.is_some() {
                    INTERP_NODES * u_nodes
                } else {
                    rows as usize * ROW_NODE_COUNTS[1]
                }
            })
            .sum()
    };
    let u8 = ROW_NODE_COUNTS[0];
    for (magnet, out) in actuator.magnets.iter().zip(out.iter_mut()) {
        *out = mode(magnet, u8);
    }
    if !long_rows || out.iter().all(Option::is_some) {
        return u8 as u32;
    }
    let u16 = ROW_NODE_COUNTS[1];
    let long: Vec<_> = actuator.magnets.iter().map(|m| mode(m, u16)).collect();
    let takers = |modes: &[Option<_>]| modes.iter().filter(|m| m.is_some()).count();
    if takers(&long) > takers(out) && cost(&long, u16) < cost(out, u8) {
        out.copy_from_slice(&long);
        return u16 as u32;
    }
    u8 as u32
}

/// The points a row's `modes` evaluate for the magnets that do not take it from a tile
/// (`tiled`): 64 per magnet evaluated directly, `nodes` per magnet interpolated.
fn points_evaluated(modes: &[FieldMode], tiled: &[bool], nodes: usize) -> usize {
    modes
        .iter()
        .zip(tiled)
        .filter(|(_, &t)| !t)
        .map(|(m, _)| match m {
            FieldMode::FarInterp(_) | FieldMode::NearInterp => nodes,
            _ => GROUP,
        })
        .sum()
}

/// The mode of each magnet for one group of points, the Chebyshev nodes of its row
/// interpolation, and per node count of [`ROW_NODE_COUNTS`] the points evaluated for the
/// magnets that do not take the row from a tile (`tiled`; [`points_evaluated`]), `usize::MAX`
/// where not found: 16 nodes where every magnet that evaluates the row takes 8 (a tile's
/// plan finds it where it needs it), and both with `force`. The node count is `force`, else
/// the cheapest (the fewer nodes on a tie).
fn group_modes(
    actuator: &Actuator,
    group: &[DVec3],
    tiled: &[bool],
    force: Option<usize>,
    long_rows: bool,
    out: &mut [FieldMode],
) -> (u32, [usize; 2]) {
    let (lo, hi) = group.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let centre = 0.5 * (lo + hi);
    // Margin for the float32 rounding of the points and of the per-point test.
    let radius = 0.5 * (hi - lo).length() * (1.0 + 1e-6) + 1e-9 * centre.length();
    let segment = evenly_spaced_segment(group);
    let half_length = 0.5 * (group[group.len() - 1] - group[0]).length();
    // The mode of a magnet whose own mode (by distance) is `mode` where its row is
    // interpolated from `nodes` nodes if allowed.
    let with_nodes = |magnet, mode: FieldMode, nodes: usize| -> FieldMode {
        if !(segment && interp_allowed(magnet, centre, half_length, nodes)) {
            return mode;
        }
        let closest = (centre - magnet.position).length() - radius;
        match mode {
            // A row beyond or across the switch: the dipole sum at the nodes, of the orders
            // its closest point needs at the nodes' target (far_field::NODE_GL_TARGET, so
            // that the interpolant holds the far tolerance everywhere), where they exist.
            FieldMode::Far(_) | FieldMode::Mixed(_) => match gl_node_orders(magnet, closest) {
                Some(m) => FieldMode::FarInterp(m),
                None => mode,
            },
            FieldMode::Near => FieldMode::NearInterp,
            other => other,
        }
    };
    let mode_with =
        |magnet, nodes| with_nodes(magnet, plan_for_ball(magnet, centre, radius), nodes);
    let mut costs = [usize::MAX; 2];
    let mut nodes = force.unwrap_or(ROW_NODE_COUNTS[0]);
    for (magnet, out) in actuator.magnets.iter().zip(out.iter_mut()) {
        *out = mode_with(magnet, nodes);
    }
    if force.is_some() {
        return (nodes as u32, costs);
    }
    costs[0] = points_evaluated(out, tiled, nodes);
    let open = tiled.iter().filter(|&&t| !t).count();
    // More nodes where some magnet evaluates the row directly with fewer.
    if long_rows && segment && costs[0] > nodes * open {
        let more = ROW_NODE_COUNTS[1];
        let modes: Vec<FieldMode> = actuator
            .magnets
            .iter()
            .map(|m| mode_with(m, more))
            .collect();
        costs[1] = points_evaluated(&modes, tiled, more);
        if costs[1] < costs[0] {
            nodes = more;
            out.copy_from_slice(&modes);
        }
    }
    (nodes as u32, costs)
}

#[cfg(test)]
mod tests;

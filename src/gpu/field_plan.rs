//! CPU-side planning of the field kernel, testable without a GPU: for each magnet, which
//! groups of 64 points go to which work list ([`PlanList`]), with their Gauss-Legendre orders.

use glam::DVec3;
use rayon::prelude::*;

use super::field::GROUP;
use super::kernel::PlanList;
use crate::physics::far_field::{gl_orders_within_target, plan_for_ball, FieldMode};
use crate::physics::interp::{
    evenly_spaced_segment, interp_allowed, tile_interp_allowed, TILE_MIN_ROWS, TILE_ROWS,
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
}

/// Work items of a chunk: for each magnet and mode, the workgroups (of [`GROUP`] consecutive
/// points) and their orders. Far groups whose points are an evenly spaced segment (grid rows)
/// are interpolated from Chebyshev nodes where [`interp_allowed`] says so. The tiles of
/// [`plan_chunk`] are not used: every group is in one list of every magnet.
pub fn plan_groups(actuator: &Actuator, points: &[DVec3]) -> Vec<[Vec<[u32; 4]>; PlanList::COUNT]> {
    plan_with(actuator, points, false).lists
}

/// The plan of a chunk as the field kernel runs it: [`plan_groups`]' lists, and where rows of
/// a grid are stacked at an even step perpendicular to them ([`chunk_tiles`]), tiles of up to
/// [`TILE_ROWS`] rows interpolated over their rectangle for the magnets far enough
/// ([`tile_interp_allowed`]; docs/gpu.md, "Tiles of rows").
pub fn plan_chunk(actuator: &Actuator, points: &[DVec3]) -> ChunkPlan {
    plan_with(actuator, points, true)
}

fn plan_with(actuator: &Actuator, points: &[DVec3], tiled: bool) -> ChunkPlan {
    let n_mag = actuator.magnets.len();
    let mut plan = ChunkPlan {
        lists: (0..n_mag).map(|_| Default::default()).collect(),
        tiles: Vec::new(),
    };
    if n_mag == 0 {
        return plan;
    }
    // The modes of every group and magnet on all cores (the plan of a 1 Mi-point chunk took
    // 20-30 ms on one core while the device waited), then gathered into the lists in group
    // order, so that the lists do not depend on the number of threads.
    let mut modes = vec![FieldMode::Near; points.len().div_ceil(GROUP) * n_mag];
    modes
        .par_chunks_mut(n_mag)
        .zip(points.par_chunks(GROUP))
        .for_each(|(out, group)| group_modes(actuator, group, out));
    // Per tile and magnet, the tile list and orders where the magnet interpolates over it.
    let tiles = if tiled {
        chunk_tiles(points)
    } else {
        Vec::new()
    };
    let mut tile_modes: Vec<Option<(PlanList, [u32; 3])>> = vec![None; tiles.len() * n_mag];
    tile_modes
        .par_chunks_mut(n_mag)
        .zip(tiles.par_iter())
        .for_each(|(out, tile)| tile_mode(actuator, points, *tile, out));
    // Which groups each magnet takes from a tile.
    let n_groups = points.len().div_ceil(GROUP);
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
/// over the tile (its rows then follow their own modes).
fn tile_mode(
    actuator: &Actuator,
    points: &[DVec3],
    [first, stride, rows, _slot]: [u32; 4],
    out: &mut [Option<(PlanList, [u32; 3])>],
) {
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
    for (magnet, out) in actuator.magnets.iter().zip(out) {
        *out = None;
        if !tile_interp_allowed(magnet, centre, 0.5 * u.length(), 0.5 * v.length()) {
            continue;
        }
        let closest = (centre - magnet.position).length() - radius;
        *out = match plan_for_ball(magnet, centre, radius) {
            FieldMode::Far(n) => Some((PlanList::FarTile, n)),
            FieldMode::Near => Some((PlanList::NearTile, [0, 0, 0])),
            // Across the switch: the dipole sum at every node, of the orders its closest
            // point needs (so that it holds the far tolerance everywhere), where they exist.
            FieldMode::Mixed(_) => {
                gl_orders_within_target(magnet, closest).map(|m| (PlanList::FarTile, m))
            }
            _ => None,
        };
    }
}

/// The mode of each magnet for one group of points.
fn group_modes(actuator: &Actuator, group: &[DVec3], out: &mut [FieldMode]) {
    let (lo, hi) = group.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let centre = 0.5 * (lo + hi);
    // Margin for the float32 rounding of the points and of the per-point test.
    let radius = 0.5 * (hi - lo).length() * (1.0 + 1e-6) + 1e-9 * centre.length();
    let segment = evenly_spaced_segment(group);
    let half_length = 0.5 * (group[group.len() - 1] - group[0]).length();
    for (magnet, out) in actuator.magnets.iter().zip(out) {
        let mut mode = plan_for_ball(magnet, centre, radius);
        if segment && interp_allowed(magnet, centre, half_length) {
            let closest = (centre - magnet.position).length() - radius;
            mode = match mode {
                FieldMode::Far(n) => FieldMode::FarInterp(n),
                FieldMode::Near => FieldMode::NearInterp,
                // A row across the switch: the dipole sum at the nodes, of the orders its
                // closest point needs (so that it holds the far tolerance everywhere).
                FieldMode::Mixed(n) => match gl_orders_within_target(magnet, closest) {
                    Some(m) => FieldMode::FarInterp(m),
                    None => FieldMode::Mixed(n),
                },
                other => other,
            };
        }
        *out = mode;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;

    #[test]
    fn every_group_goes_to_exactly_one_list_per_magnet() {
        let scene = Scene::default_scene();
        // A 64-point row of 1 cm per group, above the right magnet of system 1 (x = 1.79 cm),
        // from just above it (z = 1.5 cm, within 2 sizes of its centre) to 21 cm.
        let points: Vec<DVec3> = (0..40)
            .flat_map(|row| {
                let z = 0.015 + 0.005 * row as f64;
                (0..64).map(move |i| DVec3::new(0.013 + 0.01 * i as f64 / 63.0, 0.0, z))
            })
            .collect();
        let lists = plan_groups(&scene.actuator, &points);
        assert_eq!(lists.len(), scene.actuator.magnets.len());
        let groups = points.len() / GROUP;
        let mut used = [0usize; PlanList::COUNT];
        for per_magnet in &lists {
            let mut seen = vec![0u32; groups];
            for (k, list) in per_magnet.iter().enumerate() {
                used[k] += list.len();
                for it in list {
                    seen[it[0] as usize] += 1;
                }
            }
            assert!(seen.iter().all(|&s| s == 1), "{seen:?}");
        }
        // Both the closed form (near) and the interpolated dipole sum (far) are planned.
        assert!(used[PlanList::Near as usize] + used[PlanList::NearInterp as usize] > 0);
        assert!(used[PlanList::FarInterp as usize] > 0, "{used:?}");
    }

    /// A grid of `nu` x `nv` points of pitch 0.05 mm at height `z` above the default actuator,
    /// row by row.
    fn grid(nu: usize, nv: usize, z: f64) -> Vec<DVec3> {
        (0..nv)
            .flat_map(|j| {
                (0..nu).map(move |i| DVec3::new(5e-5 * i as f64 - 0.0064, 5e-5 * j as f64, z))
            })
            .collect()
    }

    #[test]
    fn grid_rows_are_tiled_by_bands_of_whole_rows() {
        // 128 x 75 points: two groups per grid row; bands of 32, 32 and 11 rows.
        let tiles = chunk_tiles(&grid(128, 75, 0.06));
        let want: Vec<[u32; 4]> = [0u32, 32, 64]
            .iter()
            .flat_map(|&band| {
                let rows = (75 - band).min(TILE_ROWS as u32);
                (0..2).map(move |col| [band * 2 + col, 2, rows, 0])
            })
            .enumerate()
            .map(|(slot, [first, stride, rows, _])| [first, stride, rows, slot as u32])
            .collect();
        assert_eq!(tiles, want);
        // A last band of 8 rows is too short; a grid of 100 points per row has groups across
        // rows; shuffled points and a line of points have no grid.
        assert_eq!(chunk_tiles(&grid(64, 40, 0.06)).len(), 1);
        assert!(chunk_tiles(&grid(100, 64, 0.06)).is_empty());
        let mut shuffled = grid(128, 64, 0.06);
        shuffled.swap(200, 7000);
        assert_eq!(
            chunk_tiles(&shuffled).len(),
            2,
            "the two tiles of the swapped points are gone"
        );
        let line: Vec<DVec3> = (0..64 * 40)
            .map(|i| DVec3::new(1e-5 * i as f64, 0.0, 0.06))
            .collect();
        assert!(chunk_tiles(&line).is_empty());
        // Rows whose step is not perpendicular to them (a sheared grid) are not tiled.
        let sheared: Vec<DVec3> = grid(64, 40, 0.06)
            .into_iter()
            .enumerate()
            .map(|(k, p)| p + DVec3::X * 1e-5 * (k / 64) as f64)
            .collect();
        assert!(chunk_tiles(&sheared).is_empty());
    }

    #[test]
    fn tiled_plans_cover_every_group_once_per_magnet() {
        let scene = Scene::default_scene();
        // From just above the magnets (tiles refused, rows and points instead) to far above.
        for z in [0.012, 0.03, 0.06, 0.15] {
            let points = grid(256, 70, z);
            let plan = plan_chunk(&scene.actuator, &points);
            assert_eq!(plan.tiles.len(), 8);
            let groups = points.len() / GROUP;
            let mut tiled = 0;
            for per_magnet in &plan.lists {
                let mut seen = vec![0u32; groups];
                for (k, list) in per_magnet.iter().enumerate() {
                    for it in list {
                        if PlanList::ALL[k].tiled() {
                            tiled += 1;
                            let [first, stride, rows, _] = plan.tiles[it[0] as usize];
                            for r in 0..rows {
                                seen[(first + r * stride) as usize] += 1;
                            }
                        } else {
                            seen[it[0] as usize] += 1;
                        }
                    }
                }
                assert!(seen.iter().all(|&s| s == 1), "z = {z}: {seen:?}");
            }
            // Far above, every magnet takes every tile; plan_groups never does.
            if z >= 0.06 {
                assert_eq!(tiled, 8 * scene.actuator.magnets.len(), "z = {z}");
            }
            let rows_only = plan_groups(&scene.actuator, &points);
            assert!(rows_only
                .iter()
                .all(|l| l[PlanList::FarTile as usize].is_empty()
                    && l[PlanList::NearTile as usize].is_empty()));
        }
    }
}

//! Tests of `gpu::field_plan`.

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
    let lists = plan_groups(&scene.actuator, &points).lists;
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

#[test]
fn long_rows_take_16_nodes_where_8_do_not_serve() {
    use crate::physics::interp::LONG_ROW_NODES;
    let scene = Scene::default_scene();
    let n_mag = scene.actuator.magnets.len();
    // Rows of 64 points over 1 cm (a 256-wide slice of a 4 cm box), 3 to 7 cm above the
    // actuator: too long for 8 nodes nearby, not for 16.
    let long: Vec<DVec3> = (0..40)
        .flat_map(|row| {
            let z = 0.03 + 0.001 * row as f64;
            (0..64).map(move |i| DVec3::new(-0.005 + 0.01 * i as f64 / 63.0, 0.0, z))
        })
        .collect();
    let plan = plan_groups(&scene.actuator, &long);
    let interpolated = |g: usize| {
        plan.lists
            .iter()
            .filter(|l| {
                l[PlanList::FarInterp as usize]
                    .iter()
                    .chain(&l[PlanList::NearInterp as usize])
                    .any(|it| it[0] as usize == g)
            })
            .count()
    };
    let long_rows = (0..40).filter(|&g| plan.row_nodes[g] == LONG_ROW_NODES as u32);
    assert!(long_rows.clone().count() >= 20, "{:?}", plan.row_nodes);
    for g in long_rows {
        // A row of 16 nodes is cheaper than its rows of 8: more magnets interpolated.
        let rows_of_8 = (0..n_mag)
            .filter(|&m| {
                let c = 0.5 * (long[64 * g] + long[64 * g + 63]);
                interp_allowed(&scene.actuator.magnets[m], c, 0.005, INTERP_NODES)
            })
            .count();
        assert!(interpolated(g) > rows_of_8, "row {g}");
        assert!(
            16 * interpolated(g) + 64 * (n_mag - interpolated(g))
                < 8 * rows_of_8 + 64 * (n_mag - rows_of_8)
        );
    }
    // Rows of 0.5 mm (the 1024-wide bench plane's pitch is finer still) keep 8 nodes, and
    // so do points that are no row.
    let short: Vec<DVec3> = long
        .iter()
        .map(|p| DVec3::new(p.x * 0.05, p.y, p.z))
        .collect();
    assert!(plan_groups(&scene.actuator, &short)
        .row_nodes
        .iter()
        .all(|&k| k == INTERP_NODES as u32));
    let mut scattered = long.clone();
    scattered.swap(5, 70);
    let plan = plan_groups(&scene.actuator, &scattered);
    assert_eq!(plan.row_nodes[0], INTERP_NODES as u32);
    assert_eq!(plan.row_nodes[1], INTERP_NODES as u32);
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
        let rows_only = plan_groups(&scene.actuator, &points).lists;
        assert!(rows_only
            .iter()
            .all(|l| l[PlanList::FarTile as usize].is_empty()
                && l[PlanList::NearTile as usize].is_empty()));
    }
}

/// Scattered points (a grid 1.2 cm above the magnets, jittered off its rows): every
/// magnet evaluates all 64 points of every group, so the plan evaluates as many fields as
/// there are points times magnets.
#[test]
fn points_evaluated_counts_the_direct_evaluations_of_scattered_points() {
    let a = Scene::default_scene().actuator;
    let mut scattered = grid(128, 40, 0.012);
    for (k, p) in scattered.iter_mut().enumerate() {
        p.y += 1e-4 * ((k * 7919) % 13) as f64;
    }
    let plan = plan_chunk(&a, &scattered);
    assert!(plan.tiles.is_empty() && !plan.uses_long_rows());
    assert_eq!(
        plan.points_evaluated(),
        scattered.len() * a.magnets.len(),
        "{:?}",
        plan.row_nodes
    );
    // The same grid on its rows, 6 cm up: interpolated, far fewer.
    let rows = plan_chunk(&a, &grid(128, 40, 0.06));
    assert!(rows.points_evaluated() < scattered.len() * a.magnets.len() / 4);
}

/// A single run's plan (docs/gpu.md, "Long rows only where they pay"): on the 256 x 256
/// bench plane long rows save fewer evaluations than their pipelines cost and the plan
/// keeps rows of 8 alone; on a coarse slice of a 4 cm box they save more, and it is the
/// throughput plan.
#[test]
fn single_runs_take_long_rows_only_where_they_pay() {
    let a = Scene::default_scene().actuator;
    let fine = crate::grid::bench_plane(256, 256).points();
    let long = plan_chunk(&a, &fine);
    let short = plan_chunk_paying(&a, &fine);
    assert!(long.uses_long_rows());
    assert!(!short.uses_long_rows(), "{:?}", short.row_nodes);
    let extra = long.kernels().difference(&short.kernels()).count();
    let saved = short.points_evaluated() - long.points_evaluated();
    assert!(
        extra > 0 && saved > 0 && saved < extra * PIPELINE_COST_IN_EVALUATIONS,
        "saved {saved} with {extra} pipelines"
    );
    // Rows of 8 alone over the same tiles.
    assert_eq!(short.tiles, long.tiles);
    // A chunk of the smallest default size (fieldmap::MIN_MAP_CHUNK_POINTS, 1024 rows of
    // 256) 4 cm above the actuator, rows as long as a 256^3 map's of a 4 cm box: 1 cm.
    // (A 256^3 map's own chunks are four times larger.)
    let coarse: Vec<DVec3> = (0..1024)
        .flat_map(|j| {
            (0..256).map(move |i| {
                let (x, y) = (
                    -0.02 + 0.04 * i as f64 / 255.0,
                    -0.02 + 0.04 * j as f64 / 1023.0,
                );
                DVec3::new(x, y, 0.04)
            })
        })
        .collect();
    let long = plan_chunk(&a, &coarse);
    let paying = plan_chunk_paying(&a, &coarse);
    let short = plan_with(&a, &coarse, true, false);
    let extra = long.kernels().difference(&short.kernels()).count();
    let saved = short.points_evaluated() - long.points_evaluated();
    assert!(
        saved >= extra * PIPELINE_COST_IN_EVALUATIONS,
        "saved {saved} with {extra} pipelines"
    );
    assert!(paying.uses_long_rows());
    assert_eq!(paying, long);
}

//! CPU-side planning of the field kernel, testable without a GPU: for each magnet, which
//! groups of 64 points go to which work list ([`PlanList`]), with their Gauss-Legendre orders.

use glam::DVec3;
use rayon::prelude::*;

use super::field::GROUP;
use super::kernel::PlanList;
use crate::physics::far_field::{gl_orders_within_target, plan_for_ball, FieldMode};
use crate::physics::interp::{evenly_spaced_segment, interp_allowed};
use crate::physics::Actuator;

/// Work items of a chunk: for each magnet and mode, the workgroups (of [`GROUP`] consecutive
/// points) and their orders. Far groups whose points are an evenly spaced segment (grid rows)
/// are interpolated from Chebyshev nodes where [`interp_allowed`] says so.
pub fn plan_groups(actuator: &Actuator, points: &[DVec3]) -> Vec<[Vec<[u32; 4]>; PlanList::COUNT]> {
    let n_mag = actuator.magnets.len();
    let mut lists: Vec<[Vec<[u32; 4]>; PlanList::COUNT]> =
        (0..n_mag).map(|_| Default::default()).collect();
    if n_mag == 0 {
        return lists;
    }
    // The modes of every group and magnet on all cores (the plan of a 1 Mi-point chunk took
    // 20-30 ms on one core while the device waited), then gathered into the lists in group
    // order, so that the lists do not depend on the number of threads.
    let mut modes = vec![FieldMode::Near; points.len().div_ceil(GROUP) * n_mag];
    modes
        .par_chunks_mut(n_mag)
        .zip(points.par_chunks(GROUP))
        .for_each(|(out, group)| group_modes(actuator, group, out));
    for (g, per_magnet) in modes.chunks(n_mag).enumerate() {
        for (m, mode) in per_magnet.iter().enumerate() {
            let (list, n) = PlanList::of(*mode);
            lists[m][list as usize].push([g as u32, n[0], n[1], n[2]]);
        }
    }
    lists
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
}

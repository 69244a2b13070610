//! The swarm's tiled field interpolation (src/swarm/field_tiles.rs) against the direct f64
//! closed form: on random magnets and random workspaces (plane and slab, rectangle and circle)
//! the interpolant must match the direct field within the bound the tiling is chosen by.

use glam::DVec3;

use crate::common::{fro, Rng};
use magswarm::analysis::plane::Plane;
use magswarm::physics::interp::INTERP_TARGET;
use magswarm::physics::{Actuator, FieldSample};
use magswarm::scene::Scene;
use magswarm::swarm::field_tiles::{FieldTiles, MAX_TILE_NODES};
use magswarm::swarm::model::{Boundary, Confinement, FieldEvaluation, Workspace};

fn rel_err(f: &FieldSample, d: &FieldSample) -> (f64, f64) {
    (
        (f.b - d.b).length() / d.b.length(),
        fro(f.jacobian - d.jacobian) / fro(d.jacobian),
    )
}

/// A random point the centre of a robot of radius `r` could occupy in `ws` (plane
/// coordinates).
fn random_point(rng: &mut Rng, ws: &Workspace, r: f64) -> DVec3 {
    let [hu, hv] = ws.boundary.half_extent();
    let hw = ws.w_limits(r)[1];
    loop {
        let q = DVec3::new(
            rng.uniform(-hu, hu),
            rng.uniform(-hv, hv),
            rng.uniform(-hw, hw),
        );
        if ws.boundary.holds(q.x, q.y, 0.0) {
            return q;
        }
    }
}

#[test]
fn tiled_interpolant_matches_the_direct_field_within_its_bound() {
    let mut rng = Rng::fresh("tiled_interpolant_matches_the_direct_field_within_its_bound");
    let mut worst: f64 = 0.0;
    let mut tiled = 0;
    for case in 0..16 {
        let size = rng.uniform(0.005, 0.02);
        let magnets: Vec<_> = (0..1 + case % 3).map(|_| rng.magnet(size, 0.02)).collect();
        let a = Actuator { magnets };
        let normal = rng.unit_vector();
        let u = normal.any_orthonormal_vector();
        let dist = size * rng.uniform(3.0, 12.0);
        let ws = Workspace {
            plane: Plane::new(
                rng.unit_vector() * 0.02 + normal * (0.02 + dist),
                u,
                normal.cross(u),
            )
            .unwrap(),
            confinement: if case % 2 == 0 {
                Confinement::Plane
            } else {
                Confinement::Slab {
                    gap: rng.uniform(3e-4, 2e-3),
                }
            },
            boundary: if case % 4 < 2 {
                Boundary::Rectangle {
                    size: [rng.uniform(0.005, 0.03), rng.uniform(0.005, 0.03)],
                }
            } else {
                Boundary::Circle {
                    radius: rng.uniform(0.003, 0.015),
                }
            },
            obstacles: vec![],
            friction: 0.0,
        };
        // Robots a few tens of um thinner than a slab, as in Fig. 19.
        let r = match ws.confinement {
            Confinement::Plane => 0.0,
            Confinement::Slab { gap } => 0.5 * gap - rng.uniform(2e-5, 1.5e-4),
        };
        if (0..200).any(|_| a.contains(ws.from_plane(random_point(&mut rng, &ws, r)))) {
            continue;
        }
        let Some(tiles) = FieldTiles::plan(&a, &ws, r, MAX_TILE_NODES) else {
            eprintln!("case {case}: no tiling meets the bound");
            continue;
        };
        tiled += 1;
        assert!(tiles.holds(&a, &ws));
        let nodes = tiles.node_points(&ws);
        // Each magnet alone (the bound is per magnet, relative to its own field), then all.
        for m in &a.magnets {
            let single = Actuator { magnets: vec![*m] };
            let values: Vec<FieldSample> = nodes.iter().map(|p| single.field(*p)).collect();
            for _ in 0..400 {
                let q = random_point(&mut rng, &ws, r);
                let f = tiles.interpolate(&values, q);
                let (eb, ej) = rel_err(&f, &single.field(ws.from_plane(q)));
                worst = worst.max(eb).max(ej);
                assert!(
                    eb <= INTERP_TARGET && ej <= INTERP_TARGET,
                    "case {case}: B {eb:e}, J {ej:e} at {q} ({})",
                    tiles.describe()
                );
            }
        }
        eprintln!(
            "case {case}: {} ({:?}); worst bound {:.2e}",
            tiles.describe(),
            ws.confinement,
            tiles.worst_bound(&a, &ws)
        );
    }
    eprintln!(
        "{tiled} tiled workspaces: worst relative error {worst:.3e} (bound {INTERP_TARGET:e})"
    );
    assert!(
        tiled >= 6,
        "only {tiled} of 16 random workspaces could be tiled"
    );
}

/// The paper's actuator scene: the tiling `auto` picks (the one `interpolated` forces), none
/// under `direct`, and the interpolated field against the direct one over the workspace. The
/// bound is per magnet, relative to that magnet's field, so the error of the sum is bounded
/// relative to the sum of the magnets' |B| and |J| (the four fields partly cancel).
#[test]
fn paper_scene_tiling() {
    let scene = Scene::paper_scene();
    let ws = scene.swarm.as_ref().unwrap().workspace.clone();
    let a = &scene.actuator;
    assert!(FieldTiles::for_run(a, &ws, FieldEvaluation::Direct, 250e-6).is_none());
    let tiles = FieldTiles::for_run(a, &ws, FieldEvaluation::Auto, 250e-6).unwrap();
    let forced = FieldTiles::for_run(a, &ws, FieldEvaluation::Interpolated, 250e-6).unwrap();
    assert_eq!(tiles, forced);
    eprintln!("paper scene: {}", tiles.describe());
    assert!(tiles.n_nodes() <= 50_000);
    let values: Vec<FieldSample> = tiles.node_points(&ws).iter().map(|p| a.field(*p)).collect();
    let mut rng = Rng::fresh("paper_scene_tiling");
    let mut worst: f64 = 0.0;
    for _ in 0..4000 {
        let q = random_point(&mut rng, &ws, 0.0);
        let p = ws.from_plane(q);
        let f = tiles.interpolate(&values, q);
        let d = a.field(p);
        let scale_b: f64 = a.magnets.iter().map(|m| m.field(p).b.length()).sum();
        let scale_j: f64 = a.magnets.iter().map(|m| fro(m.field(p).jacobian)).sum();
        let eb = (f.b - d.b).length() / scale_b;
        let ej = fro(f.jacobian - d.jacobian) / scale_j;
        worst = worst.max(eb).max(ej);
    }
    eprintln!("paper scene: worst error of B and J relative to the magnets' sums {worst:.3e}");
    assert!(worst <= INTERP_TARGET);
    // Moving the actuator 2 cm towards the workspace breaks the bound for this tiling.
    let mut near = a.clone();
    for m in &mut near.magnets {
        m.position.z += 0.02;
    }
    assert!(!tiles.holds(&near, &ws));
}

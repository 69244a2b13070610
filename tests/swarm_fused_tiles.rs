//! The fused kernel with the field interpolated over the workspace tiles
//! (`multi_step_tiles_main` in shaders/swarm_step.wgsl, docs/gpu.md "Many steps per dispatch"):
//! where the per-step path interpolates every group (robots packed within a block of 2 x 2
//! tiles) the fused steps are its steps bit for bit, whatever the steps per dispatch, in a plane
//! and in a slab; a setting beyond the device's limit is refused. The fused path's agreement
//! with its f64 twin, robots spread over the whole workspace included, is checked in
//! tests/swarm_tiles.rs. Fresh random starts, Brownian kicks on. Skipped loudly without an
//! adapter (required in CI).

use crate::common;
use crate::swarm_fused::{advanced, bits};

use glam::DVec3;

use magswarm::gpu::swarm::{SwarmPipeline, SwarmRun};
use magswarm::scene::Scene;
use magswarm::swarm::model::{Confinement, FieldEvaluation};
use magswarm::swarm::run::SwarmSetup;

/// `robots` starts packed in a 1.5 mm square at a random place of the default scene's
/// workspace (a tile is 2.5 mm or more: every group of 64 lies within 2 x 2 tiles, where the
/// per-step path interpolates), Brownian kicks on, the field interpolated.
fn packed(rng: &mut common::Rng, confinement: Confinement, robots: usize) -> SwarmSetup {
    let scene = Scene::default_scene();
    let mut spec = scene.swarm.clone().unwrap();
    spec.populations.truncate(1);
    spec.simulation.brownian = true;
    spec.simulation.field = FieldEvaluation::Interpolated;
    spec.workspace.confinement = confinement;
    let ws = spec.workspace.clone();
    let r = spec.populations[0].radius;
    let [hu, hv] = ws.boundary.half_extent();
    let [w0, w1] = ws.w_limits(r);
    let half = 0.75e-3;
    let c = DVec3::new(
        rng.uniform(-hu + 2e-3, hu - 2e-3),
        rng.uniform(-hv + 2e-3, hv - 2e-3),
        0.0,
    );
    let starts = (0..robots)
        .map(|_| {
            let d = DVec3::new(rng.uniform(-half, half), rng.uniform(-half, half), 0.0);
            let w = if w1 > w0 { rng.uniform(w0, w1) } else { 0.0 };
            ws.from_plane(c + d + DVec3::new(0.0, 0.0, w))
        })
        .collect();
    let pop = spec.populations[0].with_starts(starts);
    SwarmSetup::prepare(&scene.actuator, &spec, Some(std::slice::from_ref(&pop))).0
}

#[test]
fn fused_tile_steps_are_the_per_step_tile_kernels_bit_for_bit() {
    let test = "fused_tile_steps_are_the_per_step_tile_kernels_bit_for_bit";
    let Some(ctx) = common::gpu(test) else {
        return;
    };
    let pipe = SwarmPipeline::new(&ctx).unwrap();
    let mut rng = common::Rng::fresh(test);
    let actuator = Scene::default_scene().actuator;
    for confinement in [Confinement::Plane, Confinement::Slab { gap: 6e-4 }] {
        let setup = packed(&mut rng, confinement, 500);
        let new_run = || SwarmRun::new(&ctx, &pipe, &actuator, &setup).unwrap();
        let probe = new_run();
        assert!(probe.interpolating(), "{}", probe.field_evaluation());
        let limit = probe.steps_per_dispatch_limit();
        // Several dispatches at the device's limit (lavapipe's loop budget, counted with a
        // tile's copy every step).
        let steps = (2 * limit as u64 + 5).min(1500);
        eprintln!("{test}: {confinement:?}, {steps} steps, at most {limit} per dispatch");
        let per_step = bits(&advanced(&ctx, &pipe, new_run(), steps, None, true));
        for k in [None, Some(1), Some(7), Some(limit)] {
            let fused = bits(&advanced(&ctx, &pipe, new_run(), steps, k, false));
            assert_eq!(fused, per_step, "{confinement:?}: {k:?} steps per dispatch");
        }
        // The steps moved the robots (a run that did nothing would pass the comparisons).
        let start = bits(&setup.initial);
        assert_ne!(per_step[..3], start[..3]);
        let mut run = new_run();
        if limit < magswarm::gpu::swarm::MAX_STEPS_PER_DISPATCH {
            let e = run
                .set_steps_per_dispatch(Some(limit + 1))
                .unwrap_err()
                .to_string();
            assert!(e.contains(&format!("at most {limit} steps")), "{e}");
        }
    }
}

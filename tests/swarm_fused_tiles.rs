//! The fused kernel with the field interpolated over the workspace tiles
//! (`multi_step_tiles_main` in shaders/swarm_step.wgsl, docs/gpu.md "Many steps per dispatch"):
//! where the per-step path interpolates every group (robots packed within a block of 2 x 2
//! tiles) the fused steps are its steps bit for bit, whatever the steps per dispatch, in a plane
//! and in a slab; a setting beyond the device's limit is refused; batched designs follow their
//! f64 twins on their own tilings, batched or alone. The fused path's agreement with its f64
//! twin for a run of one design, robots spread over the whole workspace included, is checked
//! in tests/swarm_tiles.rs. Fresh random starts, Brownian kicks on. Skipped loudly without an
//! adapter (required in CI).

use crate::common;
use crate::common::assert_says;
use crate::swarm_fused::{advanced, bits, setups_per_design, varied_designs};

use glam::DVec3;

use magswarm::gpu::swarm::SwarmRun;
use magswarm::physics::Actuator;
use magswarm::scene::Scene;
use magswarm::swarm::batch::BatchLayout;
use magswarm::swarm::field_tiles::FieldTiles;
use magswarm::swarm::model::{Confinement, FieldEvaluation};
use magswarm::swarm::run::{CpuSwarm, SwarmSetup};
use magswarm::swarm::step::RobotState;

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
    let Some((ctx, pipe, mut rng)) = common::gpu_swarm(test) else {
        return;
    };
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
            assert_says(&e, &[&format!("at most {limit} steps")]);
        }
    }
}

/// Where the device has subgroups, the fused tile kernels copy a tile's nodes once per
/// subgroup (src/gpu/tile_copy.rs): the robots end in the same bits as with the lane-by-lane
/// copy of a device without them, robots packed (most subgroups in one tile) or spread over
/// the whole workspace (lanes of a subgroup in different tiles, which copy their own), in a
/// plane and in a slab, over several dispatches.
#[test]
fn the_subgroup_copy_of_the_tiles_changes_no_bit() {
    let test = "the_subgroup_copy_of_the_tiles_changes_no_bit";
    let Some((ctx, pipe, mut rng)) = common::gpu_swarm(test) else {
        return;
    };
    let Some(lanes) = ctx.subgroup_lanes() else {
        eprintln!(
            "\n*** {test}: SKIPPED, {} has no subgroups ***\n",
            ctx.summary
        );
        common::skips::record(test);
        return;
    };
    let mut lane_ctx = common::gpu(test).unwrap();
    lane_ctx.disable_subgroups();
    let lane_pipe = magswarm::gpu::swarm::SwarmPipeline::new(&lane_ctx).unwrap();
    let actuator = Scene::default_scene().actuator;
    for confinement in [Confinement::Plane, Confinement::Slab { gap: 6e-4 }] {
        let mut setups = vec![packed(&mut rng, confinement, 300)];
        setups.push(spread(&mut rng, &actuator, 300, Some(confinement)));
        for setup in &setups {
            let run = |ctx, pipe| {
                let r = SwarmRun::new(ctx, pipe, &actuator, setup).unwrap();
                assert!(r.interpolating(), "{}", r.field_evaluation());
                advanced(ctx, pipe, r, 300, Some(100), false)
            };
            let by_subgroup = bits(&run(&ctx, &pipe));
            assert_eq!(
                by_subgroup,
                bits(&run(&lane_ctx, &lane_pipe)),
                "{confinement:?}, subgroups of {lanes}"
            );
            assert_ne!(by_subgroup[..3], bits(&setup.initial)[..3]);
        }
    }
}

/// `robots` random starts over the whole default workspace under `actuator`, no Brownian
/// kicks, the field interpolated, in the scene's workspace or one of `confinement`.
fn spread(
    rng: &mut common::Rng,
    actuator: &Actuator,
    robots: usize,
    confinement: Option<Confinement>,
) -> SwarmSetup {
    let scene = Scene::default_scene();
    let mut spec = scene.swarm.clone().unwrap();
    spec.populations.truncate(1);
    spec.simulation.brownian = false;
    spec.simulation.field = FieldEvaluation::Interpolated;
    if let Some(c) = confinement {
        spec.workspace.confinement = c;
    }
    let ws = spec.workspace.clone();
    let r = spec.populations[0].radius;
    let [hu, hv] = ws.boundary.half_extent();
    let starts = (0..robots)
        .map(|_| {
            let q = DVec3::new(
                rng.uniform(-hu + r, hu - r),
                rng.uniform(-hv + r, hv - r),
                0.0,
            );
            ws.from_plane(q)
        })
        .collect();
    let pop = spec.populations[0].with_starts(starts);
    SwarmSetup::prepare(actuator, &spec, Some(std::slice::from_ref(&pop))).0
}

/// A batched run (design sweeps' basins) interpolates each design's field over its own tiling
/// (`batch_nodes_main` for its nodes, `multi_step_tiles_main` for its robots): every design
/// follows its f64 twin (`CpuSwarm::interpolated` on that design's tiling, nodes from the f64
/// field), and a design's robots end in the same bits batched with others or alone.
#[test]
fn batched_designs_with_tiles_follow_their_twins_whatever_their_batch() {
    let test = "batched_designs_with_tiles_follow_their_twins_whatever_their_batch";
    let Some((ctx, pipe, mut rng)) = common::gpu_swarm(test) else {
        return;
    };
    // The default actuator and two with system 2 moved by up to 3 mm: different tilings.
    let designs = varied_designs(&mut rng, 3);
    let setups = setups_per_design(&mut rng, &designs, 50, |rng, a, n| spread(rng, a, n, None));
    let steps = 100;
    let batched = |which: &[usize]| -> Vec<Vec<RobotState>> {
        let pairs: Vec<(&Actuator, &SwarmSetup)> =
            which.iter().map(|&d| (&designs[d], &setups[d])).collect();
        let layout = BatchLayout::new(&pairs).unwrap();
        let mut run = SwarmRun::new_batch(&ctx, &pipe, &layout).unwrap();
        let how = run.field_evaluation();
        assert!(how.starts_with("interpolated over each design"), "{how}");
        assert!(
            how.ends_with("designs batched per dispatch") && !how.contains("  "),
            "{how}"
        );
        run.advance(&ctx, &pipe, steps).unwrap();
        layout.split(&run.read_states(&ctx).unwrap())
    };
    let all = batched(&[0, 1, 2]);
    let alone = batched(&[1]);
    assert_eq!(bits(&all[1]), bits(&alone[0]), "design 1 batched or alone");
    for (d, got) in all.iter().enumerate() {
        let ws = &setups[d].ctx.workspace;
        let r = setups[d].pops[0].radius;
        let tiles = FieldTiles::for_run(&designs[d], ws, FieldEvaluation::Interpolated, r)
            .expect("the default workspace can be tiled");
        let mut twin = CpuSwarm::interpolated(&setups[d], tiles);
        twin.advance(&designs[d], &setups[d], steps);
        // The float32 nodes (1e-5 of each magnet's field, here from the batched kernel's closed
        // form and dipole sums) move a typical robot by tens of nanometres over 0.1 s (the
        // budget of tests/swarm_tiles.rs, gpu_tile_interpolation_matches_its_f64_twin): the
        // median must stay below 0.1 um. A fast robot's error grows with the distance it
        // travels (measured: one sent off at 8 cm/s from near the bottom wall ended 1.08 um
        // from its twin after 5.9 mm, its velocity 2.4e-4 of its magnitude off,
        // MAGSWARM_TEST_SEED=1798098989844598217): each robot within 1 um plus 1e-3 of its
        // displacement. A node or a weight of the wrong design moves robots by a good
        // fraction of their displacement, far beyond both.
        let mut errors: Vec<f64> = Vec::new();
        let (mut worst_excess, mut moved) = (f64::NEG_INFINITY, 0.0_f64);
        for ((g, t), s) in got.iter().zip(&twin.states).zip(&setups[d].initial) {
            let (e, displacement) = ((g.q - t.q).length(), (g.q - s.q).length());
            worst_excess = worst_excess.max(e - (1e-6 + 1e-3 * displacement));
            moved = moved.max(displacement);
            errors.push(e);
        }
        errors.sort_by(f64::total_cmp);
        let (median, worst) = (errors[errors.len() / 2], errors[errors.len() - 1]);
        eprintln!(
            "{test}: design {d}: gpu vs f64 twin median {median:.3e} m, worst {worst:.3e} m, \
             moved up to {moved:.3e} m"
        );
        assert!(median < 1e-7, "design {d}: median {median:e} m");
        assert!(
            worst_excess <= 0.0,
            "design {d}: a robot {worst_excess:e} m beyond 1 um + 1e-3 of its displacement"
        );
        assert!(
            moved > 1e-5,
            "design {d}: the robots moved only {moved:e} m"
        );
    }
}

//! The GPU swarm with the field interpolated over workspace tiles (shaders/swarm.wgsl
//! `tile_apply_main`) against its f64 twin (`CpuSwarm::interpolated`) and against the direct
//! f64 reference, in a plane and in a slab; and the switch back to direct evaluation when the
//! actuator moves too close for the tiling's error bound. GPU parts are skipped loudly without
//! an adapter (required in CI).

use crate::common;
use crate::common::assert_says;

use glam::DVec3;

use magswarm::engine::{simulate, SwarmEngine};
use magswarm::gpu::swarm::SwarmPipeline;
use magswarm::physics::{Actuator, FieldSample};
use magswarm::scene::Scene;
use magswarm::swarm::field_tiles::FieldTiles;
use magswarm::swarm::model::{Boundary, Confinement, FieldEvaluation, SwarmSpec};
use magswarm::swarm::run::{workspace_convergence_point, CpuSwarm, SwarmSetup};
use magswarm::swarm::step::RobotState;

/// The paper scene's actuator and robot in a 10 x 8 mm workspace around the convergence
/// point (plane, or a 0.6 mm slab), interpolation forced on.
fn spec(confinement: Confinement) -> (Scene, SwarmSpec) {
    let scene = Scene::paper_scene();
    let mut spec = scene.swarm.clone().unwrap();
    spec.workspace.boundary = Boundary::Rectangle {
        size: [0.010, 0.008],
    };
    spec.workspace.confinement = confinement;
    spec.simulation.field = FieldEvaluation::Interpolated;
    (scene, spec)
}

/// 4,096 robots packed in a 4 x 4 mm square (groups of 64 in one or two tiles: the
/// interpolation path) and 64 spread over the whole workspace (groups over many tiles: the
/// direct fallback), at random heights in a slab.
fn starts(rng: &mut common::Rng, spec: &SwarmSpec, r: f64) -> Vec<DVec3> {
    let ws = &spec.workspace;
    let [hu, hv] = ws.boundary.half_extent();
    let [w0, w1] = ws.w_limits(r);
    let mut out = Vec::new();
    for k in 0..4096 + 64 {
        let (a, b) = if k < 4096 {
            (0.002, 0.002)
        } else {
            (hu - r, hv - r)
        };
        let q = DVec3::new(rng.uniform(-a, a), rng.uniform(-b, b), rng.uniform(w0, w1));
        out.push(ws.from_plane(q));
    }
    out
}

fn positions(states: &[RobotState]) -> Vec<DVec3> {
    states.iter().map(|s| s.q).collect()
}

fn max_distance(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x - *y).length())
        .fold(0.0, f64::max)
}

/// Frames (every 25 steps over 100 steps) of an engine.
fn frames(engine: &mut SwarmEngine, actuator: &Actuator, setup: &SwarmSetup) -> Vec<Vec<DVec3>> {
    let mut out = Vec::new();
    let mut rec = |step: u64, states: &[RobotState]| -> std::io::Result<()> {
        if step > 0 {
            out.push(positions(states));
        }
        Ok(())
    };
    simulate(
        engine,
        actuator,
        setup,
        100,
        25,
        Some(&mut rec),
        &mut |_, _| {},
    )
    .unwrap();
    out
}

fn check_field(
    engine: &mut SwarmEngine,
    tiles: &FieldTiles,
    setup: &SwarmSetup,
    a: &Actuator,
    label: &str,
) {
    let SwarmEngine::Gpu { ctx, pipeline, run } = engine else {
        unreachable!()
    };
    let got = run.current_field(ctx, pipeline).unwrap();
    let states = run.read_states(ctx).unwrap();
    let ws = &setup.ctx.workspace;
    let nodes: Vec<FieldSample> = tiles.node_points(ws).iter().map(|p| a.field(*p)).collect();
    let (mut wb, mut wj) = (0.0f64, 0.0f64);
    for (g, s) in got.iter().zip(&states) {
        let want = tiles.interpolate(&nodes, s.q);
        let p = ws.from_plane(s.q);
        let sb: f64 = a.magnets.iter().map(|m| m.field(p).b.length()).sum();
        let sj: f64 = a
            .magnets
            .iter()
            .map(|m| common::fro(m.field(p).jacobian))
            .sum();
        wb = wb.max((g.b - want.b).length() / sb);
        wj = wj.max(common::fro(g.jacobian - want.jacobian) / sj);
    }
    eprintln!("{label}: gpu field at the robots vs f64 interpolant: B {wb:.2e}, J {wj:.2e}");
    assert!(wb < 2e-5 && wj < 2e-5, "{label}: B {wb:e}, J {wj:e}");
}

fn frame_distance(a: &[Vec<DVec3>], b: &[Vec<DVec3>]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| max_distance(x, y))
        .fold(0.0, f64::max)
}

#[test]
fn gpu_tile_interpolation_matches_its_f64_twin() {
    let gpu = common::gpu("gpu_tile_interpolation_matches_its_f64_twin").map(|ctx| {
        let pipe = SwarmPipeline::new(&ctx).unwrap();
        (ctx, pipe)
    });
    let mut rng = common::Rng::fresh("gpu_tile_interpolation_matches_its_f64_twin");
    for confinement in [Confinement::Plane, Confinement::Slab { gap: 6e-4 }] {
        let (scene, spec) = spec(confinement);
        let a = &scene.actuator;
        let ws = &spec.workspace;
        let r = spec.populations[0].radius;
        let pop = spec.populations[0].with_starts(starts(&mut rng, &spec, r));
        let cp = workspace_convergence_point(a, ws).map(|c| c.position);
        let setup = SwarmSetup::with_populations(&spec, std::slice::from_ref(&pop), cp);
        let tiles = FieldTiles::for_run(a, ws, FieldEvaluation::Interpolated, r)
            .expect("the paper actuator's workspace can be tiled");
        let label = format!("{confinement:?}, {}", tiles.describe());
        let mut twin = SwarmEngine::Cpu(Box::new(CpuSwarm::interpolated(&setup, tiles.clone())));
        let mut direct = SwarmEngine::cpu(&setup);
        let twin_frames = frames(&mut twin, a, &setup);
        let direct_frames = frames(&mut direct, a, &setup);
        // f64 interpolation against the direct f64 field over 0.1 s: the bound (1e-6 of each
        // magnet's field) moves a robot by at most ~1e-6 of its path (a few mm) plus the
        // equilibrium shift 1e-6 |J| / H ~ 3 um for robots that settled (none do so soon);
        // measured errors of ~1e-10 make it far smaller.
        let d_interp = frame_distance(&twin_frames, &direct_frames);
        eprintln!("{label}: f64 tiles vs f64 direct, max {d_interp:.3e} m");
        assert!(d_interp < 1e-6, "{label}: {d_interp:e} m");
        // The robots moved (the comparison is not of still robots).
        let moved = max_distance(&positions(&setup.initial), twin_frames.last().unwrap());
        assert!(moved > 1e-4, "{label}: robots moved only {moved:e} m");
        if let Some((ctx, pipe)) = &gpu {
            let mut engine = SwarmEngine::gpu(ctx, pipe, a, &setup).unwrap();
            assert!(
                engine.field_evaluation().starts_with("interpolated"),
                "{label}: {}",
                engine.field_evaluation()
            );
            // The field itself, before and after the run: the GPU's interpolated field at
            // every robot against the f64 interpolant of the f64 node values at the same
            // (float32) positions, relative to the sum of the magnets' |B| and |J| (the bound's
            // scale). Budget: the float32 field at the nodes errs by up to 1.2e-5 of |J| at
            // 2-5 magnet sizes (gpu_field; the robots are at about 3), the interpolation adds
            // at most its bound, 1e-6, and node errors average out in the weighted sums rather
            // than add up (measured 3e-7 for B, 7e-7 for J): 2e-5. A shader weight off by 1e-3
            // fails it.
            check_field(&mut engine, &tiles, &setup, a, &label);
            let gpu_frames = frames(&mut engine, a, &setup);
            check_field(&mut engine, &tiles, &setup, a, &label);
            // Over 0.1 s the robots travel at most a few mm, and the float32 field errs by at
            // most ~1e-5 of itself at these distances (gpu_field): a few tens of nm apart
            // (measured 5e-8 to 9e-8 m); 1 um leaves a margin and still catches a shader
            // weight off by 1e-3.
            let d = frame_distance(&gpu_frames, &twin_frames);
            eprintln!("{label}: gpu vs f64 twin, max {d:.3e} m over all robots and frames");
            assert!(d < 1e-6, "{label}: gpu vs twin {d:e} m");
        }
    }
}

#[test]
fn gpu_falls_back_to_direct_evaluation_when_the_actuator_comes_too_close() {
    let Some(ctx) =
        common::gpu("gpu_falls_back_to_direct_evaluation_when_the_actuator_comes_too_close")
    else {
        return;
    };
    let pipe = SwarmPipeline::new(&ctx).unwrap();
    let mut rng = common::Rng::fresh("gpu_falls_back_to_direct_evaluation");
    let (scene, spec) = spec(Confinement::Plane);
    let a = &scene.actuator;
    let pop = spec.populations[0].with_starts(starts(&mut rng, &spec, spec.populations[0].radius));
    let setup = SwarmSetup::with_populations(&spec, std::slice::from_ref(&pop), None);
    let mut near = a.clone();
    for m in &mut near.magnets {
        m.position.z += 0.02;
    }
    let mut engine = SwarmEngine::gpu(&ctx, &pipe, a, &setup).unwrap();
    let SwarmEngine::Gpu { run, .. } = &mut engine else {
        unreachable!()
    };
    assert!(run.interpolating());
    run.set_actuator(&ctx, &near).unwrap();
    assert!(
        !run.interpolating(),
        "the bound no longer holds 2 cm closer"
    );
    let mut cpu = SwarmEngine::cpu(&setup);
    let g = frames(&mut engine, &near, &setup);
    let c = frames(&mut cpu, &near, &setup);
    let d = frame_distance(&g, &c);
    eprintln!("actuator 2 cm closer: gpu (direct) vs f64 direct, max {d:.3e} m");
    assert!(d < 20e-6, "{d:e} m");
    let SwarmEngine::Gpu { run, .. } = &mut engine else {
        unreachable!()
    };
    run.set_actuator(&ctx, a).unwrap();
    assert!(
        run.interpolating(),
        "back in place, the tiles are used again"
    );
}

/// `simulation.field = "interpolated"` where no tiling can meet the bound (a workspace 1 mm
/// from a magnet) is refused with the key named; `auto` evaluates directly there.
#[test]
fn interpolation_that_cannot_meet_its_bound_is_refused() {
    let Some(ctx) = common::gpu("interpolation_that_cannot_meet_its_bound_is_refused") else {
        return;
    };
    let pipe = SwarmPipeline::new(&ctx).unwrap();
    let (scene, mut spec) = spec(Confinement::Plane);
    // The first magnet's centre is at x = 17.9 mm, z = 0; its box reaches about z = 10 mm.
    spec.workspace.plane.origin = DVec3::new(0.0179, 0.0, 0.016);
    let starts = vec![spec.workspace.from_plane(DVec3::new(0.001, 0.001, 0.0))];
    let pop = spec.populations[0].with_starts(starts);
    let setup = SwarmSetup::with_populations(&spec, std::slice::from_ref(&pop), None);
    let err = SwarmEngine::gpu(&ctx, &pipe, &scene.actuator, &setup)
        .err()
        .expect("refused");
    let msg = err.to_string();
    assert_says(&msg, &["simulation.field"]);
    spec.simulation.field = FieldEvaluation::Auto;
    let setup = SwarmSetup::with_populations(&spec, std::slice::from_ref(&pop), None);
    let engine = SwarmEngine::gpu(&ctx, &pipe, &scene.actuator, &setup).unwrap();
    assert!(engine.field_evaluation().starts_with("direct"));
}

/// The interpolated GPU path is deterministic: items are appended to the work lists in a
/// different order from run to run, but each writes its own robots, so two runs of the same
/// swarm give the same bits.
#[test]
fn interpolated_gpu_runs_are_reproducible() {
    let Some((ctx, pipe, mut rng)) = common::gpu_swarm("interpolated_gpu_runs_are_reproducible")
    else {
        return;
    };
    let (scene, spec) = spec(Confinement::Plane);
    let pop = spec.populations[0].with_starts(starts(&mut rng, &spec, spec.populations[0].radius));
    let setup = SwarmSetup::with_populations(&spec, std::slice::from_ref(&pop), None);
    let runs: Vec<Vec<Vec<DVec3>>> = (0..2)
        .map(|_| {
            let mut engine = SwarmEngine::gpu(&ctx, &pipe, &scene.actuator, &setup).unwrap();
            assert!(engine.field_evaluation().starts_with("interpolated"));
            frames(&mut engine, &scene.actuator, &setup)
        })
        .collect();
    assert_eq!(runs[0], runs[1]);
}

/// `bench swarm --breakdown` submits every dispatch alone: the same dispatches in the same
/// order, so the robots end in the same bits as after the pipelined steps, in both field paths:
/// one fused dispatch for these few steps, after (with tiles) the nodes' field once.
#[test]
fn profiled_gpu_steps_are_the_pipelined_steps() {
    use magswarm::gpu::swarm::StepStage;
    let Some((ctx, pipe, mut rng)) =
        common::gpu_swarm("profiled_gpu_steps_are_the_pipelined_steps")
    else {
        return;
    };
    for field in [FieldEvaluation::Interpolated, FieldEvaluation::Direct] {
        let (scene, mut spec) = spec(Confinement::Plane);
        spec.simulation.field = field;
        let pop =
            spec.populations[0].with_starts(starts(&mut rng, &spec, spec.populations[0].radius));
        let setup = SwarmSetup::with_populations(&spec, std::slice::from_ref(&pop), None);
        let a = &scene.actuator;
        let steps = 7;
        let mut pipelined = SwarmEngine::gpu(&ctx, &pipe, a, &setup).unwrap();
        pipelined.advance(a, &setup, steps).unwrap();
        let mut profiled = SwarmEngine::gpu(&ctx, &pipe, a, &setup).unwrap();
        let interpolating = profiled.field_evaluation().starts_with("interpolated");
        assert_eq!(interpolating, field == FieldEvaluation::Interpolated);
        let p = profiled.advance_profiled(steps).unwrap().unwrap();
        assert_eq!(
            pipelined.states().unwrap(),
            profiled.states().unwrap(),
            "{field:?}"
        );
        assert_eq!((p.steps, p.robots), (steps, setup.initial.len()));
        let stage = |s: StepStage| p.stages.iter().find(|t| t.stage == s);
        let t = stage(StepStage::Fused).expect("the fused stage");
        assert_eq!(t.dispatches, 1, "{field:?}");
        assert!(t.seconds > 0.0);
        assert_eq!(
            t.workgroups_last_step,
            setup.initial.len().div_ceil(64) as u64
        );
        match stage(StepStage::TileNodes) {
            Some(n) => {
                assert!(interpolating, "{field:?}");
                assert_eq!((n.dispatches, p.stages.len()), (1, 2));
                assert!(n.workgroups_last_step > 0 && n.seconds > 0.0);
                assert_eq!(p.stages[0].stage, StepStage::TileNodes);
            }
            None => assert!(!interpolating && p.stages.len() == 1, "{field:?}"),
        }
    }
    // The CPU engine has no dispatches to time.
    let (_, spec) = spec(Confinement::Plane);
    let setup = SwarmSetup::with_populations(&spec, &spec.populations, None);
    assert!(SwarmEngine::cpu(&setup)
        .advance_profiled(3)
        .unwrap()
        .is_none());
}

//! Many steps per dispatch (docs/gpu.md, "Many steps per dispatch"): the fused kernel
//! (`multi_step_main` in shaders/swarm_step.wgsl) gives the per-step kernels' states bit for
//! bit in a batched run (the same field and step arithmetic, one dispatch instead of two a
//! step), the same states whatever its steps per dispatch, and, in a run without tiles, the
//! per-step path's positions within float32 (the two take the far field's Gauss-Legendre
//! orders per group and per run). Fresh random designs and starts; Brownian kicks on, so that
//! a step index off by one would show. Skipped loudly without an adapter (required in CI).

use crate::common;
use crate::common::assert_says;

use glam::DVec3;

use magswarm::gpu::swarm::{SwarmPipeline, SwarmRun, MAX_STEPS_PER_DISPATCH};
use magswarm::gpu::GpuContext;
use magswarm::physics::Actuator;
use magswarm::scene::Scene;
use magswarm::swarm::batch::BatchLayout;
use magswarm::swarm::run::SwarmSetup;
use magswarm::swarm::step::RobotState;

pub(crate) fn bits(states: &[RobotState]) -> Vec<u64> {
    states
        .iter()
        .flat_map(|s| [s.q.x, s.q.y, s.q.z, s.vel.x, s.vel.y, s.vel.z, s.t_enter].map(f64::to_bits))
        .collect()
}

/// `robots` random starts in the default scene's workspace, with Brownian motion on.
fn setup(rng: &mut common::Rng, actuator: &Actuator, robots: usize) -> SwarmSetup {
    let scene = Scene::default_scene();
    let mut spec = scene.swarm.clone().unwrap();
    spec.populations.truncate(1);
    spec.simulation.brownian = true;
    let ws = spec.workspace.clone();
    let [hu, hv] = ws.boundary.half_extent();
    let starts = (0..robots)
        .map(|_| ws.from_plane(DVec3::new(rng.uniform(-hu, hu), rng.uniform(-hv, hv), 0.0)))
        .collect();
    let pop = spec.populations[0].with_starts(starts);
    SwarmSetup::prepare(actuator, &spec, Some(std::slice::from_ref(&pop))).0
}

/// `run` (a fused one) after `steps` steps at `k` steps per dispatch, or through the per-step
/// dispatches.
pub(crate) fn advanced(
    ctx: &GpuContext,
    pipe: &SwarmPipeline,
    mut run: SwarmRun,
    steps: u64,
    k: Option<u32>,
    per_step: bool,
) -> Vec<RobotState> {
    run.set_steps_per_dispatch(k).unwrap();
    if per_step {
        run.advance_per_step(ctx, pipe, steps).unwrap();
    } else {
        run.advance(ctx, pipe, steps).unwrap();
    }
    assert_eq!(run.steps_done(), steps);
    run.read_states(ctx).unwrap()
}

/// `n` designs: the default actuator and `n - 1` with system 2 moved by up to 3 mm.
pub(crate) fn varied_designs(rng: &mut common::Rng, n: usize) -> Vec<Actuator> {
    let base = Scene::default_scene().actuator;
    (0..n)
        .map(|k| {
            let mut a = base.clone();
            if k > 0 {
                let dz = rng.uniform(-0.003, 0.003);
                a.magnets[2].position.z += dz;
                a.magnets[3].position.z += dz;
            }
            a
        })
        .collect()
}

/// One setup per design, with `min` to `min + 99` robots each (the count drawn first, then
/// `place` draws the robots).
pub(crate) fn setups_per_design(
    rng: &mut common::Rng,
    designs: &[Actuator],
    min: usize,
    place: impl Fn(&mut common::Rng, &Actuator, usize) -> SwarmSetup,
) -> Vec<SwarmSetup> {
    let mut setups = Vec::with_capacity(designs.len());
    for a in designs {
        let n = min + (rng.next_u64() % 100) as usize;
        setups.push(place(rng, a, n));
    }
    setups
}

#[test]
fn fused_steps_are_the_per_step_kernels_bit_for_bit() {
    let test = "fused_steps_are_the_per_step_kernels_bit_for_bit";
    let Some((ctx, pipe, mut rng)) = common::gpu_swarm(test) else {
        return;
    };
    let designs = varied_designs(&mut rng, 3);
    let setups = setups_per_design(&mut rng, &designs, 1, setup);
    // The per-step path evaluates a batch's field directly (batch_field_main): so does this
    // fused one (the tiles' fused steps are checked in tests/swarm_fused_tiles.rs).
    let setups: Vec<SwarmSetup> = setups
        .into_iter()
        .map(|mut s| {
            s.ctx.field = magswarm::swarm::model::FieldEvaluation::Direct;
            s
        })
        .collect();
    let pairs: Vec<(&Actuator, &SwarmSetup)> = designs.iter().zip(&setups).collect();
    let layout = BatchLayout::new(&pairs).unwrap();
    // Long enough for several dispatches at the device's limit of steps per dispatch (on
    // lavapipe its loop budget: a kernel past it leaves the twins after some 512 steps).
    let limit = SwarmRun::new_batch(&ctx, &pipe, &layout)
        .unwrap()
        .steps_per_dispatch_limit();
    let steps = (3 * limit as u64 + 5).min(2000);
    eprintln!("{test}: {steps} steps, at most {limit} per dispatch on this device");
    let run_with = |k: Option<u32>, per_step: bool| {
        let run = SwarmRun::new_batch(&ctx, &pipe, &layout).unwrap();
        bits(&advanced(&ctx, &pipe, run, steps, k, per_step))
    };
    let per_step = run_with(None, true);
    for k in [None, Some(1), Some(7), Some(limit)] {
        assert_eq!(run_with(k, false), per_step, "{k:?} steps per dispatch");
    }
    // The steps moved the robots (a run that did nothing would pass the comparisons).
    let start = bits(&layout.setup.initial);
    assert_ne!(per_step[..3], start[..3]);
    // A setting of 0 or beyond the device's limit is refused, naming the limit.
    let mut run = SwarmRun::new_batch(&ctx, &pipe, &layout).unwrap();
    for bad in [0, MAX_STEPS_PER_DISPATCH + 1] {
        let e = run
            .set_steps_per_dispatch(Some(bad))
            .unwrap_err()
            .to_string();
        assert_says(&e, &[&MAX_STEPS_PER_DISPATCH.to_string()]);
    }
    if limit < MAX_STEPS_PER_DISPATCH {
        let e = run
            .set_steps_per_dispatch(Some(limit + 1))
            .unwrap_err()
            .to_string();
        assert_says(&e, &[&format!("at most {limit} steps")]);
    }
}

/// The device, its swarm kernels, the default actuator and 300 fresh robots of `test` with
/// the field direct at every robot (no tiles); None without a GPU.
fn direct_case(test: &str) -> Option<(GpuContext, SwarmPipeline, Actuator, SwarmSetup)> {
    let (ctx, pipe, mut rng) = common::gpu_swarm(test)?;
    let actuator = Scene::default_scene().actuator;
    let mut s = setup(&mut rng, &actuator, 300);
    s.ctx.field = magswarm::swarm::model::FieldEvaluation::Direct;
    Some((ctx, pipe, actuator, s))
}

/// A run without tiles (the field direct at every robot): fused, its positions after 400
/// steps within 2e-4 of the robots' displacement of the per-step path's (the two evaluate the
/// far field with different Gauss-Legendre orders, both within the GPU field's float32 bound,
/// 2e-4 of |B| near a magnet; a relative force difference moves a robot by at most that share
/// of its displacement), and identical whatever the steps per dispatch.
#[test]
fn fused_direct_runs_follow_the_per_step_path() {
    let test = "fused_direct_runs_follow_the_per_step_path";
    let Some((ctx, pipe, actuator, s)) = direct_case(test) else {
        return;
    };
    let steps = 400;
    let run_with = |k: Option<u32>, per_step: bool| {
        let run = SwarmRun::new(&ctx, &pipe, &actuator, &s).unwrap();
        assert!(!run.interpolating());
        advanced(&ctx, &pipe, run, steps, k, per_step)
    };
    let fused = run_with(None, false);
    assert_eq!(bits(&run_with(Some(3), false)), bits(&fused));
    let per_step = run_with(None, true);
    let mut worst = 0.0f64;
    let mut moved = 0.0f64;
    for ((a, b), s0) in fused.iter().zip(&per_step).zip(&s.initial) {
        worst = worst.max((a.q - b.q).length());
        moved = moved.max((a.q - s0.q).length());
    }
    eprintln!(
        "{test}: fused vs per-step {worst:.3e} m after {steps} steps (moved up to {moved:.2e} m)"
    );
    assert!(moved > 1e-4, "the robots hardly moved: {moved:e} m");
    assert!(worst < 2e-4 * moved, "{worst:e} m");
}

/// Frames recorded on the device (many frames a dispatch, one readback) are the states a
/// readback after each frame gives, bit for bit, through `simulate` as `magswarm swarm` runs it.
#[test]
fn frames_recorded_on_the_device_are_the_states_read_back_frame_by_frame() {
    use magswarm::engine::{simulate, SwarmEngine};
    let test = "frames_recorded_on_the_device_are_the_states_read_back_frame_by_frame";
    let Some((ctx, pipe, actuator, s)) = direct_case(test) else {
        return;
    };
    let engine = SwarmEngine::gpu(&ctx, &pipe, &actuator, &s).unwrap();
    let SwarmEngine::Gpu { run, .. } = &engine else {
        unreachable!()
    };
    let k = run.steps_per_dispatch() as u64;
    // Four frames a dispatch, 10 frames and 3 steps more (the last frame a partial one): a
    // dispatch holds several frames and reaches the device's limit of steps. Then frames
    // longer than two dispatches: each must still be split (on lavapipe one dispatch of
    // that many steps would run past the loop budget, some 512 steps, and cut the field).
    assert!(
        engine.frames_per_batch((k / 4).max(1)) >= 4,
        "frames are not batched"
    );
    for (every, frames) in [((k / 4).max(1), 10), (2 * k + 100, 3)] {
        let steps = frames * every + 3;
        let mut recorded: Vec<(u64, Vec<u64>)> = Vec::new();
        let mut keep = |step: u64, states: &[RobotState]| {
            recorded.push((step, bits(states)));
            Ok(())
        };
        let mut engine = SwarmEngine::gpu(&ctx, &pipe, &actuator, &s).unwrap();
        let last = simulate(
            &mut engine,
            &actuator,
            &s,
            steps,
            every,
            Some(&mut keep),
            &mut |_, _| {},
        )
        .unwrap();
        let mut one = SwarmEngine::gpu(&ctx, &pipe, &actuator, &s).unwrap();
        let mut expected = vec![(0, bits(&one.states().unwrap()))];
        let mut done = 0;
        while done < steps {
            let n = every.min(steps - done);
            one.advance(&actuator, &s, n).unwrap();
            done += n;
            expected.push((done, bits(&one.states().unwrap())));
        }
        assert_eq!(recorded.len() as u64, frames + 2, "every {every}");
        for (a, b) in recorded.iter().zip(&expected) {
            assert_eq!(a.0, b.0);
            let bad = a.1.iter().zip(&b.1).filter(|(x, y)| x != y).count();
            assert_eq!(bad, 0, "every {every}, step {}: {bad} values differ", a.0);
        }
        assert_eq!(bits(&last), expected.last().unwrap().1);
    }
}

/// A one-design batch of `text` (a scene) with `dynamics` and Brownian kicks on or off, the
/// field direct at every robot (the per-step path's batched field is then the fused kernel's).
fn batch_of(text: &str, dynamics: &str, brownian: bool) -> BatchLayout {
    let text = text
        .replace(
            "dynamics = \"inertial\"",
            &format!("dynamics = \"{dynamics}\""),
        )
        .replace("brownian = false", &format!("brownian = {brownian}"));
    let scene = Scene::from_toml_str(&text, "edited").unwrap_or_else(|e| panic!("{e}"));
    let mut spec = scene.swarm.clone().unwrap();
    spec.simulation.field = magswarm::swarm::model::FieldEvaluation::Direct;
    let setup = SwarmSetup::new(&spec, None);
    BatchLayout::new(&[(&scene.actuator, &setup)]).unwrap()
}

/// The default scene with five robots at plane points `starts` (u, v) in a circle of 9 mm,
/// and `posts` (u, v, radius) with friction 0.2.
fn posts_scene(starts: &[[f64; 2]], posts: &[[f64; 3]]) -> String {
    let at: Vec<String> = starts
        .iter()
        .map(|[u, v]| format!("[{u:?}, 0.0, {:?}]", 0.059 + v))
        .collect();
    let mut friction = "friction = 0.2".to_string();
    for [u, v, r] in posts {
        friction += &format!("\n[[workspace.obstacle]]\ncenter = [{u:?}, {v:?}]\nradius = {r:e}");
    }
    magswarm::scene::DEFAULT_SCENE_TOML
        .replace(
            "boundary = { shape = \"rectangle\", size = [0.03, 0.02] }",
            "boundary = { shape = \"circle\", radius = 0.009 }",
        )
        .replace("count = 200\n", "")
        .replace(
            "random = { u = [-0.0145, 0.0145], v = [-0.0095, 0.0095] }",
            &format!("positions = [{}]", at.join(", ")),
        )
        .replace("friction = 0.0", &friction)
}

/// The fused kernel is compiled for its run's step options (docs/gpu.md, "Steps specialised
/// to the run": the others compiled out), the per-step kernel with all of them, each taken
/// where the run's flags say. With posts, a circle and friction, or magnets the workspace
/// cuts, inertial or overdamped, with Brownian kicks or without, the two give the same bits;
/// and the posts and the contacts were in the fused kernel: without them it ends elsewhere.
#[test]
fn fused_kernels_compiled_for_their_run_are_the_all_options_kernel_bit_for_bit() {
    let test = "fused_kernels_compiled_for_their_run_are_the_all_options_kernel_bit_for_bit";
    let Some((ctx, pipe, _rng)) = common::gpu_swarm(test) else {
        return;
    };
    // Robots heading for the centre, three with a post in their way.
    let starts = [
        [0.006, 0.0],
        [-0.004, 0.003],
        [0.0, -0.006],
        [0.003, 0.004],
        [-0.007, -0.002],
    ];
    let posts = [
        [0.0052, 0.0, 3e-4],
        [-0.0034, 0.00255, 3e-4],
        [0.0, -0.0052, 2e-4],
    ];
    let cases = [
        (
            "posts",
            posts_scene(&starts, &posts),
            Some(posts_scene(&starts, &[])),
        ),
        ("magnets cut", common::magnets_cut_scene_toml(), None),
    ];
    for (name, text, without) in &cases {
        for (dynamics, brownian) in [
            ("inertial", false),
            ("overdamped", true),
            ("inertial", true),
        ] {
            let case = format!("{name}, {dynamics}, Brownian {brownian}");
            let layout = batch_of(text, dynamics, brownian);
            let run_of = |layout: &BatchLayout, per_step: bool, contacts: bool| {
                let mut run = SwarmRun::new_batch(&ctx, &pipe, layout).unwrap();
                if !contacts {
                    run.set_magnet_contacts(&ctx, false);
                }
                bits(&advanced(&ctx, &pipe, run, 400, None, per_step))
            };
            // The first value that differs (seven a robot), not two pages of bits.
            let differ = |a: &[u64], b: &[u64]| a.iter().zip(b).position(|(x, y)| x != y);
            let fused = run_of(&layout, false, true);
            assert_eq!(differ(&fused, &run_of(&layout, true, true)), None, "{case}");
            let elsewhere = match without {
                Some(t) => run_of(&batch_of(t, dynamics, brownian), false, true),
                None => run_of(&layout, false, false),
            };
            assert!(
                differ(&fused, &elsewhere).is_some(),
                "{case}: the same end without them"
            );
        }
    }
}

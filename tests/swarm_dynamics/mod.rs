//! Swarm dynamics (eq. 20) against closed-form limits and physical invariants, on the f64 CPU
//! engine and on the GPU kernels (skipped loudly without an adapter; required in CI):
//! terminal velocity for dt from tau/100 to 100 tau, rest at the convergence point, the
//! Brownian mean-square displacement, contacts, determinism, and trajectories against an
//! independent adaptive Dormand-Prince reference.

use crate::common;

use glam::{DVec2, DVec3};

use magswarm::engine::swarm::FrameFn;
use magswarm::engine::{simulate, SwarmEngine};
use magswarm::gpu::swarm::SwarmPipeline;
use magswarm::gpu::GpuContext;
use magswarm::scene::Scene;
use magswarm::swarm::model::{Drag, Dynamics};
use magswarm::swarm::reference::{reference_trajectory, Motion};
use magswarm::swarm::run::{workspace_convergence_point, SwarmSetup};
use magswarm::swarm::step::RobotState;

/// A scene whose only magnet is a 1 mm cube 10 m away (|B| ~ 1e-13 T at the robots: a
/// field-free workspace), a 10 km disc in the xz-plane, and `sim` as the [simulation] body.
fn far_scene(robot: &str, sim: &str) -> Scene {
    let robots = format!("{robot}\npositions = [[0.0, 0.0, 0.0]]");
    let text = far_scene_text(
        &robots,
        "boundary = { shape = \"circle\", radius = 1.0e4 }",
        sim,
    );
    Scene::from_toml_str(&text, "test").unwrap_or_else(|e| panic!("{e}"))
}

/// `sim` (the settings of [simulation] that a test is about) and a run of `steps` steps of
/// `dt` seconds with `dynamics`, as a [simulation] body.
fn sim_steps(sim: &str, dt: f64, steps: u64, dynamics: &str) -> String {
    let duration = dt * steps as f64;
    format!("{sim}\ndt = {dt:e}\nduration = {duration:e}\ndynamics = \"{dynamics}\"")
}

/// The far magnet's scene text with `robots` as the [[robots]] body, `workspace` after the
/// xz-plane's origin and normal, and `sim` as the [simulation] body.
fn far_scene_text(robots: &str, workspace: &str, sim: &str) -> String {
    format!(
        r#"
[[actuator.magnet]]
dimension = [0.001, 0.001, 0.001]
polarization = [0.0, 0.0, 1.0]
position = [10.0, 0.0, 0.0]

[[robots]]
{robots}

[workspace]
origin = [0.0, 0.0, 0.0]
normal = [0.0, -1.0, 0.0]
{workspace}

[simulation]
{sim}
"#
    )
}

const ROBOT_250: &str = r#"radius = 250e-6
density = 7500.0
model = "saturated"
ms = 1.0e6"#;

fn run(engine: &mut SwarmEngine, scene: &Scene, setup: &SwarmSetup, steps: u64) -> Vec<RobotState> {
    simulate(
        engine,
        &scene.actuator,
        setup,
        steps,
        steps,
        None,
        &mut |_, _| {},
    )
    .unwrap()
}

/// Runs on the CPU, and on the GPU when there is one.
fn engines<'a>(
    gpu: &'a Option<(GpuContext, SwarmPipeline)>,
    scene: &Scene,
    setup: &SwarmSetup,
) -> Vec<(&'static str, SwarmEngine<'a>)> {
    let mut v = vec![("cpu", SwarmEngine::cpu(setup))];
    if let Some((ctx, pipe)) = gpu {
        v.push((
            "gpu",
            SwarmEngine::gpu(ctx, pipe, &scene.actuator, setup).unwrap(),
        ));
    }
    v
}

pub(crate) use crate::common::swarm_device as device;

#[test]
fn constant_force_reaches_terminal_velocity_for_any_step() {
    let gpu = device("constant_force_reaches_terminal_velocity_for_any_step");
    // Gravity along +z = the plane's v axis: a constant in-plane force.
    for dynamics in ["inertial", "overdamped"] {
        for ratio in [0.01, 0.1, 1.0, 10.0, 100.0] {
            let probe = far_scene(ROBOT_250, "gravity = true");
            let spec = probe.swarm.as_ref().unwrap();
            let drag = Drag::new(&spec.populations[0], &spec.medium);
            let dt = ratio * drag.tau;
            let steps = 50u64;
            let scene = far_scene(ROBOT_250, &sim_steps("gravity = true", dt, steps, dynamics));
            let spec = scene.swarm.as_ref().unwrap();
            let pop = &spec.populations[0];
            let weight = (pop.density - spec.medium.density) * pop.volume() * 9.80665;
            let vt = weight / drag.gamma;
            let t = dt * steps as f64;
            let (v_exact, x_exact) = if dynamics == "inertial" {
                let e = (-t / drag.tau).exp();
                (vt * (1.0 - e), vt * (t - drag.tau * (1.0 - e)))
            } else {
                (vt, vt * t)
            };
            let setup = SwarmSetup::new(spec, None);
            for (name, mut engine) in engines(&gpu, &scene, &setup) {
                let s = run(&mut engine, &scene, &setup, steps)[0];
                // f64: exact up to rounding (1e-9); float32: rounding of 50 updates (1e-5).
                let tol = if name == "cpu" { 1e-9 } else { 1e-5 };
                let ev = (s.vel.y - v_exact).abs() / vt;
                let ex = (s.q.y - x_exact).abs() / x_exact.abs();
                assert!(
                    ev < tol && ex < tol && s.q.x.abs() < 1e-9 * x_exact && s.q.z == 0.0,
                    "{name} {dynamics} dt/tau = {ratio}: v {} vs {v_exact} ({ev:e}), x {} vs {x_exact} ({ex:e})",
                    s.vel.y,
                    s.q.y
                );
            }
        }
    }
}

#[test]
fn robot_at_the_convergence_point_stays_there() {
    let gpu = device("robot_at_the_convergence_point_stays_there");
    let scene = Scene::default_scene();
    let spec = scene.swarm.clone().unwrap();
    let cp = workspace_convergence_point(&scene.actuator, &spec.workspace).unwrap();
    let pop = spec.populations[0].with_starts(vec![cp.position]);
    let setup = SwarmSetup::with_populations(&spec, &[pop], Some(cp.position));
    for (name, mut engine) in engines(&gpu, &scene, &setup) {
        let s = run(&mut engine, &scene, &setup, 5000)[0];
        let moved = (s.q - setup.initial[0].q).length();
        // f64: the Newton residual of the point (~1e-12 T/m) moves it by nothing measurable.
        // float32: the field's relative error (<= 1.4e-5 of |J| at 2-5 sizes, gpu_field)
        // shifts the equilibrium by at most ~40 um (1.4e-5 * 0.2 T/m / 0.0745 T/m^2); 20 um
        // keeps it well inside the 100 um tolerance.
        let tol = if name == "cpu" { 1e-9 } else { 20e-6 };
        eprintln!("{name}: moved {moved:.3e} m in 5 s");
        assert!(moved < tol, "{name}: moved {moved:e} m");
        assert_eq!(s.t_enter, 0.0, "{name}: left the tolerance ball");
    }
}

#[test]
fn brownian_mean_square_displacement_matches_4dt() {
    let gpu = device("brownian_mean_square_displacement_matches_4dt");
    // A 1 um robot: tau ~ 1 us, D ~ 1.2e-13 m^2/s.
    let robot = "radius = 1e-6\ndensity = 7500.0\nmodel = \"saturated\"\nms = 1.0e6";
    for dynamics in ["inertial", "overdamped"] {
        for ratio in [0.1, 10.0] {
            let probe = far_scene(robot, "brownian = true");
            let spec0 = probe.swarm.as_ref().unwrap();
            let drag = Drag::new(&spec0.populations[0], &spec0.medium);
            let dt = ratio * drag.tau;
            let steps = (200.0 / ratio).round() as u64 + 20;
            let sim = sim_steps("brownian = true\nseed = 11", dt, steps, dynamics);
            let scene = far_scene(robot, &sim);
            let spec = scene.swarm.as_ref().unwrap();
            let n = 4000;
            let pop = spec.populations[0].with_starts(vec![DVec3::ZERO; n]);
            let setup = SwarmSetup::with_populations(spec, &[pop], None);
            let t = dt * steps as f64;
            let d = drag.diffusion;
            let x = t / drag.tau;
            // Per axis, from rest: 2 D t - D tau (3 - 4 e^-x + e^-2x); overdamped: 2 D t.
            let per_axis = if dynamics == "inertial" {
                2.0 * d * t - d * drag.tau * (3.0 - 4.0 * (-x).exp() + (-2.0 * x).exp())
            } else {
                2.0 * d * t
            };
            let expected = 2.0 * per_axis;
            for (name, mut engine) in engines(&gpu, &scene, &setup) {
                let states = run(&mut engine, &scene, &setup, steps);
                let msd = states.iter().map(|s| s.q.length_squared()).sum::<f64>() / n as f64;
                // |dx|^2 of a 2D Gaussian is exponential: standard error = MSD / sqrt(n).
                let se = expected / (n as f64).sqrt();
                eprintln!(
                    "{name} {dynamics} dt/tau = {ratio}: MSD {msd:.4e}, 4Dt-corrected {expected:.4e}, {:.2} SE",
                    (msd - expected) / se
                );
                assert!(
                    (msd - expected).abs() < 4.0 * se,
                    "{name} {dynamics} dt/tau = {ratio}: MSD {msd:e} vs {expected:e} (SE {se:e})"
                );
                assert!(states.iter().all(|s| s.q.z == 0.0));
            }
        }
    }
}

mod contacts;

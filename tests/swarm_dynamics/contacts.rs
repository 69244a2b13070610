//! Contacts with the boundary and posts, Coulomb friction and slab walls, magnets as walls; the same seed, the same output; the Dormand-Prince reference.

use super::*;

fn obstacle_scene(dt: f64) -> Scene {
    let mut posts = String::new();
    let mut rng = common::Rng::seeded(5);
    // 30 posts that do not overlap each other (gaps may be narrower than a robot).
    let mut placed: Vec<(f64, f64, f64)> = Vec::new();
    while placed.len() < 30 {
        let c = (
            rng.uniform(-0.007, 0.007),
            rng.uniform(-0.007, 0.007),
            rng.uniform(2e-4, 8e-4),
        );
        if placed
            .iter()
            .all(|o| (o.0 - c.0).hypot(o.1 - c.1) > o.2 + c.2)
        {
            placed.push(c);
        }
    }
    for (u, v, r) in placed {
        posts.push_str(&format!(
            "[[workspace.obstacle]]\ncenter = [{u:.6}, {v:.6}]\nradius = {r:.6e}\n"
        ));
    }
    let mut text = magswarm::scene::DEFAULT_SCENE_TOML.to_string();
    text = text.replace(
        "boundary = { shape = \"rectangle\", size = [0.03, 0.02] }",
        "boundary = { shape = \"circle\", radius = 0.009 }",
    );
    text = text.replace(
        "random = { u = [-0.0145, 0.0145], v = [-0.0095, 0.0095] }",
        "random = { u = [-0.008, 0.008], v = [-0.008, 0.008] }",
    );
    text = text.replace("count = 200", "count = 400");
    text = text.replace("friction = 0.0", &format!("friction = 0.2\n{posts}"));
    text = text.replace("dt = 1e-3 ", &format!("dt = {dt:e} "));
    Scene::from_toml_str(&text, "obstacles").unwrap_or_else(|e| panic!("{e}"))
}

/// `steps` steps of `setup` on `engine`, every step's states handed to `check`; the last states.
fn every_step(
    engine: &mut SwarmEngine,
    scene: &Scene,
    setup: &SwarmSetup,
    steps: u64,
    check: &mut FrameFn,
) -> Vec<RobotState> {
    simulate(
        engine,
        &scene.actuator,
        setup,
        steps,
        1,
        Some(check),
        &mut |_, _| {},
    )
    .unwrap()
}

#[test]
fn contacts_keep_robots_inside_the_boundary_and_outside_posts() {
    let gpu = device("contacts_keep_robots_inside_the_boundary_and_outside_posts");
    for dt in [1e-3, 2e-2] {
        let scene = obstacle_scene(dt);
        let spec = scene.swarm.clone().unwrap();
        let ws = spec.workspace.clone();
        let cp = workspace_convergence_point(&scene.actuator, &ws).map(|c| c.position);
        let setup = SwarmSetup::new(&spec, cp);
        let r = spec.populations[0].radius;
        for (name, mut engine) in engines(&gpu, &scene, &setup) {
            // Slack at the boundary: float32 rounding of positions ~1e-2 m (1e-9 m) on the
            // GPU. At posts a centre may sit up to POST_MARGIN (relative) inside the contact
            // radius, by design (see swarm::step::POST_MARGIN).
            let slack = if name == "cpu" { 1e-12 } else { 2e-9 };
            let margin = magswarm::swarm::step::POST_MARGIN;
            let mut worst_post = f64::INFINITY;
            let mut check = |step: u64, states: &[RobotState]| -> std::io::Result<()> {
                for (i, s) in states.iter().enumerate() {
                    let rho = s.q.x.hypot(s.q.y);
                    assert!(
                        rho <= 0.009 - r + slack,
                        "{name} dt {dt}: robot {i} outside the boundary at step {step} (rho {rho})"
                    );
                    for (k, o) in ws.obstacles.iter().enumerate() {
                        let rr = o.radius + r;
                        let d = (s.q.x - o.center[0]).hypot(s.q.y - o.center[1]) - rr;
                        worst_post = worst_post.min(d);
                        assert!(
                            d >= -margin * rr - slack,
                            "{name} dt {dt}: robot {i} inside post {k} by {d:e} m at step {step}"
                        );
                    }
                }
                Ok(())
            };
            every_step(&mut engine, &scene, &setup, (1.0 / dt) as u64, &mut check);
            eprintln!("{name} dt {dt}: closest approach to a post {worst_post:.3e} m");
        }
    }
}

#[test]
fn same_seed_same_output() {
    let gpu = device("same_seed_same_output");
    let mut scene = obstacle_scene(1e-3);
    let spec = scene.swarm.as_mut().unwrap();
    spec.simulation.brownian = true;
    let spec = spec.clone();
    let setup = SwarmSetup::new(&spec, None);
    let mut results: Vec<(&str, Vec<RobotState>)> = Vec::new();
    for _ in 0..2 {
        for (name, mut engine) in engines(&gpu, &scene, &setup) {
            results.push((name, run(&mut engine, &scene, &setup, 200)));
        }
    }
    let per = results.len() / 2;
    for k in 0..per {
        assert_eq!(results[k].0, results[k + per].0);
        assert!(
            results[k].1 == results[k + per].1,
            "{}: two runs with the same seed differ",
            results[k].0
        );
    }
    // A different seed changes the kicks.
    let mut other = spec.clone();
    other.simulation.seed += 1;
    let setup2 = SwarmSetup::new(&other, None);
    let mut e = SwarmEngine::cpu(&setup2);
    let s2 = run(&mut e, &scene, &setup2, 200);
    assert!(s2 != results[0].1, "the seed has no effect");
}

#[test]
fn trajectories_match_an_adaptive_dormand_prince_reference() {
    let gpu = device("trajectories_match_an_adaptive_dormand_prince_reference");
    let scene = Scene::paper_scene();
    let spec = scene.swarm.clone().unwrap();
    let ws = spec.workspace.clone();
    let mut rng = common::Rng::fresh("trajectories_match_an_adaptive_dormand_prince_reference");
    let n = 256;
    let starts = random_plane_starts(&mut rng, &ws, n);
    let pop = spec.populations[0].with_starts(starts);
    let drag = Drag::new(&pop, &spec.medium);
    let cp = workspace_convergence_point(&scene.actuator, &ws).map(|c| c.position);
    let frames = 10u64;
    let steps = 1000u64; // 1 s at dt = 1 ms
    let times: Vec<f64> = (1..=frames)
        .map(|k| (k * steps / frames) as f64 * spec.simulation.dt)
        .collect();
    let mut runs: Vec<(String, f64)> = Vec::new();
    let mut frames_of: Vec<(String, Vec<Vec<DVec2>>)> = Vec::new();
    for dt_factor in [1.0, 0.5] {
        let mut sp = spec.clone();
        sp.simulation.dt *= dt_factor;
        let setup = SwarmSetup::with_populations(&sp, std::slice::from_ref(&pop), cp);
        let reference: Vec<Vec<(DVec2, DVec2)>> = setup
            .initial
            .iter()
            .map(|s| {
                let motion = Motion {
                    tau: drag.tau,
                    dynamics: Dynamics::Inertial,
                    q0: DVec2::new(s.q.x, s.q.y),
                    v0: DVec2::ZERO,
                };
                let field = (&scene.actuator, &ws, &setup.pops[0]);
                reference_trajectory(field, motion, &times, 1e-10)
            })
            .collect();
        // Robots whose reference path stays 0.5 mm inside the boundary (no contacts).
        let free: Vec<usize> = (0..n)
            .filter(|&i| {
                reference[i]
                    .iter()
                    .all(|(q, _)| ws.boundary.holds(q.x, q.y, pop.radius + 5e-4))
            })
            .collect();
        assert!(free.len() > n / 2, "only {} free robots", free.len());
        let every = (steps as f64 / frames as f64 / dt_factor).round() as u64;
        for (name, mut engine) in engines(&gpu, &scene, &setup) {
            let mut errs = vec![0.0f64; n];
            let mut frame_k = 0usize;
            let mut kept: Vec<Vec<DVec2>> = Vec::new();
            let mut rec = |step: u64, states: &[RobotState]| -> std::io::Result<()> {
                if step == 0 {
                    return Ok(());
                }
                kept.push(states.iter().map(|s| DVec2::new(s.q.x, s.q.y)).collect());
                for &i in &free {
                    let (q, _) = reference[i][frame_k];
                    let e = DVec2::new(states[i].q.x - q.x, states[i].q.y - q.y).length();
                    errs[i] = errs[i].max(e);
                }
                frame_k += 1;
                Ok(())
            };
            simulate(
                &mut engine,
                &scene.actuator,
                &setup,
                (steps as f64 / dt_factor).round() as u64,
                every,
                Some(&mut rec),
                &mut |_, _| {},
            )
            .unwrap();
            let max = errs.iter().cloned().fold(0.0, f64::max);
            let mean = free.iter().map(|&i| errs[i]).sum::<f64>() / free.len() as f64;
            eprintln!(
                "{name}, dt = {:.1e} s: {} free robots, max |x - x_DP45| over 1 s: {max:.3e} m (mean {mean:.3e})",
                sp.simulation.dt,
                free.len()
            );
            runs.push((format!("{name}@{dt_factor}"), max));
            frames_of.push((format!("{name}@{dt_factor}"), kept));
        }
    }
    gpu_frames_follow_the_cpu_twin(&frames_of);
    let get = |k: &str| runs.iter().find(|r| r.0 == k).map(|r| r.1);
    let cpu1 = get("cpu@1").unwrap();
    let cpu05 = get("cpu@0.5").unwrap();
    // The exponential integrator holds the force over a step: first order in dt. Halving dt
    // must roughly halve the error (0.35-0.65 allows for the max over robots).
    let order = cpu05 / cpu1;
    assert!(
        (0.35..0.65).contains(&order),
        "error ratio at dt/2: {order} (expected ~0.5, first order)"
    );
    // At dt = 1 ms the method's own path error over 1 s (measured: 80 um max, 5 um mean over
    // ~240 robots) stays within twice the default convergence tolerance (100 um).
    assert!(cpu1 < 2e-4, "cpu path error {cpu1:e} m at dt = 1 ms");
    // The GPU follows the same method: its distance to the reference may exceed the f64
    // method's by the float32 field's equilibrium shift (< 20 um, see
    // robot_at_the_convergence_point_stays_there) and no more.
    for (g, c) in [("gpu@1", cpu1), ("gpu@0.5", cpu05)] {
        if let Some(e) = get(g) {
            assert!(e <= c + 20e-6, "{g}: {e:e} m vs cpu {c:e} m + 20 um");
        }
    }
}

/// `n` starts drawn over u in [-12, 12] mm and v in [-4, 9] mm of the workspace plane.
fn random_plane_starts(
    rng: &mut common::Rng,
    ws: &magswarm::swarm::model::Workspace,
    n: usize,
) -> Vec<DVec3> {
    (0..n)
        .map(|_| {
            ws.from_plane(DVec3::new(
                rng.uniform(-0.012, 0.012),
                rng.uniform(-0.004, 0.009),
                0.0,
            ))
        })
        .collect()
}

/// GPU against its f64 twin on the same starts, every frame, all robots (contacts
/// included): the float32 field's equilibrium shift bound again (20 um).
fn gpu_frames_follow_the_cpu_twin(frames_of: &[(String, Vec<Vec<DVec2>>)]) {
    for tag in ["@1", "@0.5"] {
        let cpu = frames_of.iter().find(|f| f.0 == format!("cpu{tag}"));
        let gpu = frames_of.iter().find(|f| f.0 == format!("gpu{tag}"));
        if let (Some(c), Some(g)) = (cpu, gpu) {
            let d =
                c.1.iter()
                    .zip(&g.1)
                    .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (*x - *y).length()))
                    .fold(0.0, f64::max);
            eprintln!("gpu vs cpu twin{tag}: max {d:.3e} m over all robots and frames");
            assert!(d < 20e-6, "gpu vs cpu{tag}: {d:e} m");
        }
    }
}

/// Gravity tilted by `theta` from the workspace normal: a normal load N = m' g cos(theta)
/// on a wall and an in-plane drive F = m' g sin(theta), with m' the buoyancy-corrected mass.
fn tilted_scene(confinement: &str, friction: f64, theta_deg: f64, dt: f64) -> Scene {
    let t = theta_deg.to_radians();
    // The plane's normal is -y, v = z: gravity (0, -g cos, g sin) presses along +normal.
    let g = 9.80665;
    let text = far_scene_text(
        &format!("{ROBOT_250}\npositions = [[0.0, 0.0, 0.0]]"),
        &format!(
            "boundary = {{ shape = \"circle\", radius = 1.0e4 }}\nfriction = {friction}\n{confinement}"
        ),
        &format!(
            "gravity = true\ngravity_vector = [0.0, {gy:e}, {gz:e}]\ndt = {dt:e}\nduration = {:e}",
            dt * 400.0,
            gy = -g * t.cos(),
            gz = g * t.sin(),
        ),
    );
    Scene::from_toml_str(&text, "tilted").unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn coulomb_friction_and_slab_walls() {
    let gpu = device("coulomb_friction_and_slab_walls");
    for confinement in [
        "confinement = \"plane\"",
        "confinement = \"slab\"\ngap = 2e-3",
    ] {
        for (mu, theta) in [(0.0, 30.0), (0.3, 30.0), (0.8, 30.0)] {
            let probe = tilted_scene(confinement, mu, theta, 1e-3);
            let spec = probe.swarm.as_ref().unwrap();
            let pop = &spec.populations[0];
            let drag = Drag::new(pop, &spec.medium);
            // dt = tau: 400 steps = 400 tau, far past the transient.
            let scene = tilted_scene(confinement, mu, theta, drag.tau);
            let spec = scene.swarm.as_ref().unwrap();
            let weight = (pop.density - spec.medium.density) * pop.volume() * 9.80665;
            let t = theta.to_radians();
            let drive = weight * t.sin();
            let load = weight * t.cos();
            let v_expected = ((drive - mu * load).max(0.0)) / drag.gamma;
            let setup = SwarmSetup::new(spec, None);
            for (name, mut engine) in engines(&gpu, &scene, &setup) {
                let s = run(&mut engine, &scene, &setup, 400)[0];
                let tol = if name == "cpu" { 1e-9 } else { 1e-5 };
                let err = (s.vel.y - v_expected).abs() / (drive / drag.gamma);
                assert!(
                    err < tol,
                    "{name} {confinement} mu {mu}: v {} vs {v_expected} (rel {err:e})",
                    s.vel.y
                );
                // In a slab the load presses the robot onto the wall at +w.
                let w_expected = if confinement.contains("slab") {
                    1e-3 - pop.radius
                } else {
                    0.0
                };
                assert!(
                    (s.q.z - w_expected).abs() <= 1e-9 && s.vel.z == 0.0,
                    "{name} {confinement}: w = {}, dw/dt = {}",
                    s.q.z,
                    s.vel.z
                );
            }
        }
    }
}

#[test]
fn robots_slide_along_a_wall_of_posts() {
    let gpu = device("robots_slide_along_a_wall_of_posts");
    // A row of bristles (radius 0.12 mm every 0.32 mm, gaps narrower than the robot) along u
    // at v = 0, as in Fig. 19; gravity in the plane presses the 250 um robot onto it (-v)
    // and drives it along it (+u) hard enough (1:1) to lift it out of every notch (the notch
    // needs 0.48:1). A robot that touches two posts must neither stick nor pass through.
    let g = 9.80665;
    let text = far_scene_text(
        &format!(
            "{ROBOT_250}\npositions = [[-0.004, 0.0, 4.0e-4], [-0.003, 0.0, 4.0e-4], [-0.002, 0.0, 4.0e-4]]"
        ),
        r#"boundary = { shape = "circle", radius = 0.02 }

[[workspace.bristles]]
from = [-0.0064, 0.0]
to = [0.0064, 0.0]
count = 41
radius = 1.2e-4"#,
        &format!(
            "gravity = true\ngravity_vector = [{gx:e}, 0.0, {gz:e}]\ndt = 1e-3\nduration = 0.1",
            gx = 0.1 * g,
            gz = -0.1 * g,
        ),
    );
    let scene = Scene::from_toml_str(&text, "wall").unwrap_or_else(|e| panic!("{e}"));
    let spec = scene.swarm.as_ref().unwrap();
    let pop = &spec.populations[0];
    let drag = Drag::new(pop, &spec.medium);
    let weight = (pop.density - spec.medium.density) * pop.volume();
    let free = 0.1 * g * weight / drag.gamma * 0.1; // frictionless slide along u in 0.1 s (5 mm)
    let setup = SwarmSetup::new(spec, None);
    for (name, mut engine) in engines(&gpu, &scene, &setup) {
        let states = run(&mut engine, &scene, &setup, 100);
        for (s, s0) in states.iter().zip(&setup.initial) {
            let moved = s.q.x - s0.q.x;
            eprintln!("{name}: slid {moved:.4e} m of a free {free:.4e} m");
            // Each post is a bump that takes the normal velocity (measured: 34-35 % of the
            // free slide on both engines); it must not stick.
            assert!(
                moved > 0.2 * free && moved < 1.05 * free,
                "{name}: slid {moved:e} m of a free {free:e} m"
            );
            assert!(s.q.y > 0.0, "{name}: went through the wall");
        }
    }
}

/// A workspace that cuts the paper actuator's magnets (origin 4 mm above their centres):
/// robots pulled towards the magnets stop at their boxes, on both engines (before, 34 of 50
/// robots ended inside magnets at metres per second). Slack: float32 positions near 1e-2 m
/// round by about 1e-9 m, and the rotation into a magnet's frame adds a few times that.
#[test]
fn robots_cannot_enter_a_magnet() {
    use magswarm::swarm::step::MAGNET_MARGIN;
    let gpu = device("robots_cannot_enter_a_magnet");
    let r = 250e-6;
    let text = common::magnets_cut_scene_toml();
    let scene = Scene::from_toml_str(&text, "cut").unwrap_or_else(|e| panic!("{e}"));
    let spec = scene.swarm.clone().unwrap();
    let ws = spec.workspace.clone();
    assert!(!ws.magnets_cut(&scene.actuator, r).is_empty());
    let setup = SwarmSetup::new(&spec, None);
    for (name, mut engine) in engines(&gpu, &scene, &setup) {
        let slack = if name == "cpu" { 1e-12 } else { 2e-8 };
        let mut worst = f64::INFINITY;
        let mut check = |step: u64, states: &[RobotState]| -> std::io::Result<()> {
            for (i, s) in states.iter().enumerate() {
                let p = ws.from_plane(s.q);
                for (k, m) in scene.actuator.magnets.iter().enumerate() {
                    let d = m.distance(p);
                    worst = worst.min(d - r);
                    assert!(
                        d >= r * (1.0 - 2.0 * MAGNET_MARGIN) - slack,
                        "{name}: robot {i} inside magnet {k} (distance {d:e} m) at step {step}"
                    );
                }
            }
            Ok(())
        };
        let last = every_step(&mut engine, &scene, &setup, 300, &mut check);
        let touching = last
            .iter()
            .filter(|s| {
                let p = ws.from_plane(s.q);
                scene
                    .actuator
                    .magnets
                    .iter()
                    .any(|m| m.distance(p) < 1.05 * r)
            })
            .count();
        eprintln!(
            "{name}: {touching} of {} robots at a magnet after 0.3 s; closest approach {worst:.3e} m",
            last.len()
        );
        assert!(
            touching >= 5,
            "{name}: only {touching} robots reached a magnet"
        );
    }
}

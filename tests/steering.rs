//! Steering (section 4, eq. 12-20): the replay of an actuator schedule against an independent
//! Dormand-Prince integration of eq. 20 with the moving actuator; the convergence-point
//! calibration of eq. 14 on the paper's eff_x_cp example; invariance of the closed loop under
//! the choice of frames; a mounting error seen as tracking error and removed by calibration;
//! workspace motion with and without compensation.

mod common;

use glam::{DVec2, DVec3};

use magswarm::scene::Scene;
use magswarm::steer::run::Plan;
use magswarm::steer::schedule::Schedule;
use magswarm::steer::world::WorldRecord;
use magswarm::steer::SteerSetup;
use magswarm::swarm::model::Dynamics;
use magswarm::swarm::reference::driven_trajectory;

/// The default actuator with one robot, the paper's fluid and a 3 x 2 cm workspace, plus
/// `extra` (frames and steering sections).
fn scene(extra: &str) -> Scene {
    let text = format!("{}\n{extra}", common::one_robot_scene_toml());
    Scene::from_toml_str(&text, "<test scene>").expect("the test scene is valid")
}

fn setup_of(scene: &Scene) -> SteerSetup {
    let swarm = scene.swarm.as_ref().unwrap();
    SteerSetup::new(&scene.steering_spec().unwrap(), &scene.actuator, swarm).unwrap()
}

/// `|B|` of the actuator translated by `d`, at `p` (actuator frame at the start).
fn bmag(scene: &Scene, p: DVec3, d: DVec3) -> f64 {
    scene.actuator.b(p - d).length()
}

/// The independent reference: eq. 20 in the workspace plane, m x'' = Vm Ms grad|B| (in the
/// plane) - 6 pi eta r x', with grad|B| by central differences of |B| (h = 1 um; the error,
/// about h^2 |B'''| / 6, is far below the tolerance) and the actuator translated by the
/// schedule's `d(t)`, integrated by the swarm's adaptive Dormand-Prince 5(4) reference
/// (`swarm::reference::driven_trajectory`, rtol 1e-10), which knows nothing of steering.
fn dormand_prince(scene: &Scene, sched: &Schedule, q0: DVec2, times: &[f64]) -> Vec<DVec2> {
    let swarm = scene.swarm.as_ref().unwrap();
    let pop = &swarm.populations[0];
    let ws = &swarm.workspace;
    let ms = match pop.model {
        magswarm::MagnetizationModel::SaturatedAligned { ms } => ms,
        _ => unreachable!(),
    };
    let gamma = 6.0 * std::f64::consts::PI * swarm.medium.viscosity * pop.radius;
    let vm = pop.volume();
    let force = |t: f64, q: DVec2| -> DVec2 {
        let p = ws.plane.origin + ws.plane.u * q.x + ws.plane.v * q.y;
        let d = sched.at(t);
        let h = 1e-6;
        let g = |e: DVec3| (bmag(scene, p + e * h, d) - bmag(scene, p - e * h, d)) / (2.0 * h);
        DVec2::new(vm * ms * g(ws.plane.u), vm * ms * g(ws.plane.v))
    };
    driven_trajectory(
        &force,
        1.0 / gamma,
        pop.mass() / gamma,
        Dynamics::Inertial,
        q0,
        DVec2::ZERO,
        times,
        1e-10,
    )
    .into_iter()
    .map(|(q, _)| q)
    .collect()
}

/// The robot's path (micro-workspace frame) in world 0 of a replay.
fn replay(scene: &Scene, sched: &Schedule, q0: DVec2, t_end: f64, dt: Option<f64>) -> WorldRecord {
    let mut s = scene.clone();
    if let Some(dt) = dt {
        s.swarm.as_mut().unwrap().simulation.dt = dt;
    }
    let mut setup = setup_of(&s);
    setup.spec.goals = vec![DVec3::new(q0.x, q0.y, 0.0)];
    let every = (0.05 / setup.ctx.dt).round() as u64;
    let mut r = setup
        .run_worlds(1, 1, every, None, Some((sched, t_end)), &|_| {})
        .unwrap();
    r.remove(0)
}

/// A robot under an explicit schedule (the actuator moves 1.5 mm along u in 1 s, then 1 mm
/// along v in 1 s, then holds) against the independent Dormand-Prince integration.
///
/// Tolerance: the swarm step holds the force over a step (exact drag, first order in dt for a
/// varying force, docs/swarm.md), so its error is proportional to dt. Measured on this scene:
/// a largest difference over the run of 0.32 um at dt = 1 ms and 0.16 um at 0.5 ms, on a path
/// of 1.8 mm. The test asks for under 2 um at 1 ms and for first-order convergence (halving dt
/// at least 0.6 x the error), which shows the difference is the integrator's: a frame or sign
/// error in the moving actuator would not shrink with dt.
#[test]
fn a_replayed_schedule_matches_an_independent_dormand_prince_integration() {
    let s = scene("[steering]\n");
    let sched = Schedule::parse(
        "t,dx,dy,dz\n0,0,0,0\n1,0.0015,0,0\n2,0.0015,0,0.001\n",
        "test",
    )
    .unwrap();
    // Start on the convergence point (its in-plane coordinates), at rest.
    let setup = setup_of(&s);
    let ws = &s.swarm.as_ref().unwrap().workspace;
    let cp = ws.to_plane(setup.act_x_cp);
    let q0 = DVec2::new(cp.x, cp.y);
    let t_end = 14.0;
    let worst = |dt: f64| {
        let rec = replay(&s, &sched, q0, t_end, Some(dt));
        let times: Vec<f64> = rec.frames.iter().map(|f| f.t).collect();
        let reference = dormand_prince(&s, &sched, q0, &times);
        let mut worst: f64 = 0.0;
        for (f, r) in rec.frames.iter().zip(&reference) {
            worst = worst.max((DVec2::new(f.robot_m.x, f.robot_m.y) - *r).length());
        }
        // The robot really moved with the actuator.
        let end = rec.frames.last().unwrap().robot_m;
        assert!(
            (DVec2::new(end.x, end.y) - q0 - DVec2::new(0.0015, 0.001)).length() < 2e-5,
            "{end}"
        );
        worst
    };
    let e1 = worst(1e-3);
    let e2 = worst(5e-4);
    eprintln!(
        "replay vs Dormand-Prince: {:.3} um at dt = 1 ms, {:.3} um at 0.5 ms",
        e1 * 1e6,
        e2 * 1e6
    );
    assert!(e1 < 2e-6, "{e1} m");
    assert!(e2 < 0.6 * e1, "first order in dt: {e2} vs {e1}");
}

/// The paper's frames example (section 5.2.1): eff_x_cp = [8.78, 7.11, -8.83] cm. The scene
/// mounts the actuator upside down on the effector so that its convergence point lands there,
/// with a rotated camera and microscopes; the calibration of section 4.1 (eq. 14) recovers it
/// from the simulated measurement: within 1 um without noise (the robot has converged to the
/// maximum), within 5 sigma of the microscope's noise with it.
#[test]
fn the_convergence_point_calibration_recovers_the_papers_eff_x_cp() {
    let frames = "[frames]
eff_T_act = { position = [0.0878, 0.0711, -0.0293], orientation = { axis = [1.0, 0.0, 0.0], angle_deg = 180.0 } }
rob_T_eff = { position = [0.4, 0.1, 0.3], orientation = { axis = [0.0, 0.0, 1.0], angle_deg = 30.0 } }
eff_T_target = { position = [0.02, 0.05, 0.0], orientation = { axis = [1.0, 1.0, 0.0], angle_deg = 20.0 } }
rob_T_cam = { position = [0.6, 0.3, 0.9], rotation = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]] }
cam_T_mic = { position = [0.05, -0.02, 0.6], orientation = { axis = [0.0, 1.0, 1.0], angle_deg = 12.0 } }
";
    for (noise_px, bound) in [(0.0, 1e-6), (0.5, 5.0 * 0.5 * 1e-5 * 3f64.sqrt())] {
        let s = scene(&format!(
            "{frames}[steering]\n[steering.microscope]\nnoise_px = {noise_px}\npixel_size = 1e-5\n"
        ));
        let setup = setup_of(&s);
        let (measured, truth) =
            setup.calibrate_convergence_point(DVec3::new(1e-3, 5e-4, 0.0), 20.0);
        let paper = DVec3::new(0.0878, 0.0711, -0.0883);
        assert!(
            (truth - paper).length() < 5e-5,
            "{truth} vs the paper's {paper}"
        );
        assert!(
            (measured - truth).length() < bound,
            "{measured} vs {truth} (noise {noise_px} px)"
        );
    }
}

/// A closed loop without noise does the same in any frames: the chain of eq. 13-16 turns the
/// goal into the same actuator motion whatever the camera's, the microscopes' and the
/// effector's poses are, when the controller knows them.
#[test]
fn the_closed_loop_does_not_depend_on_the_choice_of_frames() {
    let steering = "[steering]
control = \"closed_loop\"
tolerance = 2e-4
start_offset = [0.001, 0.0]
[steering.microscope]
noise_px = 0.0
latency = 0.0
fov = 2.0
[steering.path]
shape = \"polyline\"
vertices = [[0.0, 0.0], [0.002, 0.001]]
spacing = 5e-4
";
    let frames = "[frames]
eff_T_act = { position = [0.01, 0.02, -0.03], orientation = { axis = [0.0, 1.0, 0.0], angle_deg = 90.0 } }
rob_T_eff = { position = [0.4, 0.1, 0.3], orientation = { axis = [0.0, 0.0, 1.0], angle_deg = 30.0 } }
rob_T_cam = { position = [0.4, 0.1, 1.0], rotation = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]] }
cam_T_mic = { position = [0.0, 0.0, 0.6], orientation = { axis = [0.0, 0.0, 1.0], angle_deg = 40.0 } }
M_T_m = { position = [0.001, 0.002, 0.0] }
";
    let run = |text: &str| {
        let s = scene(text);
        setup_of(&s)
            .run_worlds(1, 0, 0, None, None, &|_| {})
            .unwrap()
            .remove(0)
    };
    let plain = run(steering);
    let framed = run(&format!("{frames}{steering}"));
    assert_eq!(plain.goals.len(), 6);
    assert_eq!(plain.goals.len(), framed.goals.len());
    for (a, b) in plain.goals.iter().zip(&framed.goals) {
        assert!(a.reached && b.reached);
        assert!((a.t - b.t).abs() < 1e-9, "{} vs {}", a.t, b.t);
        assert!(
            (a.error - b.error).abs() < 1e-9,
            "{} vs {}",
            a.error,
            b.error
        );
    }
}

/// The controller believes the actuator sits 0.3 mm off where it does (a mounting error):
/// open loop then tracks 0.3 mm off the path (the robot follows the true convergence point,
/// less a lag of about 12 um: each 0.5 mm step is held ~6.4 s against the slow axis's time
/// constant of ~1.7 s); the convergence-point calibration of section 4.1 measures the offset
/// and removes it.
#[test]
fn a_mounting_error_is_tracking_error_until_the_convergence_point_is_calibrated() {
    let text = "[frames.estimated]
eff_T_act = { position = [-0.0003, 0.0, 0.0] }
[steering]
control = \"open_loop\"
start_offset = [0.0, 0.0]
[steering.path]
shape = \"polyline\"
vertices = [[0.0, 0.0], [0.0015, 0.0]]
spacing = 5e-4
";
    let s = scene(text);
    let mut setup = setup_of(&s);
    let mean_error = |setup: &SteerSetup| {
        let plan: Plan = setup.plan().unwrap();
        let r = setup
            .run_worlds(1, 0, 0, Some(&plan), None, &|_| {})
            .unwrap()
            .remove(0);
        // Goal 0 is the start (left at once: the planner's robot starts on it).
        let moved: Vec<f64> = r
            .goals
            .iter()
            .filter(|g| g.goal > 0)
            .map(|g| g.error)
            .collect();
        moved.iter().sum::<f64>() / moved.len() as f64
    };
    let before = mean_error(&setup);
    assert!((before - 3e-4).abs() < 3e-5, "{before} m");
    let (measured, truth) = setup.calibrate_convergence_point(DVec3::new(1e-3, 5e-4, 0.0), 20.0);
    assert!((measured - truth).length() < 3e-5);
    setup.spec.eff_x_cp = Some(measured);
    let after = mean_error(&setup);
    assert!(after < 3e-5, "{after} m after calibration");
}

/// The workspace moves by 1.17 mm at 3 s: with the markers re-measured every camera frame
/// (eq. 16) the error peaks and comes back under 50 um; without, it stays at the displacement.
#[test]
fn workspace_motion_is_compensated_through_the_markers() {
    let text = |compensate: bool| {
        format!(
            "[steering]
control = \"open_loop\"
compensate = {compensate}
hold = 8.0
[steering.path]
shape = \"polyline\"
vertices = [[0.0, 0.0], [0.001, 0.0]]
spacing = 5e-4
[[steering.disturbance]]
kind = \"workspace\"
at = 3.0
ramp = 0.5
displacement = [0.001, 0.0, 0.0006]
"
        )
    };
    let last_error = |compensate: bool| {
        let s = scene(&text(compensate));
        let setup = setup_of(&s);
        let plan = setup.plan().unwrap();
        assert!(plan.end > 8.0);
        let r = setup
            .run_worlds(1, 0, 0, Some(&plan), None, &|_| {})
            .unwrap()
            .remove(0);
        r.goals.last().unwrap().error
    };
    let shift = DVec3::new(0.001, 0.0, 0.0006).length();
    let with = last_error(true);
    let without = last_error(false);
    assert!(with < 5e-5, "compensated: {with} m");
    assert!(
        (without - shift).abs() < 0.05 * shift,
        "uncompensated: {without} m vs {shift} m"
    );
}

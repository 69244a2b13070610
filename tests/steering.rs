//! Steering (section 4, eq. 12-20): the replay of an actuator schedule against an independent
//! Dormand-Prince integration of eq. 20 with the moving actuator; the convergence-point
//! calibration of eq. 14 on the paper's eff_x_cp example; invariance of the closed loop under
//! the choice of frames; a mounting error seen as tracking error and removed by calibration;
//! workspace motion with and without compensation.

use crate::common;
use magswarm::steer::run::Ensemble;

use glam::{DVec2, DVec3};

use magswarm::gpu::swarm::SwarmPipeline;
use magswarm::gpu::GpuContext;
use magswarm::scene::Scene;
use magswarm::steer::gpu::run_worlds_on;
use magswarm::steer::run::Plan;
use magswarm::steer::schedule::Schedule;
use magswarm::steer::world::WorldRecord;
use magswarm::steer::SteerSetup;
use magswarm::swarm::model::Dynamics;
use magswarm::swarm::reference::{driven_trajectory, Motion};

/// The paper's actuator with one robot, the paper's fluid and a 3 x 2 cm workspace, plus
/// `extra` (frames and steering sections).
pub(crate) fn scene(extra: &str) -> Scene {
    let text = format!("{}\n{extra}", common::one_robot_scene_toml());
    Scene::from_toml_str(&text, "<test scene>").expect("the test scene is valid")
}

pub(crate) fn setup_of(scene: &Scene) -> SteerSetup {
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
    let motion = Motion {
        tau: pop.mass() / gamma,
        dynamics: Dynamics::Inertial,
        q0,
        v0: DVec2::ZERO,
    };
    driven_trajectory(&force, 1.0 / gamma, motion, times, 1e-10)
        .into_iter()
        .map(|(q, _)| q)
        .collect()
}

pub(crate) use crate::common::swarm_device as device;

/// `worlds` worlds of `setup` on the f64 CPU path or, with `gpu`, as one swarm on the device;
/// every world recorded every `every` steps.
pub(crate) fn worlds_on(
    setup: &SteerSetup,
    gpu: Option<&(GpuContext, SwarmPipeline)>,
    worlds: usize,
    every: u64,
    plan: Option<&Plan>,
    sched: Option<(&Schedule, f64)>,
) -> Vec<WorldRecord> {
    let device = gpu.map(|(ctx, pipe)| (ctx, pipe));
    let e = Ensemble::of(worlds)
        .recording(worlds, every)
        .with_plan(plan)
        .with_schedule(sched);
    run_worlds_on(setup, device, &e, &|_| {}).unwrap()
}

/// The robot's path (micro-workspace frame) in world 0 of a replay.
fn replay(scene: &Scene, sched: &Schedule, q0: DVec2, t_end: f64, dt: Option<f64>) -> WorldRecord {
    replay_on(scene, sched, q0, t_end, dt, None)
}

/// [`replay`] on the CPU or, with `gpu`, on the device.
pub(crate) fn replay_on(
    scene: &Scene,
    sched: &Schedule,
    q0: DVec2,
    t_end: f64,
    dt: Option<f64>,
    gpu: Option<&(GpuContext, SwarmPipeline)>,
) -> WorldRecord {
    let mut s = scene.clone();
    if let Some(dt) = dt {
        s.swarm.as_mut().unwrap().simulation.dt = dt;
    }
    let mut setup = setup_of(&s);
    setup.spec.goals = vec![DVec3::new(q0.x, q0.y, 0.0)];
    let every = (0.05 / setup.ctx.dt).round() as u64;
    worlds_on(&setup, gpu, 1, every, None, Some((sched, t_end))).remove(0)
}

/// The replay tests' case: the default scene, a schedule that moves the actuator 1.5 mm along
/// u in 1 s, then 1 mm along v in 1 s, then holds, and the robot's start on the convergence
/// point (its in-plane coordinates), at rest.
pub(crate) fn replay_case() -> (Scene, Schedule, DVec2) {
    let s = scene("[steering]\n");
    let sched = Schedule::parse(
        "t,dx,dy,dz\n0,0,0,0\n1,0.0015,0,0\n2,0.0015,0,0.001\n",
        "test",
    )
    .unwrap();
    let cp = s
        .swarm
        .as_ref()
        .unwrap()
        .workspace
        .to_plane(setup_of(&s).act_x_cp);
    (s, sched, DVec2::new(cp.x, cp.y))
}

/// The largest distance of a replay's recorded robot from the Dormand-Prince reference at the
/// same times, m.
pub(crate) fn from_dormand_prince(
    s: &Scene,
    sched: &Schedule,
    q0: DVec2,
    rec: &WorldRecord,
) -> f64 {
    let times: Vec<f64> = rec.frames.iter().map(|f| f.t).collect();
    let reference = dormand_prince(s, sched, q0, &times);
    rec.frames
        .iter()
        .zip(&reference)
        .map(|(f, r)| (DVec2::new(f.robot_m.x, f.robot_m.y) - *r).length())
        .fold(0.0, f64::max)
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
    let (s, sched, q0) = replay_case();
    let t_end = 14.0;
    let worst = |dt: f64| {
        let rec = replay(&s, &sched, q0, t_end, Some(dt));
        let worst = from_dormand_prince(&s, &sched, q0, &rec);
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
microscope = { noise_px = 0.0, latency = 0.0, fov = 2.0 }
path = { shape = \"polyline\", vertices = [[0.0, 0.0], [0.002, 0.001]], spacing = 5e-4 }
control = \"closed_loop\"
tolerance = 2e-4
start_offset = [0.001, 0.0]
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
            .run_worlds(&Ensemble::of(1), &|_| {})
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
path = { shape = \"polyline\", vertices = [[0.0, 0.0], [0.0015, 0.0]], spacing = 5e-4 }
control = \"open_loop\"
start_offset = [0.0, 0.0]
";
    let s = scene(text);
    let mut setup = setup_of(&s);
    let mean_error = |setup: &SteerSetup| {
        let plan: Plan = setup.plan().unwrap();
        let r = setup
            .run_worlds(&Ensemble::of(1).with_plan(Some(&plan)), &|_| {})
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
path = {{ shape = \"polyline\", vertices = [[0.0, 0.0], [0.001, 0.0]], spacing = 5e-4 }}
control = \"open_loop\"
compensate = {compensate}
hold = 8.0
disturbance = [{{ kind = \"workspace\", at = 3.0, ramp = 0.5, displacement = [0.001, 0.0, 0.0006] }}]
"
        )
    };
    let last_error = |compensate: bool| {
        let s = scene(&text(compensate));
        let setup = setup_of(&s);
        let plan = setup.plan().unwrap();
        assert!(plan.end > 8.0);
        let r = setup
            .run_worlds(&Ensemble::of(1).with_plan(Some(&plan)), &|_| {})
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

/// How far a GPU world may be from its f64 twin, m (the replay test below says why).
pub(crate) const TWIN_TOLERANCE: f64 = 5e-6;

/// The largest distance between two runs' robots (micro-workspace frame) over every recorded
/// frame of every world; the runs must have recorded the same frames.
pub(crate) fn largest_difference(a: &[WorldRecord], b: &[WorldRecord]) -> f64 {
    let mut worst: f64 = 0.0;
    assert_eq!(a.len(), b.len());
    for (ra, rb) in a.iter().zip(b) {
        assert_eq!(ra.frames.len(), rb.frames.len(), "the same frames");
        for (fa, fb) in ra.frames.iter().zip(&rb.frames) {
            assert_eq!(fa.t, fb.t);
            worst = worst.max((fa.robot_m - fb.robot_m).length());
        }
    }
    worst
}

/// The GPU ensemble's replay against the same independent Dormand-Prince integration as the
/// CPU's (the schedule of the test above, 3 s), and against its f64 CPU twin.
///
/// Tolerance (shared by the GPU steering tests): the kernels' float32 field is not the f64
/// field. Near the convergence point the force is the small difference of the magnets'
/// gradients (each about 0.4 T/m at the workspace, 6 cm from 2 cm magnets), so a relative
/// error of 1e-6 in one magnet's gradient (the far-field orders are planned for 1e-5,
/// docs/gpu.md) moves the robot's equilibrium by 0.4e-6 T/m over the plane's soft curvature
/// of 0.074 T/m^2: 5.4 um. TWIN_TOLERANCE is that, 5 um; measured 0.49 um here (the
/// Dormand-Prince difference 0.76 um, the CPU's own 0.32 um). A frame or sign error in the
/// moving points, or the noise or step index of the wrong world, is millimetres.
#[test]
fn a_replayed_schedule_on_the_gpu_matches_dormand_prince_and_its_cpu_twin() {
    let Some(gpu) =
        device("a_replayed_schedule_on_the_gpu_matches_dormand_prince_and_its_cpu_twin")
    else {
        return;
    };
    let (s, sched, q0) = replay_case();
    let t_end = 3.0;
    let on_gpu = replay_on(&s, &sched, q0, t_end, None, Some(&gpu));
    let on_cpu = replay_on(&s, &sched, q0, t_end, None, None);
    let worst = from_dormand_prince(&s, &sched, q0, &on_gpu);
    let twin = largest_difference(std::slice::from_ref(&on_gpu), &[on_cpu]);
    let end = on_gpu.frames.last().unwrap().robot_m;
    eprintln!(
        "gpu replay: {:.3} um from Dormand-Prince, {:.4} um from the CPU twin; moved {:.3} mm",
        worst * 1e6,
        twin * 1e6,
        (DVec2::new(end.x, end.y) - q0).length() * 1e3
    );
    assert!(
        (DVec2::new(end.x, end.y) - q0).length() > 1.2e-3,
        "the robot followed"
    );
    assert!(worst < TWIN_TOLERANCE, "{worst} m from Dormand-Prince");
    assert!(twin < TWIN_TOLERANCE, "{twin} m from the CPU twin");
}

/// Four worlds released around the goal (their own start draws) under an open-loop plan, with
/// a perturbation magnet near for part of the run: on the GPU each world's magnet is evaluated
/// in the steering kernel at the offsets the host plans (it arrives and leaves within a
/// segment). The same worlds on both engines stay within TWIN_TOLERANCE of each other
/// (measured 0.0006 um), while the magnet moves them by more than 100 x that: a GPU run that
/// lost the magnet's field, took it at the wrong steps, or mixed up the worlds, fails.
#[test]
fn gpu_ensembles_with_a_perturbation_magnet_match_their_cpu_twins() {
    let Some(gpu) = device("gpu_ensembles_with_a_perturbation_magnet_match_their_cpu_twins") else {
        return;
    };
    let steering = |magnet: bool| {
        let d = if magnet {
            "[[steering.disturbance]]
kind = \"magnet\"
dimension = [0.001, 0.001, 0.001]
polarization = [0.0, 0.0, 1.3]
position = [0.0, 0.0, 0.099]
on = 0.3
off = 1.2
"
        } else {
            ""
        };
        format!(
            "[steering]
path = {{ shape = \"polyline\", vertices = [[0.0, 0.0], [0.001, 0.0]], spacing = 5e-4 }}
control = \"open_loop\"
start_spread = 3e-4
arrive = 2e-5
{d}"
        )
    };
    let run = |magnet: bool, gpu: Option<&(GpuContext, SwarmPipeline)>| {
        let s = scene(&steering(magnet));
        let mut setup = setup_of(&s);
        setup.spec.max_time = 1.5;
        let plan = setup.plan().unwrap();
        worlds_on(&setup, gpu, 4, 20, Some(&plan), None)
    };
    let cpu = run(true, None);
    let on_gpu = run(true, Some(&gpu));
    let calm = run(false, None);
    let twin = largest_difference(&on_gpu, &cpu);
    let effect = largest_difference(&calm, &cpu);
    eprintln!(
        "perturbation magnet: gpu vs cpu {:.4} um; the magnet's effect {:.1} um",
        twin * 1e6,
        effect * 1e6
    );
    assert!(
        effect > 100.0 * TWIN_TOLERANCE,
        "the magnet matters: {effect} m"
    );
    assert!(twin < TWIN_TOLERANCE, "{twin} m");
}

/// A closed-loop ensemble with the microscope's noise on both engines: the controllers see
/// the same noise (it is the world's, drawn on the host) and robots within float32 of each
/// other, so every world makes the same decisions (the same goals, left at the same times)
/// and its errors agree to within TWIN_TOLERANCE (measured 0.02 um).
#[test]
fn a_closed_loop_gpu_ensemble_decides_as_its_cpu_twin() {
    let Some(gpu) = device("a_closed_loop_gpu_ensemble_decides_as_its_cpu_twin") else {
        return;
    };
    let s = scene(&format!(
        "[steering]\n{}tolerance = 2e-4\n",
        common::SHORT_CLOSED_LOOP
    ));
    let setup = setup_of(&s);
    let cpu = worlds_on(&setup, None, 6, 50, None, None);
    let on_gpu = worlds_on(&setup, Some(&gpu), 6, 50, None, None);
    let mut worst: f64 = 0.0;
    for (a, b) in cpu.iter().zip(&on_gpu) {
        assert_eq!(a.goals.len(), b.goals.len());
        for (ga, gb) in a.goals.iter().zip(&b.goals) {
            assert_eq!((ga.goal, ga.t, ga.reached), (gb.goal, gb.t, gb.reached));
            worst = worst.max((ga.error - gb.error).abs());
        }
        assert_eq!(a.end, b.end);
    }
    eprintln!(
        "closed loop, 6 worlds: {} goal events each, errors within {:.4} um",
        cpu[0].goals.len(),
        worst * 1e6
    );
    assert!(cpu[0].goals.len() >= 5);
    assert!(worst < TWIN_TOLERANCE, "{worst} m");
}

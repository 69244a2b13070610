//! Steering worlds planned ahead of their robot (src/steer/world/segment.rs): the controller
//! plans the steps up to its next need of the robot, an engine steps the robot through them,
//! and the records wait for its states. Driven here by the f64 step itself, a world planned in
//! segments must give the per-step loop's record (`World::run`) bit for bit: every frame, goal
//! event and path statistic, under a closed loop with noise, workspace motion and a
//! perturbation magnet, an open-loop plan and a replay. A record made from the wrong step's
//! robot, a segment running past an exposure, or a perturbation magnet's field left out or
//! taken at a stale point changes the record.

use glam::DVec3;

use magswarm::steer::schedule::Schedule;
use magswarm::steer::world::{disturbance_sum, Driver, World, WorldRecord, WorldSetup};
use magswarm::swarm::step::step_robot;

use crate::steering::{scene, setup_of};

/// World `index` under `driver`, recorded every `every` steps, planned in segments of at most
/// `limit` steps and stepped by the f64 step along each plan's shifts.
fn segmented(
    ws: &WorldSetup<'_>,
    index: u32,
    driver: Driver<'_>,
    every: u64,
    limit: u64,
) -> (WorldRecord, u64) {
    let mut w = World::new(ws, index);
    w.start(driver, every);
    let n = w.disturbance_count();
    let magnets = w.disturbance_magnets();
    let mut shifts = vec![DVec3::ZERO; limit as usize];
    let mut offsets = vec![None; limit as usize * n];
    let mut segments = 0;
    loop {
        let k = w.segment_bound(limit) as usize;
        assert!((1..=limit as usize).contains(&k), "bound {k}");
        let plan = w
            .plan_segment(&mut shifts[..k], &mut offsets[..k * n])
            .unwrap();
        if plan.steps == 0 {
            break;
        }
        segments += 1;
        let mut robot = w.state();
        let mut states = Vec::with_capacity(plan.steps as usize);
        for (j, shift) in shifts[..plan.steps as usize].iter().enumerate() {
            let p = ws.ctx.workspace.from_plane(robot.q) + *shift;
            let mut f = ws.actuator.field(p);
            let at = &offsets[j * n..(j + 1) * n];
            if let Some(e) = disturbance_sum(&ws.ctx.workspace, &magnets, at, robot.q) {
                f.b += e.b;
                f.jacobian += e.jacobian;
            }
            let step = (plan.first + j as u64) as u32;
            step_robot(ws.ctx, ws.pc, &f, &[], &mut robot, index, step);
            states.push(robot);
        }
        w.finish_segment(&plan, |j| states[j]);
    }
    (w.finish(), segments)
}

/// The per-step record and the segmented one of world `index`, and the segments it took.
fn both(
    extra: &str,
    driver_of: &dyn Fn(&magswarm::steer::SteerSetup) -> Option<DriverInput>,
    limit: u64,
) -> (WorldRecord, WorldRecord, u64) {
    let s = scene(extra);
    let mut setup = setup_of(&s);
    setup.spec.max_time = setup.spec.max_time.min(3.0);
    let input = driver_of(&setup);
    let ws = setup.world_setup(&setup.spec, &setup.pc);
    let driver = match &input {
        Some(DriverInput::Timed(times, end)) => Driver::Timed(times.as_slice(), *end),
        Some(DriverInput::Schedule(sched, d)) => Driver::Schedule(sched, *d),
        None => Driver::Observed,
    };
    let whole = World::new(&ws, 2).run(driver, 7).unwrap();
    let (parts, segments) = segmented(&ws, 2, driver, 7, limit);
    (whole, parts, segments)
}

/// What drives a test world, owned.
enum DriverInput {
    Timed(Vec<f64>, f64),
    Schedule(Schedule, f64),
}

/// The short closed loop, disturbed by a workspace motion and a perturbation magnet.
fn closed_loop() -> String {
    let disturbed = "[steering]
disturbance = [
  { kind = \"workspace\", at = 0.8, ramp = 0.3, displacement = [0.0003, 0.0, 0.0002] },
  { kind = \"magnet\", dimension = [0.001, 0.001, 0.001], polarization = [0.0, 0.0, 1.3], position = [0.0, 0.0, 0.099], on = 0.5, off = 0.9 },
]
camera = { translation_noise = 2e-6, rotation_noise_deg = 0.001 }
tolerance = 1e-4
";
    disturbed.to_string() + crate::common::SHORT_CLOSED_LOOP
}

#[test]
fn a_closed_loop_world_planned_between_exposures_is_the_per_step_loop_bit_for_bit() {
    let (whole, parts, segments) = both(&closed_loop(), &|_| None, 500);
    assert!(whole.goals.len() >= 2, "{} goals", whole.goals.len());
    assert!(whole.frames.len() > 100);
    assert_eq!(whole, parts);
    // Exposures every 33 steps bound the segments, and only they: the magnet's offsets are
    // planned ahead with the shifts, so its 0.4 s need no extra segment.
    let steps = (whole.end / 1e-3).round() as u64;
    eprintln!("closed loop: {steps} steps in {segments} segments");
    assert!(segments >= steps / 34, "{segments} segments");
    assert!(segments <= steps / 33 + 2, "{segments} segments");
}

#[test]
fn an_open_loop_plan_and_a_replay_planned_ahead_are_the_per_step_loop_bit_for_bit() {
    let open = "[steering]
path = { shape = \"polyline\", vertices = [[0.0, 0.0], [0.001, 0.0]], spacing = 5e-4 }
control = \"open_loop\"
start_spread = 3e-4
arrive = 2e-5
";
    let plan = |s: &magswarm::steer::SteerSetup| {
        let p = s.plan().unwrap();
        Some(DriverInput::Timed(p.times, p.end.min(3.0)))
    };
    let (whole, parts, segments) = both(open, &plan, 97);
    assert_eq!(whole, parts);
    let steps = (whole.end / 1e-3).round() as u64;
    assert!(
        segments <= steps / 97 + 1,
        "{segments} segments of {steps} steps"
    );
    let replay = |_: &magswarm::steer::SteerSetup| {
        let text = "t,dx,dy,dz\n0,0,0,0\n1,0.0015,0,0\n2,0.0015,0,0.001\n";
        Some(DriverInput::Schedule(
            Schedule::parse(text, "test").unwrap(),
            2.5,
        ))
    };
    let (whole, parts, _) = both("[steering]\n", &replay, 64);
    assert!(whole.frames.len() > 300);
    assert_eq!(whole, parts);
}

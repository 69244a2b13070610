//! The tracking law (`law = "track"`, docs/steering.md "The tracking law"): its feedforward on
//! a straight segment against the lag without it, the refusal of a speed the force cannot
//! hold, and its worlds on the GPU engine against their CPU twins.

use magswarm::steer::run::Ensemble;
use magswarm::steer::run::SteerError;
use magswarm::steer::track::TrackError;
use magswarm::steer::world::WorldRecord;
use magswarm::steer::SteerSetup;

use crate::steering::{device, scene, setup_of, TWIN_TOLERANCE};

/// A straight 8 mm segment along u at 0.4 mm/s, closed loop on an exact microscope (no noise;
/// its 20 ms latency stays, and the law predicts over it), the model the truth; `track` adds
/// `[steering.track]` keys.
fn straight(track: &str) -> SteerSetup {
    let s = scene(&format!(
        "[steering]
microscope = {{ noise_px = 0.0 }}
path = {{ shape = \"polyline\", vertices = [[-0.004, 0.0], [0.004, 0.0]], spacing = 5e-4 }}
control = \"closed_loop\"
law = \"track\"
speed = 4e-4
[steering.track]
{track}
"
    ));
    setup_of(&s)
}

fn run(setup: &SteerSetup) -> WorldRecord {
    let every = (0.01 / setup.ctx.dt).round() as u64;
    setup
        .run_worlds(&Ensemble::of(1).recording(1, every), &|_| {})
        .unwrap()
        .remove(0)
}

/// The largest distance from the robot to the reference point, and from the robot to the
/// line, over the frames at which the reference cruises (from 3 s after it left the start to
/// 3 s before it arrives: the ramps and the start are left out), m.
fn steady_errors(rec: &WorldRecord) -> (f64, f64, usize) {
    let left = rec.goals[0].t;
    let arrived = rec.goals.last().unwrap().t;
    let (mut to_ref, mut to_line, mut n) = (0.0f64, 0.0f64, 0);
    for f in &rec.frames {
        if f.t < left + 3.0 || f.t > arrived - 3.0 {
            continue;
        }
        let r = f.reference.expect("the tracking law records its reference");
        to_ref = to_ref.max((f.robot - r).length());
        to_line = to_line.max((f.robot_m.y).abs());
        n += 1;
    }
    (to_ref, to_line, n)
}

/// The feedforward alone holds the robot on the moving reference: with the model exact and no
/// noise, the robot stays within 2 um of the reference point (and of the line) while it
/// cruises. Without the feedforward and the feedback (the point on the reference) the robot
/// lags behind by the displacement it needs to feel the drag's force: hundreds of um.
#[test]
fn the_feedforward_holds_a_straight_segment_and_without_it_the_robot_lags() {
    let rec = run(&straight(""));
    let (to_ref, to_line, n) = steady_errors(&rec);
    let lag = run(&straight("kp = 0.0\nki = 0.0\nfeedforward = false"));
    let (lag_ref, _, m) = steady_errors(&lag);
    eprintln!(
        "straight segment at 0.4 mm/s: {n} frames, within {:.3} um of the reference and \
         {:.3} um of the line; without the feedforward {:.1} um behind ({m} frames)",
        to_ref * 1e6,
        to_line * 1e6,
        lag_ref * 1e6
    );
    assert!(n > 500 && m > 500, "{n} {m} frames");
    assert!(to_ref < 2e-6, "{to_ref} m from the reference");
    assert!(to_line < 2e-6, "{to_line} m from the line");
    assert!(
        lag_ref > 2e-4,
        "without the feedforward only {lag_ref} m behind"
    );
}

/// A speed the force cannot hold is refused before any world runs, naming the speed and the
/// largest the model allows; just under that largest speed the plan is made.
#[test]
fn a_speed_the_force_cannot_hold_is_refused_naming_the_largest() {
    let weak = |speed: f64| {
        let text = format!(
            "[steering]
path = {{ shape = \"polyline\", vertices = [[-0.002, 0.0], [0.002, 0.0], [0.002, 0.002]], spacing = 5e-4 }}
control = \"closed_loop\"
law = \"track\"
speed = {speed:e}
"
        );
        let mut s = scene(&text);
        for pop in &mut s.swarm.as_mut().unwrap().populations {
            pop.model = magswarm::physics::MagnetizationModel::SaturatedAligned { ms: 2e4 };
        }
        let swarm = s.swarm.clone().unwrap();
        SteerSetup::new(&s.steering_spec().unwrap(), &s.actuator, &swarm)
    };
    let Err(SteerError::Track(e)) = weak(4e-4) else {
        panic!("4e-4 m/s with a weak robot was accepted");
    };
    let TrackError::TooFast { speed, max, .. } = e.clone();
    let text = e.to_string();
    eprintln!("{text}");
    assert_eq!(speed, 4e-4);
    assert!(max > 0.0 && max < speed, "{max}");
    assert!(text.contains("steering.speed") && text.contains(&format!("{max:.4e}")));
    assert!(
        weak(0.99 * max).is_ok(),
        "just under the largest speed is refused"
    );
}

/// The largest difference of goal errors between twin worlds on two engines, m, once each
/// pair is checked to pass the same goals with the same outcome within two steps of `dt`
/// (the governor slows the reference with the robot's error, so a float32 robot may pass a
/// goal one step from its f64 twin).
fn twins_apart(a: &[WorldRecord], b: &[WorldRecord], dt: f64) -> f64 {
    let mut worst: f64 = 0.0;
    for (ra, rb) in a.iter().zip(b) {
        assert_eq!(ra.goals.len(), rb.goals.len());
        for (ga, gb) in ra.goals.iter().zip(&rb.goals) {
            assert_eq!((ga.goal, ga.reached), (gb.goal, gb.reached));
            assert!((ga.t - gb.t).abs() <= 2.0 * dt, "{} vs {}", ga.t, gb.t);
            worst = worst.max((ga.error - gb.error).abs());
        }
    }
    worst
}

/// Tracking along an L, 2 mm then 1 mm, at 0.5 mm/s with the microscope's noise.
const NOISY_L_TRACK: &str = "[steering]
microscope = { noise_px = 0.5 }
path = { shape = \"polyline\", vertices = [[0.0, 0.0], [0.002, 0.0], [0.002, 0.001]], spacing = 5e-4 }
control = \"closed_loop\"
law = \"track\"
speed = 5e-4
";

/// Tracking worlds with the microscope's noise on both engines: the controllers see the same
/// noise and robots within float32 of each other, so each world passes the same goals within
/// two steps (the reference's governor follows the robot), with errors within TWIN_TOLERANCE.
#[test]
fn tracking_worlds_on_the_gpu_decide_as_their_cpu_twins() {
    let Some(gpu) = device("tracking_worlds_on_the_gpu_decide_as_their_cpu_twins") else {
        return;
    };
    let s = scene(&format!("{NOISY_L_TRACK}start_spread = 3e-4\n"));
    let setup = setup_of(&s);
    let runs = |gpu| {
        magswarm::steer::gpu::run_worlds_on(&setup, gpu, &Ensemble::of(4).recording(4, 50), &|_| {})
            .unwrap()
    };
    let cpu = runs(None);
    let on_gpu = runs(Some((&gpu.0, &gpu.1)));
    let mut worst = twins_apart(&cpu, &on_gpu, setup.ctx.dt);
    for (a, b) in cpu.iter().zip(&on_gpu) {
        for (fa, fb) in a.frames.iter().zip(&b.frames) {
            worst = worst.max((fa.robot_m - fb.robot_m).length());
        }
        assert_eq!(a.end, b.end);
    }
    eprintln!(
        "tracking, 4 worlds: {} goal events each, path error {:.2} um (CPU), twins within {:.4} um",
        cpu[0].goals.len(),
        cpu[0].path_error.mean * 1e6,
        worst * 1e6
    );
    assert!(cpu[0].goals.len() >= 7);
    assert!(cpu.iter().all(|r| r.goals.iter().all(|g| g.reached)));
    assert!(worst < TWIN_TOLERANCE, "{worst} m");
}

/// A swarm under a moving actuator: two robots of one scene, each from its own start, under
/// the replay case's schedule (1.5 mm along u in 1 s, then 1 mm along v), each against its
/// own Dormand-Prince integration, on both engines: within 10 um (measured: the one-robot
/// replay's 0.3 um, and float32 on the GPU).
#[test]
fn a_swarm_replay_moves_every_robot_as_an_independent_integration() {
    use crate::steering::{from_dormand_prince, replay_case, worlds_on};
    let (s, sched, q0) = replay_case();
    let mut setup = setup_of(&s);
    let starts = [q0, q0 + glam::DVec2::new(6e-4, -4e-4)];
    setup.spec.goals = vec![glam::DVec3::new(q0.x, q0.y, 0.0)];
    setup.spec.world_starts = starts.iter().map(|q| q.extend(0.0)).collect();
    let every = (0.05 / setup.ctx.dt).round() as u64;
    let gpu = device("a_swarm_replay_moves_every_robot_as_an_independent_integration");
    for engine in [None, gpu.as_ref()] {
        let recs = worlds_on(&setup, engine, 2, every, None, Some((&sched, 6.0)));
        for (k, (rec, q)) in recs.iter().zip(starts).enumerate() {
            let worst = from_dormand_prince(&s, &sched, q, rec);
            eprintln!(
                "swarm replay ({}), robot {k}: {:.3} um from Dormand-Prince",
                if engine.is_some() { "gpu" } else { "cpu" },
                worst * 1e6
            );
            assert!(worst < 1e-5, "robot {k}: {worst} m");
            let start = rec.frames[0].robot_m.truncate();
            assert!((start - q).length() < 1e-12, "robot {k} starts at {start}");
        }
    }
}

/// A short tracking path with `[steering.uncertainty]` holding `unc` (none when empty).
fn uncertain(unc: &str) -> SteerSetup {
    let table = if unc.is_empty() {
        String::new()
    } else {
        format!("[steering.uncertainty]\n{unc}\n")
    };
    setup_of(&scene(&format!("{NOISY_L_TRACK}{table}")))
}

const WIDE: &str = "viscosity = 0.1\nms = 0.05\nradius = 0.02\nmounting_translation = 1e-4
mounting_rotation_deg = 0.1\ncalibration_translation = 3e-5\ncalibration_rotation_deg = 0.005
success_tolerance = 6.5e-5";

/// A zero-width `[steering.uncertainty]` is no uncertainty: the same worlds to the bit.
#[test]
fn a_zero_width_uncertainty_changes_nothing() {
    let none = uncertain("")
        .run_worlds(&Ensemble::of(3).recording(3, 50), &|_| {})
        .unwrap();
    let zero = uncertain("viscosity = 0.0\nmounting_translation = 0.0")
        .run_worlds(&Ensemble::of(3).recording(3, 50), &|_| {})
        .unwrap();
    assert_eq!(none, zero);
}

/// An ensemble's worlds differ (each draws its own truth) and the same seed gives the same
/// worlds on either engine (the draws are the host's; the robots within float32).
#[test]
fn ensemble_worlds_are_drawn_alike_on_both_engines() {
    let setup = uncertain(WIDE);
    let cpu = setup
        .run_worlds(&Ensemble::of(4).recording(4, 50), &|_| {})
        .unwrap();
    let means: Vec<f64> = cpu.iter().map(|r| r.path_error.mean).collect();
    assert!(
        means.windows(2).all(|w| w[0] != w[1]),
        "the worlds are alike: {means:?}"
    );
    let Some(gpu) = device("ensemble_worlds_are_drawn_alike_on_both_engines") else {
        return;
    };
    let on_gpu = magswarm::steer::gpu::run_worlds_on(
        &setup,
        Some((&gpu.0, &gpu.1)),
        &Ensemble::of(4).recording(4, 50),
        &|_| {},
    )
    .unwrap();
    let worst = twins_apart(&cpu, &on_gpu, setup.ctx.dt);
    eprintln!(
        "ensemble of 4 on both engines: goal errors within {:.4} um",
        worst * 1e6
    );
    assert!(worst < TWIN_TOLERANCE, "{worst} m");
}

/// The success count of an ensemble (unrecorded worlds: the 95th percentile from a histogram
/// within 3 %) against its worlds run one by one and recorded (the exact percentile): the
/// same decision for every world whose percentile is not within 3 % of the tolerance.
#[test]
fn the_success_probability_is_that_of_the_worlds_one_by_one() {
    use magswarm::steer::ensemble::succeeded;
    use magswarm::steer::world::{Driver, World};
    let setup = uncertain(WIDE);
    let tol = setup.spec.uncertainty.unwrap().success_tolerance;
    let ensemble = setup.run_worlds(&Ensemble::of(8), &|_| {}).unwrap();
    let ws = setup.world_setup(&setup.spec, &setup.pc);
    let (mut checked, mut ok) = (0, 0);
    for (i, e) in ensemble.iter().enumerate() {
        let alone = World::new(&ws, i as u32).run(Driver::Observed, 1).unwrap();
        let p95 = alone.path_error.p95;
        assert!(
            (e.path_error.p95 / p95 - 1.0).abs() < 0.03,
            "{} vs {p95}",
            e.path_error.p95
        );
        // The same path errors (a running mean against a sorted sum: the last bits).
        let (a, b) = (e.path_error.mean, alone.path_error.mean);
        assert!((a - b).abs() <= 1e-12 * b, "world {i}: {a} vs {b}");
        if (p95 / tol - 1.0).abs() > 0.03 {
            assert_eq!(succeeded(e, tol), succeeded(&alone, tol), "world {i}");
            checked += 1;
        }
        ok += succeeded(&alone, tol) as usize;
    }
    eprintln!("8 worlds: {ok} succeeded one by one; {checked} decisions compared");
    assert!(checked >= 6);
    assert!(
        ok > 0 && ok < 8,
        "a test ensemble should have both outcomes: {ok}"
    );
}

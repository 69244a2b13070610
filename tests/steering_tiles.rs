//! Steering worlds on the GPU take their field from tiles of the box their field points take
//! (src/steer/gpu.rs, `steering_tiles`; the nodes' field in f64 from the host), and a segment
//! whose field points leave the box evaluates its field directly. A replay whose arm travels
//! beyond the box uses both kernels and still follows its CPU twin within the steering tests'
//! TWIN_TOLERANCE (the GPU twin tests of tests/steering.rs check the tiled path alone).

use glam::DVec3;

use crate::steering::TWIN_TOLERANCE;
use crate::steering::{device, largest_difference, replay_case, replay_on, setup_of};

use magswarm::steer::gpu::run_worlds_gpu_profiled;
use magswarm::steer::schedule::Schedule;

#[test]
fn segments_beyond_the_tiled_box_evaluate_the_field_directly() {
    let test = "segments_beyond_the_tiled_box_evaluate_the_field_directly";
    let Some(gpu) = device(test) else {
        return;
    };
    let (s, _, q0) = replay_case();
    // The arm travels 12 mm along u in 3 s: beyond the box (the replay's one goal and a 2 mm
    // margin), and back.
    let sched = Schedule::parse("t,dx,dy,dz\n0,0,0,0\n3,0.012,0,0\n6,0,0,0\n", test).unwrap();
    let t_end = 6.0;
    let mut setup = setup_of(&s);
    setup.spec.goals = vec![DVec3::new(q0.x, q0.y, 0.0)];
    let (_, profile) = run_worlds_gpu_profiled(
        &setup,
        (&gpu.0, &gpu.1),
        &magswarm::steer::run::Ensemble::of(1).with_schedule(Some((&sched, t_end))),
    )
    .unwrap();
    eprintln!(
        "{test}: {} of {} segments from the tiles",
        profile.tiled_segments, profile.segments
    );
    assert!(
        profile.tiled_segments > 0,
        "the tiles serve the start and the end"
    );
    assert!(
        profile.tiled_segments < profile.segments,
        "the arm's far reach is outside the box"
    );
    let on_gpu = replay_on(&s, &sched, q0, t_end, None, Some(&gpu));
    let on_cpu = replay_on(&s, &sched, q0, t_end, None, None);
    let twin = largest_difference(std::slice::from_ref(&on_gpu), &[on_cpu]);
    eprintln!("{test}: {:.4} um from the CPU twin", twin * 1e6);
    assert!(twin < TWIN_TOLERANCE, "{twin} m from the CPU twin");
}

//! The engine layer (`magswarm::engine`): the CPU path gives the f64 reference exactly, the GPU
//! path agrees with it within the GPU field's tolerances, and the auto policy for swarms takes
//! the device whatever the swarm's size.

use crate::common;

use glam::DVec3;
use magswarm::engine::{Backend, Engine, FieldEngine, SwarmEngines};
use magswarm::scene::Scene;
use magswarm::swarm::run::{workspace_convergence_point, SwarmSetup};

fn random_points(rng: &mut common::Rng, n: usize) -> Vec<DVec3> {
    (0..n)
        .map(|_| {
            DVec3::new(
                rng.uniform(-0.05, 0.05),
                rng.uniform(-0.02, 0.02),
                rng.uniform(0.02, 0.12),
            )
        })
        .collect()
}

#[test]
fn the_cpu_engine_is_the_f64_reference_bit_for_bit() {
    let scene = Scene::default_scene();
    let mut rng = common::Rng::fresh("the_cpu_engine_is_the_f64_reference_bit_for_bit");
    let points = random_points(&mut rng, 2000);
    let engine = Engine::Cpu;
    let field = FieldEngine::new(&engine).unwrap();
    assert_eq!(field.max_chunk(4), None);
    let got = field.eval_points(&scene.actuator, &points).unwrap();
    for (p, s) in points.iter().zip(&got) {
        let want = scene.actuator.field(*p);
        assert_eq!(s.b, want.b, "at {p}");
        assert_eq!(s.jacobian, want.jacobian, "at {p}");
    }
}

#[test]
fn the_gpu_engine_agrees_with_the_reference_and_the_evaluator_with_both() {
    let Some(ctx) = common::gpu("the_gpu_engine_agrees_with_the_reference") else {
        return;
    };
    let scene = Scene::default_scene();
    let mut rng = common::Rng::fresh("the_gpu_engine_agrees_with_the_reference");
    let points = random_points(&mut rng, 3000);
    let engine = Engine::Gpu(std::sync::Arc::new(ctx));
    let field = FieldEngine::new(&engine).unwrap();
    let limit = field.max_chunk(4).expect("a GPU has a chunk limit");
    assert!(limit >= 64 && field.default_chunk(4) == limit);
    let got = field.eval_points(&scene.actuator, &points).unwrap();
    // Chunks smaller than the point set: the evaluator streams them through one buffer.
    let mut ev = field.evaluator(&scene.actuator, 1000).unwrap();
    let streamed = ev.eval(&points).unwrap();
    for ((p, s), t) in points.iter().zip(&got).zip(&streamed) {
        let want = scene.actuator.field(*p);
        // The points lie both within and beyond 2 magnet sizes (4 cm) of the centres; the
        // looser near-field tolerance of tests/gpu_field/ bounds both: B within 2e-4 and J
        // within 1e-3 of the sums of the magnets' own magnitudes (justified there; the four
        // magnets' fields cancel near the axis, which is no error of the kernel's).
        let parts: Vec<_> = scene.actuator.magnets.iter().map(|m| m.field(*p)).collect();
        let sum_b: f64 = parts.iter().map(|f| f.b.length()).sum();
        let sum_j: f64 = parts.iter().map(|f| common::fro(f.jacobian)).sum();
        let eb = (s.b - want.b).length() / sum_b;
        let ej = common::fro(s.jacobian - want.jacobian) / sum_j;
        assert!(eb < 2e-4 && ej < 1e-3, "at {p}: B {eb:e}, J {ej:e}");
        assert_eq!(s.b, t.b, "chunking changed a value at {p}");
    }
}

#[test]
fn the_swarm_policy_takes_the_gpu_whatever_the_swarm_s_size() {
    let Some(_ctx) = common::gpu("the_swarm_policy") else {
        return;
    };
    let scene = Scene::default_scene();
    let spec = scene.swarm.clone().expect("the default scene has robots");
    let cp = workspace_convergence_point(&scene.actuator, &spec.workspace).map(|c| c.position);
    let setup = SwarmSetup::new(&spec, cp);
    // `auto` and `gpu` both take the device, even a CPU adapter: the interpolated field puts
    // it ahead of the f64 path from a few robots (docs/gpu.md, "Many steps per dispatch").
    for b in [Backend::Auto, Backend::Gpu] {
        let (e, notes) = SwarmEngines::new(b).unwrap();
        assert_eq!(e.effective().backend_name(), "gpu", "{b:?}");
        assert!(notes.is_empty(), "{notes:?}");
        let (_, fallback) = e.swarm_engine(&scene.actuator, &setup).unwrap();
        assert!(fallback.is_none());
        assert_eq!(e.effective().backend_name(), "gpu");
    }
    let (e, notes) = SwarmEngines::new(Backend::Cpu).unwrap();
    assert!(notes.is_empty());
    assert_eq!(e.effective().precision(), "f64");
}

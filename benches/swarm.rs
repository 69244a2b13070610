//! Criterion bench of one swarm step (field + force + integration per robot) on the default
//! scene's workspace: the f64 CPU engine and the float32 GPU kernels, 100,000 robots placed at
//! random (2,000 under `CI` or `MAGSWARM_BENCH_QUICK`). On the GPU the field is evaluated at
//! every robot (`direct`) or interpolated over workspace tiles (`interpolated`), side by side.
//! The GPU part skips, loudly, without an adapter. `magswarm bench swarm` reports the same
//! with the field bench beside it.

mod setup;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

use magswarm::engine::SwarmEngine;
use magswarm::gpu::swarm::SwarmPipeline;
use magswarm::gpu::{instance_from_env, GpuContext};
use magswarm::rng::SplitMix64;
use magswarm::scene::Scene;
use magswarm::swarm::model::FieldEvaluation;
use magswarm::swarm::run::{workspace_convergence_point, SwarmSetup};
use magswarm::swarm::starts::random_starts;

fn bench(c: &mut Criterion) {
    let quick = setup::quick();
    let n = if quick { 2_000 } else { 100_000 };
    let scene = Scene::default_scene();
    let spec = scene.swarm.clone().expect("default workspace");
    let ws = &spec.workspace;
    let mut rng = SplitMix64::new(3);
    let [hu, hv] = ws.boundary.half_extent();
    let radius = spec.populations[0].radius;
    let starts = random_starts(
        ws,
        &scene.actuator,
        radius,
        [-hu, hu],
        [-hv, hv],
        n,
        &mut rng,
    )
    .expect("the default workspace has room");
    let pop = spec.populations[0].with_starts(starts);
    let cp = workspace_convergence_point(&scene.actuator, ws).map(|c| c.position);
    let setup = SwarmSetup::with_populations(&spec, &[pop], cp);
    let mut g = c.benchmark_group("swarm_step");
    g.throughput(Throughput::Elements(n as u64));
    g.sample_size(10);
    let mut cpu = SwarmEngine::cpu(&setup);
    g.bench_function(BenchmarkId::new("cpu_f64", n), |b| {
        b.iter(|| cpu.advance(&scene.actuator, &setup, 1).expect("step"))
    });
    match GpuContext::from_env(&instance_from_env()) {
        Ok(ctx) => {
            let pipe = SwarmPipeline::new(&ctx).expect("pipeline");
            for mode in [FieldEvaluation::Direct, FieldEvaluation::Interpolated] {
                let mut setup = setup.clone();
                setup.ctx.field = mode;
                let mut gpu =
                    SwarmEngine::gpu(&ctx, &pipe, &scene.actuator, &setup).expect("buffers");
                let name = format!("{} {}", ctx.summary.name, mode.name());
                g.bench_function(BenchmarkId::new(name, n), |b| {
                    b.iter(|| gpu.advance(&scene.actuator, &setup, 1).expect("step"))
                });
            }
        }
        Err(e) => eprintln!("\n*** swarm bench (GPU part) SKIPPED: {e} ***\n"),
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

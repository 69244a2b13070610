//! Criterion bench of the float32 GPU field kernel, B and the Jacobian and B alone, on the
//! default scene's xz-plane (1024 x 1024; 64 x 64 under `CI` or `MAGSWARM_BENCH_QUICK`), end to end per chunk:
//! upload, plan, dispatch, readback. Skips, loudly, without an adapter.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

use magswarm::gpu::field::{default_chunk, FieldPipeline, FieldRun, GpuBValue, GpuFieldValue};
use magswarm::gpu::{instance_from_env, GpuContext};
use magswarm::grid::bench_plane;
use magswarm::scene::Scene;

fn bench(c: &mut Criterion) {
    let ctx = match GpuContext::from_env(&instance_from_env()) {
        Ok(ctx) => ctx,
        Err(e) => {
            eprintln!("\n*** gpu_field bench SKIPPED: {e} ***\n");
            return;
        }
    };
    let quick =
        std::env::var_os("CI").is_some() || std::env::var_os("MAGSWARM_BENCH_QUICK").is_some();
    let n = if quick { 64 } else { 1024 };
    let grid = bench_plane(n, n);
    let points = grid.points();
    let actuator = Scene::default_scene().actuator;
    let pipeline = FieldPipeline::new(&ctx).expect("pipeline");
    let run = FieldRun::new(
        &ctx,
        &pipeline,
        &actuator,
        default_chunk(&ctx, actuator.magnets.len()).min(points.len()),
    )
    .expect("buffers");
    let mut full: Vec<GpuFieldValue> = Vec::with_capacity(points.len());
    let mut g = c.benchmark_group("gpu_field_b_jacobian");
    g.throughput(Throughput::Elements(points.len() as u64));
    g.sample_size(10);
    g.bench_function(
        BenchmarkId::new(ctx.summary.name.clone(), points.len()),
        |b| {
            b.iter(|| {
                full.clear();
                run.run_all(&ctx, &pipeline, &actuator, &points, &mut full)
                    .expect("run");
            })
        },
    );
    g.finish();
    let mut b_only: Vec<GpuBValue> = Vec::with_capacity(points.len());
    let mut g = c.benchmark_group("gpu_field_b_only");
    g.throughput(Throughput::Elements(points.len() as u64));
    g.sample_size(10);
    g.bench_function(
        BenchmarkId::new(ctx.summary.name.clone(), points.len()),
        |b| {
            b.iter(|| {
                b_only.clear();
                run.run_all(&ctx, &pipeline, &actuator, &points, &mut b_only)
                    .expect("run");
            })
        },
    );
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

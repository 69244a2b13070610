//! Criterion bench of the float32 GPU field kernel, B and the Jacobian and B alone, on the
//! default scene's xz-plane (1024 x 1024; 64 x 64 under `CI` or `MAGSWARM_BENCH_QUICK`), end to end per chunk:
//! upload, plan, dispatch, readback. Skips, loudly, without an adapter.

mod setup;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

use magswarm::gpu::field::{
    default_chunk, FieldPipeline, FieldRecord, FieldRun, GpuBValue, GpuFieldValue,
};
use magswarm::gpu::{instance_from_env, GpuContext};

fn bench(c: &mut Criterion) {
    let ctx = match GpuContext::from_env(&instance_from_env()) {
        Ok(ctx) => ctx,
        Err(e) => {
            eprintln!("\n*** gpu_field bench SKIPPED: {e} ***\n");
            return;
        }
    };
    let quick = setup::quick();
    let n = if quick { 64 } else { 1024 };
    let (points, actuator) = setup::default_plane(n);
    let pipeline = FieldPipeline::new(&ctx).expect("pipeline");
    let run = FieldRun::new(
        &ctx,
        &pipeline,
        &actuator,
        default_chunk(&ctx, actuator.magnets.len()).min(points.len()),
    )
    .expect("buffers");
    bench_output::<GpuFieldValue>(
        c,
        "gpu_field_b_jacobian",
        &ctx,
        &pipeline,
        &run,
        &actuator,
        &points,
    );
    bench_output::<GpuBValue>(
        c,
        "gpu_field_b_only",
        &ctx,
        &pipeline,
        &run,
        &actuator,
        &points,
    );
}

/// One benchmark group: the kernel writing records of type `T` (B and the Jacobian, or B).
fn bench_output<T: FieldRecord>(
    c: &mut Criterion,
    group: &str,
    ctx: &GpuContext,
    pipeline: &FieldPipeline,
    run: &FieldRun,
    actuator: &magswarm::physics::Actuator,
    points: &[glam::DVec3],
) {
    let mut out: Vec<T> = Vec::with_capacity(points.len());
    let mut g = c.benchmark_group(group);
    g.throughput(Throughput::Elements(points.len() as u64));
    g.sample_size(10);
    g.bench_function(
        BenchmarkId::new(ctx.summary.name.clone(), points.len()),
        |b| {
            b.iter(|| {
                out.clear();
                run.run_all(ctx, pipeline, actuator, points, &mut out)
                    .expect("run");
            })
        },
    );
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

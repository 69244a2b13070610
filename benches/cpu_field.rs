//! Criterion bench of the f64 CPU field with Jacobian on the default scene's xz-plane, on one
//! thread and on all cores. Under `CI` or `MAGSWARM_BENCH_QUICK` the grid shrinks so that CI
//! only smoke-runs it. The same points through magpylib: `tools/bench_vs_magpylib.py`.

mod setup;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

use magswarm::eval::{eval_points_cpu, eval_points_cpu_serial};

fn bench(c: &mut Criterion) {
    let quick = setup::quick();
    let n = if quick { 16 } else { 256 };
    let (points, actuator) = setup::default_plane(n);
    let mut g = c.benchmark_group("cpu_field_b_jacobian");
    g.throughput(Throughput::Elements(points.len() as u64));
    if quick {
        g.sample_size(10);
    }
    g.bench_function(BenchmarkId::new("one_thread", points.len()), |b| {
        b.iter(|| eval_points_cpu_serial(&actuator, &points))
    });
    g.bench_function(BenchmarkId::new("all_threads", points.len()), |b| {
        b.iter(|| eval_points_cpu(&actuator, &points))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! Criterion bench of the hybrid vision calibration in the paper's case (3 sensors, 20 views,
//! 42 points per microscope view, 0.3 px noise): three planar calibrations and the bundle
//! adjustment. Under `CI` or `MAGSWARM_BENCH_QUICK`, 6 views.

mod setup;

use criterion::{criterion_group, criterion_main, Criterion};

use magswarm::vision::calibrate::calibrate;
use magswarm::vision::rig::SyntheticRig;

fn bench(c: &mut Criterion) {
    let quick = setup::quick();
    let views = if quick { 6 } else { 20 };
    let syn = SyntheticRig::paper(views, 1);
    let obs = syn.observe(0.3, 1);
    let mut g = c.benchmark_group("calibration");
    g.sample_size(10);
    g.bench_function(format!("paper_case_{views}_views"), |b| {
        b.iter(|| calibrate(&syn.truth, &obs).expect("calibrates"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

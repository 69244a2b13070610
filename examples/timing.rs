use glam::DVec3;
use magswarm::gpu::field::{default_chunk, FieldPipeline, FieldRun};
use magswarm::gpu::{instance_from_env, GpuContext};
use magswarm::physics::{Actuator, CuboidMagnet};
use std::time::Instant;
fn main() {
    let ctx = GpuContext::from_env(&instance_from_env()).unwrap();
    let pipe = FieldPipeline::new(&ctx).unwrap();
    let m = CuboidMagnet::axis_aligned(
        DVec3::new(0.02, 0.02, 0.01),
        DVec3::new(0.0, 0.0, 1.3),
        DVec3::ZERO,
    );
    let a = Actuator {
        magnets: vec![m; 4],
    };
    for d in [0.01f64, 0.03, 0.045, 0.06, 0.1, 0.2, 0.5, 2.0] {
        let n = 1 << 20;
        let pts: Vec<DVec3> = (0..n)
            .map(|i| {
                let t = i as f64 / n as f64 * 6.283;
                DVec3::new(d * t.cos(), 0.0, d * t.sin())
            })
            .collect();
        let run = FieldRun::new(&ctx, &pipe, &a, default_chunk(&ctx)).unwrap();
        let mut out = Vec::new();
        run.run_chunk(&ctx, &pipe, &a, &pts, &mut out).unwrap();
        let t = Instant::now();
        for _ in 0..3 {
            out.clear();
            run.run_chunk(&ctx, &pipe, &a, &pts, &mut out).unwrap();
        }
        let dt = t.elapsed().as_secs_f64() / 3.0;
        let plan = magswarm::gpu::field::plan_groups(&a, &pts[..64]);
        println!(
            "d = {d} m: {:.2} Mpts/s (4 magnets), plan {:?}",
            n as f64 / dt / 1e6,
            plan[0]
        );
    }
}

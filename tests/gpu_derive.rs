//! The derived-quantities kernel (|B|, grad |B|, force) against its CPU twin on fresh random
//! inputs: random B (1 uT to 1 T, any direction) and random symmetric traceless Jacobians,
//! for all three magnetisation models. Tolerance 2e-6 relative to the natural scale of each
//! output (|B|; |J|; Vm |M| |J|): a float32 evaluation of a dozen operations, each rounded to
//! 6e-8, with no cancellation beyond that of a 3x3 product.

use crate::common::{gpu, Rng};
use glam::DVec3;
use magswarm::gpu::derive::{derive_gpu, DerivePipeline};
use magswarm::gpu::field::{to_sample, GpuFieldValue};
use magswarm::physics::{force, MagnetizationModel};

#[test]
fn derive_kernel_matches_cpu_twin() {
    let Some(ctx) = gpu("gpu_derive") else { return };
    let pipeline = DerivePipeline::new(&ctx).unwrap();
    let mut rng = Rng::fresh("gpu_derive");
    let n = 5000;
    let inputs: Vec<GpuFieldValue> = (0..n)
        .map(|_| {
            let b = rng.unit_vector() * 10f64.powf(rng.uniform(-6.0, 0.0));
            let s = 10f64.powf(rng.uniform(-3.0, 2.0));
            let (jxx, jyy) = (rng.normal() * s, rng.normal() * s);
            let v = [
                b.x,
                b.y,
                b.z,
                jxx,
                rng.normal() * s,
                rng.normal() * s,
                jyy,
                rng.normal() * s,
            ];
            v.map(|x| x as f32)
        })
        .collect();
    let volume = 6.5e-11;
    let models = [
        MagnetizationModel::SaturatedAligned { ms: 1.0e6 },
        MagnetizationModel::FixedMoment {
            moment: DVec3::new(1e-5, -3e-5, 2e-5),
        },
        MagnetizationModel::LinearSoft {
            chi: 5.0,
            ms: 3.0e5,
        },
    ];
    for model in models {
        let got = derive_gpu(&ctx, &pipeline, &model, volume, &inputs).unwrap();
        for (v, g) in inputs.iter().zip(&got) {
            let s = to_sample(v);
            let jn = (0..3)
                .map(|k| s.jacobian.col(k).length_squared())
                .sum::<f64>()
                .sqrt();
            let mag = s.magnitude();
            assert!(
                (g[0] as f64 - mag).abs() <= 2e-6 * mag,
                "|B| {} vs {mag}",
                g[0]
            );
            let grad = DVec3::new(g[1] as f64, g[2] as f64, g[3] as f64);
            assert!(
                (grad - s.grad_magnitude()).length() <= 2e-6 * jn,
                "grad {grad:?} vs {:?}",
                s.grad_magnitude()
            );
            let f = DVec3::new(g[4] as f64, g[5] as f64, g[6] as f64);
            let f_ref = force(&model, volume, &s);
            let m = magswarm::physics::force::magnetization(&model, volume, s.b).length();
            assert!(
                (f - f_ref).length() <= 2e-6 * volume * m * jn + 1e-30,
                "{model:?}: F {f:?} vs {f_ref:?}"
            );
        }
    }
}

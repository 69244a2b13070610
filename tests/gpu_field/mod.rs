//! The float32 field kernel against the f64 reference on fresh random scenes and points, at
//! every distance from 0.2 mm off a face out to 1000 magnet sizes.
//!
//! Tolerances (the GPU field issue's): B within 2e-4 relative inside 2 magnet sizes and 1e-5
//! beyond; the Jacobian within 1e-3 of its norm inside 2 sizes and 1e-4 beyond. Justification:
//! the near closed form in float32 carries rounding of a few 1e-7 per corner term, amplified by
//! the cancellation of the corner sums, which grows towards the switch at 2 sizes; beyond it the
//! dipole sum's truncation is held below 1e-5 (B) by the planned orders and its rounding is
//! ~1e-7 with no cancellation. The B-only kernel (the same arithmetic with the Jacobian's
//! compiled out) is held to the same B tolerances on the same points, and to the full kernel's
//! B within 1e-5 of |B| (measured at most 5e-7: the compiler contracts the same sums into fused
//! multiply-adds differently once the Jacobian is gone; a wrong index would be of order one).

use crate::common::{fro, gpu, Rng};
use glam::DVec3;
use magswarm::gpu::field::{eval_b_gpu, eval_points_gpu, FieldPipeline};
use magswarm::physics::far_field::NEAR_SWITCH_SIZES;
use magswarm::physics::{Actuator, CuboidMagnet};
use magswarm::scene::Scene;

const BANDS: [f64; 9] = [0.0, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 1001.0];

/// A point at ray distance `delta` (m) beyond the surface of `m`, along local direction `u`.
fn off_surface(m: &CuboidMagnet, u: DVec3, delta: f64) -> DVec3 {
    let h = 0.5 * m.dimension;
    let t = (0..3)
        .map(|k| h[k] / u[k].abs())
        .fold(f64::INFINITY, f64::min);
    m.position + m.orientation * (u * (t + delta))
}

#[derive(Default, Clone, Copy)]
struct Stat {
    n: usize,
    max_b: f64,
    sum_b2: f64,
    max_j: f64,
    sum_j2: f64,
}

#[test]
fn gpu_field_matches_f64_reference_by_distance_band() {
    let Some((ctx, pipeline, mut rng)) = crate::common::gpu_field("gpu_field_by_band") else {
        return;
    };
    let mut stats = [Stat::default(); 8];
    let mut worst_kernels: f64 = 0.0;
    for _ in 0..40 {
        let size = rng.uniform(0.003, 0.02);
        let m = rng.magnet(size, 0.05);
        let a = Actuator { magnets: vec![m] };
        let mut pts = Vec::new();
        for k in 0..4096 {
            let u = rng.unit_vector();
            let p = match k % 8 {
                // Inside the magnet.
                0 => rng.inside(&m, 0.98),
                // Either side of the near/far switch.
                1 => {
                    m.position + u * m.size() * NEAR_SWITCH_SIZES * (1.0 + rng.uniform(-1e-3, 1e-3))
                }
                // 0.2 mm off the surface out to 1000 sizes, log-uniform.
                _ => {
                    let lo: f64 = 2e-4;
                    let hi = 1000.0 * m.size();
                    off_surface(
                        &m,
                        m.orientation.inverse() * u,
                        lo * (hi / lo).powf(rng.unit()),
                    )
                }
            };
            pts.push(p);
        }
        let got = eval_points_gpu(&ctx, &pipeline, &a, &pts).unwrap();
        let b_only = eval_b_gpu(&ctx, &pipeline, &a, &pts).unwrap();
        for ((p, g), bo) in pts.iter().zip(&got).zip(&b_only) {
            let exact = a.field(*p);
            let d = (*p - m.position).length() / m.size();
            let band = BANDS.iter().rposition(|b| d >= *b).unwrap().min(7);
            let eb = (g.b - exact.b).length() / exact.b.length();
            let eo = (*bo - exact.b).length() / exact.b.length();
            let e_kernels = (*bo - g.b).length() / exact.b.length();
            let ej = fro(g.jacobian - exact.jacobian) / fro(exact.jacobian);
            // The kernel compares a point's distance with the switch in float32 (a relative
            // rounding of a few 1e-7 from the float32 coordinates), so a point within 1e-6 of
            // the switch may take either form, and is held to the near form's tolerance
            // (measured: at 2.0000000005 sizes the kernel's B was 1.35e-5 off, the closed
            // form's error there, where the dipole sum of its orders is 6.9e-7 off in f64;
            // MAGSWARM_TEST_SEED=1798183710104538401).
            let (tb, tj) = if d < NEAR_SWITCH_SIZES * (1.0 + 1e-6) {
                (2e-4, 1e-3)
            } else {
                (1e-5, 1e-4)
            };
            assert!(
                g.is_finite(),
                "non-finite GPU field at {p:?} ({d:.3} sizes) of {m:?}"
            );
            assert!(eb <= tb && ej <= tj, "at {d:.4} sizes from {m:?}, point {p:?}: B error {eb:e} (tol {tb:e}), J error {ej:e} (tol {tj:e})");
            assert!(
                eo <= tb && e_kernels <= 1e-5,
                "B-only kernel at {d:.4} sizes from {m:?}, point {p:?}: error {eo:e} (tol \
                 {tb:e}), {e_kernels:e} of |B| from the full kernel's B"
            );
            worst_kernels = worst_kernels.max(e_kernels);
            let s = &mut stats[band];
            s.n += 1;
            s.max_b = s.max_b.max(eb);
            s.sum_b2 += eb * eb;
            s.max_j = s.max_j.max(ej);
            s.sum_j2 += ej * ej;
        }
    }
    println!("\nB-only kernel against the full kernel's B: max {worst_kernels:.1e} of |B|");
    println!("\n| distance (sizes) | points | B max | B rms | J max | J rms |\n|---|---|---|---|---|---|");
    for (i, s) in stats.iter().enumerate() {
        if s.n > 0 {
            println!(
                "| {}-{} | {} | {:.1e} | {:.1e} | {:.1e} | {:.1e} |",
                BANDS[i],
                BANDS[i + 1],
                s.n,
                s.max_b,
                (s.sum_b2 / s.n as f64).sqrt(),
                s.max_j,
                (s.sum_j2 / s.n as f64).sqrt()
            );
        }
    }
}

/// Several magnets at once, including the default actuator: superposition on the GPU matches
/// the reference, with errors measured against the sum of the magnets' |B| (the total may
/// cancel, as it nearly does at the convergence point).
#[test]
fn gpu_field_superposes_many_magnets() {
    let Some((ctx, pipeline, mut rng)) = crate::common::gpu_field("gpu_field_superposition") else {
        return;
    };
    let mut scenes = vec![Scene::default_scene().actuator];
    for _ in 0..5 {
        let n = 2 + (rng.next_u64() % 3) as usize;
        scenes.push(Actuator {
            magnets: (0..n).map(|_| rng.magnet(0.01, 0.03)).collect(),
        });
    }
    for a in &scenes {
        let pts: Vec<DVec3> = (0..20000)
            .map(|_| loop {
                let p = rng.unit_vector() * rng.uniform(0.0, 0.2);
                if !a.contains(p) {
                    break p;
                }
            })
            .collect();
        let got = eval_points_gpu(&ctx, &pipeline, a, &pts).unwrap();
        for (p, g) in pts.iter().zip(&got) {
            let exact = a.field(*p);
            let parts: Vec<_> = a.magnets.iter().map(|m| m.field(*p)).collect();
            let sum_b: f64 = parts.iter().map(|f| f.b.length()).sum();
            let sum_j: f64 = parts.iter().map(|f| fro(f.jacobian)).sum();
            let near = a
                .magnets
                .iter()
                .any(|m| (*p - m.position).length() < NEAR_SWITCH_SIZES * m.size());
            let (tb, tj) = if near { (2e-4, 1e-3) } else { (1e-5, 1e-4) };
            assert!((g.b - exact.b).length() <= tb * sum_b, "B at {p:?}");
            assert!(fro(g.jacobian - exact.jacobian) <= tj * sum_j, "J at {p:?}");
        }
    }
}

/// Edges and corners are the documented singular points: NaN, as on the CPU.
#[test]
fn gpu_field_is_nan_exactly_on_edges() {
    let Some(ctx) = gpu("gpu_field_edges") else {
        return;
    };
    let pipeline = FieldPipeline::new(&ctx).unwrap();
    let m = CuboidMagnet::axis_aligned(
        DVec3::new(0.02, 0.02, 0.01),
        DVec3::new(0.0, 0.0, 1.3),
        DVec3::ZERO,
    );
    let a = Actuator { magnets: vec![m] };
    let pts = [
        DVec3::new(0.01, 0.01, 0.0),
        DVec3::new(0.01, -0.01, 0.005),
        DVec3::new(0.0, 0.0, 0.05),
    ];
    let got = eval_points_gpu(&ctx, &pipeline, &a, &pts).unwrap();
    assert!(got[0].b.is_nan() && got[1].b.is_nan());
    assert!(got[2].is_finite());
}

mod grid_rows;

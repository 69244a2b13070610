//! Tests of the bundle adjustment's forward-mode Jacobian against central differences.

use super::*;
use crate::vision::rig::SyntheticRig;

/// The forward-mode Jacobian against central differences of the residuals, at a rig
/// perturbed from the truth.
#[test]
fn jacobian_matches_central_differences() {
    let _ = assert_jacobian_matches(&SyntheticRig::paper(4, 3));
}

/// The same with every distortion term of OpenCV's rational model estimated on every
/// sensor, each non-zero (a term at zero would be perturbed to zero and test nothing).
#[test]
fn jacobian_of_the_rational_model_matches_central_differences() {
    let mut syn = SyntheticRig::paper(4, 3);
    let all = crate::vision::camera::DistortionTerms::ALL;
    for (i, s) in [
        &mut syn.truth.camera,
        &mut syn.truth.mic1,
        &mut syn.truth.mic2,
    ]
    .into_iter()
    .enumerate()
    {
        s.model = all;
        let f = 1.0 + 0.3 * i as f64;
        s.dist = crate::vision::camera::Distortion {
            k1: f * s.dist.k1.max(0.02),
            k2: 0.05 * f,
            p1: 2e-4 * f,
            p2: -1e-4 * f,
            k3: -0.02 * f,
            k4: 0.1 * f,
            k5: -0.03 * f,
            k6: 0.01 * f,
        };
    }
    let j = assert_jacobian_matches(&syn);
    for sensor in 0..3 {
        for t in 0..8 {
            let c = SENSOR_PARAMS * sensor + 4 + t;
            assert!(
                j.column(c).amax() > 0.0,
                "sensor {sensor} term {t}: no effect"
            );
        }
    }
}

/// Checks every column and returns the Jacobian.
fn assert_jacobian_matches(syn: &SyntheticRig) -> DMatrix<f64> {
    let obs = syn.observe(0.3, 3);
    let (blocks, _) = blocks(&syn.truth, &obs, &[0, 1, 2, 3]);
    let mut x = pack(&syn.truth, &syn.views);
    let mut rng = crate::rng::SplitMix64::new(9);
    for (i, v) in x.iter_mut().enumerate() {
        *v *= 1.0 + 1e-3 * (rng.unit() - 0.5) * if i < MIC_POSES { 1.0 } else { 10.0 };
    }
    let mut j = DMatrix::zeros(2 * blocks.len(), x.len());
    for (n, b) in blocks.iter().enumerate() {
        let bj = block_jacobian(&x, b, syn.truth.sensor(b.id));
        for (l, g) in b.globals().iter().enumerate() {
            if *g != usize::MAX {
                j[(2 * n, *g)] = bj[0][l];
                j[(2 * n + 1, *g)] = bj[1][l];
            }
        }
    }
    let r = |x: &[f64]| -> Vec<f64> {
        blocks
            .iter()
            .zip(raw_residuals(x, &syn.truth, &blocks))
            .flat_map(|(b, d)| {
                let e = b.whiten(d);
                [e.x, e.y]
            })
            .collect()
    };
    // The size of each whitened predicted coordinate, against which it is rounded.
    let r0 = r(&x);
    let size: Vec<f64> = blocks
        .iter()
        .enumerate()
        .flat_map(|(n, b)| {
            let o = b.whiten(b.observed);
            [o.x.abs() + r0[2 * n].abs(), o.y.abs() + r0[2 * n + 1].abs()]
        })
        .collect();
    for c in 0..x.len() {
        let h = 1e-6 * x[c].abs().max(1e-3);
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[c] += h;
        xm[c] -= h;
        let (rp, rm) = (r(&xp), r(&xm));
        for row in 0..rp.len() {
            let fd = (rp[row] - rm[row]) / (2.0 * h);
            // Truncation h^2 f''' (relative 1e-5 of the column's scale is far above it) and
            // rounding: a residual is a predicted pixel coordinate (hundreds of px) less the
            // observed one, rounded to a few ulps of the coordinate after the chain of poses
            // and distortion (1e-15 of its size, over h). Both are far below a wrong
            // derivative, which is off by the order of the column's scale.
            let scale = j.column(c).amax().max(1e-9);
            let rounding = 1e-15 * size[row] / h;
            assert!(
                (fd - j[(row, c)]).abs() <= 1e-5 * scale + rounding,
                "column {c} row {row}: {fd} vs {} (rounding bound {rounding:e})",
                j[(row, c)]
            );
        }
    }
    j
}

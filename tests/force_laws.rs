//! The force laws of docs/swarm.md against finite differences of the energy-like
//! scalars they are gradients of (independent of the Jacobian code path).

use crate::common::{richardson_gradient, Rng};
use glam::DVec3;
use magswarm::physics::force::{magnetization, sphere_effective_susceptibility};
use magswarm::physics::{force, Actuator, MagnetizationModel, MU0};

const VOLUME: f64 = 4.0 / 3.0 * std::f64::consts::PI * 250e-6 * 250e-6 * 250e-6;

fn setup(rng: &mut Rng) -> (Actuator, DVec3) {
    let a = Actuator {
        magnets: (0..3).map(|_| rng.magnet(0.01, 0.02)).collect(),
    };
    loop {
        let p = rng.unit_vector() * rng.uniform(0.04, 0.2);
        if !a.contains(p) {
            return (a, p);
        }
    }
}

fn rel(a: DVec3, b: DVec3) -> f64 {
    (a - b).length() / b.length()
}

/// Saturated and aligned: F = Vm Ms grad|B|.
#[test]
fn aligned_force_is_gradient_of_field_magnitude() {
    let mut rng = Rng::fresh("aligned");
    for _ in 0..200 {
        let (a, p) = setup(&mut rng);
        let ms = rng.uniform(1e5, 1.5e6);
        let model = MagnetizationModel::SaturatedAligned { ms };
        let f = force(&model, VOLUME, &a.field(p));
        let g = richardson_gradient(|x| a.b(x).length(), p, 1e-4);
        assert!(
            rel(f, g * VOLUME * ms) < 1e-7,
            "{f:?} vs {:?}",
            g * VOLUME * ms
        );
    }
}

/// Fixed moment: F = grad(m . B).
#[test]
fn fixed_moment_force_is_gradient_of_energy() {
    let mut rng = Rng::fresh("fixed");
    for _ in 0..200 {
        let (a, p) = setup(&mut rng);
        let m = rng.unit_vector() * rng.uniform(1e-6, 1e-3);
        let f = force(
            &MagnetizationModel::FixedMoment { moment: m },
            VOLUME,
            &a.field(p),
        );
        let g = richardson_gradient(|x| m.dot(a.b(x)), p, 1e-4);
        assert!(rel(f, g) < 1e-7);
    }
}

/// Linear soft sphere below saturation: F = Vm chi_eff / (2 mu0) grad|B|^2; above it, the
/// aligned law; continuous at the threshold.
#[test]
fn linear_soft_force_below_and_above_saturation() {
    let mut rng = Rng::fresh("soft");
    for _ in 0..200 {
        let (a, p) = setup(&mut rng);
        let chi = rng.uniform(0.1, 50.0);
        let ce = sphere_effective_susceptibility(chi);
        let field = a.field(p);
        let m_lin = ce * field.b.length() / MU0;
        // Below saturation.
        let soft = MagnetizationModel::LinearSoft {
            chi,
            ms: 2.0 * m_lin,
        };
        let f = force(&soft, VOLUME, &field);
        let g = richardson_gradient(|x| a.b(x).length_squared(), p, 1e-4);
        assert!(rel(f, g * VOLUME * ce / (2.0 * MU0)) < 1e-7);
        // Above saturation it equals the aligned law.
        let ms = 0.5 * m_lin;
        let f_sat = force(&MagnetizationModel::LinearSoft { chi, ms }, VOLUME, &field);
        let f_al = force(&MagnetizationModel::SaturatedAligned { ms }, VOLUME, &field);
        assert!(rel(f_sat, f_al) < 1e-14);
        // Continuous at the threshold.
        let f_lo = force(
            &MagnetizationModel::LinearSoft {
                chi,
                ms: m_lin * (1.0 + 1e-12),
            },
            VOLUME,
            &field,
        );
        let f_hi = force(
            &MagnetizationModel::LinearSoft {
                chi,
                ms: m_lin * (1.0 - 1e-12),
            },
            VOLUME,
            &field,
        );
        assert!(rel(f_lo, f_hi) < 1e-9);
    }
}

#[test]
fn effective_susceptibility_limits() {
    // chi -> 0: chi_eff ~ chi; chi -> infinity: chi_eff -> 3 (demagnetising factor 1/3).
    assert!((sphere_effective_susceptibility(1e-9) - 1e-9).abs() < 1e-17);
    assert!((sphere_effective_susceptibility(1e12) - 3.0).abs() < 1e-10);
}

#[test]
fn aligned_model_has_no_direction_at_zero_field() {
    let m = magnetization(
        &MagnetizationModel::SaturatedAligned { ms: 1e6 },
        VOLUME,
        DVec3::ZERO,
    );
    assert_eq!(m, DVec3::ZERO);
}

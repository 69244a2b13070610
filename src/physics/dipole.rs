//! The point-dipole field, the far-field limit of any magnet: a closed-form test oracle.

use glam::{DMat3, DVec3};

use super::constants::MU0;
use super::sample::FieldSample;

/// B and its Jacobian at offset `r` from a point dipole of moment `m` (A m^2).
///
/// `B = mu0/(4 pi) (3 (m.r) r / |r|^5 - m / |r|^3)` and
/// `dB_i/dx_k = 3 mu0/(4 pi |r|^5) (m_i x_k + m_k x_i + (m.r) d_ik - 5 (m.r) x_i x_k / |r|^2)`.
/// Singular at `r = 0` (all components NaN there).
pub fn dipole_field(m: DVec3, r: DVec3) -> FieldSample {
    let r2 = r.length_squared();
    if r2 == 0.0 {
        return FieldSample::nan();
    }
    let k = MU0 / (4.0 * std::f64::consts::PI);
    let inv_r = 1.0 / r2.sqrt();
    let inv_r3 = inv_r * inv_r * inv_r;
    let inv_r5 = inv_r3 * inv_r * inv_r;
    let mr = m.dot(r);
    let b = k * (3.0 * mr * inv_r5 * r - m * inv_r3);
    let col = |kk: usize| -> DVec3 {
        let xk = r[kk];
        let mut e = DVec3::ZERO;
        e[kk] = 1.0;
        3.0 * k * inv_r5 * (m * xk + r * m[kk] + mr * e - 5.0 * mr * xk / r2 * r)
    };
    FieldSample {
        b,
        jacobian: DMat3::from_cols(col(0), col(1), col(2)),
    }
}

//! Physical constants, SI units.

/// Vacuum permeability mu0 in T m / A (H/m).
///
/// CODATA 2022 value (1.25663706127e-6), the value SciPy and therefore magpylib use, so that
/// fields agree with magpylib to the last digits rather than to the 2019 SI redefinition's
/// small relative shift from 4 pi 1e-7.
pub const MU0: f64 = 1.256_637_061_27e-6;

/// 1 / (4 pi), the prefactor of the surface-charge closed forms.
pub const INV_4PI: f64 = 1.0 / (4.0 * std::f64::consts::PI);

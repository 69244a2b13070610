//! Magnetic force on a microrobot (eq. 18 of the paper, F = Vm (M . grad) B), for the three
//! magnetisation models of docs/swarm.md. Pure functions of B, its Jacobian and the
//! robot's parameters; the robot is small against the field's length scale (point model).

use glam::DVec3;

use super::constants::MU0;
use super::sample::FieldSample;

/// How a robot's magnetisation responds to the applied field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MagnetizationModel {
    /// Saturated and free to align with B: M = Ms B / |B| (the paper's case).
    /// `ms` is the saturation magnetisation, A/m.
    SaturatedAligned {
        /// Saturation magnetisation Ms, A/m.
        ms: f64,
    },
    /// A permanent moment that does not turn: F = grad(m . B) = J^T m.
    FixedMoment {
        /// Moment m, A m^2, in the same frame as the field.
        moment: DVec3,
    },
    /// A linear soft-magnetic sphere, M = chi_eff H with chi_eff = 3 chi / (chi + 3)
    /// (the demagnetising factor 1/3 of a sphere), clipped at `ms`.
    LinearSoft {
        /// Intrinsic volume susceptibility chi (dimensionless, > 0).
        chi: f64,
        /// Saturation magnetisation Ms, A/m.
        ms: f64,
    },
}

/// A robot as the force laws see it: its volume and how it magnetises (the robot whose force
/// a field map's `F` channels hold).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotModel {
    /// Volume, m^3.
    pub volume: f64,
    /// Magnetisation model.
    pub model: MagnetizationModel,
}

/// The effective susceptibility of a sphere, `3 chi / (chi + 3)`.
pub fn sphere_effective_susceptibility(chi: f64) -> f64 {
    3.0 * chi / (chi + 3.0)
}

/// The robot's magnetisation M (A/m) in an applied field B (free space, so H = B / mu0).
///
/// For the aligned model at B = 0 the direction is undefined and zero is returned.
pub fn magnetization(model: &MagnetizationModel, volume: f64, b: DVec3) -> DVec3 {
    match *model {
        MagnetizationModel::SaturatedAligned { ms } => {
            let n = b.length();
            if n > 0.0 {
                b * (ms / n)
            } else {
                DVec3::ZERO
            }
        }
        MagnetizationModel::FixedMoment { moment } => moment / volume,
        MagnetizationModel::LinearSoft { chi, ms } => {
            let m = b * (sphere_effective_susceptibility(chi) / MU0);
            let n = m.length();
            if n > ms {
                m * (ms / n)
            } else {
                m
            }
        }
    }
}

/// The force (N) on a robot of volume `volume` (m^3) at a point where the field is `field`.
///
/// - aligned: `F = Vm Ms grad|B| = Vm Ms J^T B / |B|` (zero at B = 0, where |B| has a cusp);
/// - fixed moment: `F = J^T m`;
/// - linear soft: `F = Vm chi_eff / mu0 J^T B` below saturation, the aligned law above it
///   (the two agree at the threshold |chi_eff B / mu0| = Ms, so the force is continuous).
///
/// All three are `F = Vm J^T M` with the model's M, which is how they are computed.
pub fn force(model: &MagnetizationModel, volume: f64, field: &FieldSample) -> DVec3 {
    let m = magnetization(model, volume, field.b);
    field.jacobian.transpose() * m * volume
}

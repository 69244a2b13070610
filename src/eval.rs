//! Field evaluation at arbitrary points on the CPU reference path (f64, all cores).

use glam::DVec3;
use rayon::prelude::*;

use crate::physics::{Actuator, FieldSample};

/// B and the Jacobian at every point, in parallel over points (rayon's global pool).
/// The result is independent of the thread count: each point is computed alone.
pub fn eval_points_cpu(actuator: &Actuator, points: &[DVec3]) -> Vec<FieldSample> {
    points.par_iter().map(|&p| actuator.field(p)).collect()
}

/// The same on the calling thread only (for benchmarks and single-thread comparisons).
pub fn eval_points_cpu_serial(actuator: &Actuator, points: &[DVec3]) -> Vec<FieldSample> {
    points.iter().map(|&p| actuator.field(p)).collect()
}

/// Counts of noteworthy points in an evaluation, reported to the user.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct EvalReport {
    /// Points exactly on an edge or corner of a magnet (returned as NaN).
    pub singular: usize,
    /// Other points whose result is not finite (an overflow or a non-finite input).
    pub non_finite: usize,
    /// Points inside a magnet (where B = mu0 H + J).
    pub inside: usize,
}

/// Counts singular and inside points.
pub fn report(actuator: &Actuator, points: &[DVec3], samples: &[FieldSample]) -> EvalReport {
    let mut r = EvalReport::default();
    for (p, s) in points.iter().zip(samples) {
        if !s.is_finite() {
            if actuator.on_edge(*p) {
                r.singular += 1;
            } else {
                r.non_finite += 1;
            }
        } else if actuator.contains(*p) {
            r.inside += 1;
        }
    }
    r
}

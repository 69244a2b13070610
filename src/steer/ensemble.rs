//! Uncertainty ensembles (`[steering.uncertainty]`, docs/steering.md "Ensembles"): each
//! world's truth drawn about the scene's values (the robot, the fluid, the actuator's mounting,
//! the camera-microscope calibration), and what an ensemble of such worlds says: the spread of
//! each world's path error and the probability of success.

use glam::{DAffine3, DMat3, DQuat, DVec3};

use super::frames::FrameChain;
use super::spec::Uncertainty;
use super::stats::ErrorStats;
use super::world::WorldRecord;
use crate::physics::MagnetizationModel;
use crate::swarm::model::{Medium, Population, Simulation};
use crate::swarm::noise::normal_pair;
use crate::swarm::step::PopConstants;

/// The noise stream of the truth's draws (apart from the sensors', the arm's and the starts').
const STREAM_TRUTH: u64 = 4;

/// The smallest factor a relative draw may scale a value by: a viscosity, Ms or radius drawn
/// at or below zero would mean no physics, so the draw is cut there (at a standard deviation
/// of 0.3 that is one world in 10^4).
pub const MIN_FACTOR: f64 = 0.1;

/// The scene's steered robot, its fluid and the simulation: what a world's robot constants
/// are drawn about.
#[derive(Debug, Clone)]
pub struct RobotPrior {
    /// The first `[[robots]]` population.
    pub pop: Population,
    /// The fluid.
    pub medium: Medium,
    /// The simulation settings (dt, dynamics, gravity, Brownian motion).
    pub sim: Simulation,
}

/// One world's draws of the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthDraw {
    /// The world's true frames.
    pub truth: FrameChain,
    /// The world's true robot.
    pub pc: PopConstants,
}

/// `n` independent standard normals of world `world` (run seed `seed`).
fn normals(seed: u64, world: u32, n: usize) -> Vec<f64> {
    (0..n.div_ceil(2) as u32)
        .flat_map(|k| normal_pair(seed ^ (STREAM_TRUTH << 40), world, k, 0))
        .take(n)
        .collect()
}

/// A rigid transform moved by a translation and a rotation (about its own origin, in the
/// parent frame) drawn from `n` with standard deviations `st` (m) and `sr` (rad).
fn jitter(t: &DAffine3, n: &[f64], st: f64, sr: f64) -> DAffine3 {
    let rv = DVec3::new(n[3], n[4], n[5]) * sr;
    let r = if rv.length() > 0.0 {
        DMat3::from_quat(DQuat::from_scaled_axis(rv))
    } else {
        DMat3::IDENTITY
    };
    DAffine3 {
        matrix3: r * t.matrix3,
        translation: t.translation + DVec3::new(n[0], n[1], n[2]) * st,
    }
}

impl RobotPrior {
    /// World `world`'s truth under `u` about `truth` and this robot (run seed `seed`).
    pub fn draw(&self, u: &Uncertainty, truth: &FrameChain, seed: u64, world: u32) -> TruthDraw {
        let n = normals(seed, world, 15);
        let factor = |sd: f64, x: f64| (1.0 + sd * x).max(MIN_FACTOR);
        let mut pop = self.pop.clone();
        let mut medium = self.medium;
        medium.viscosity *= factor(u.viscosity, n[0]);
        if let MagnetizationModel::SaturatedAligned { ms } = pop.model {
            pop.model = MagnetizationModel::SaturatedAligned {
                ms: ms * factor(u.ms, n[1]),
            };
        }
        pop.radius *= factor(u.radius, n[2]);
        let mut t = *truth;
        t.eff_t_act = jitter(
            &t.eff_t_act,
            &n[3..9],
            u.mounting_translation,
            u.mounting_rotation,
        );
        t.cam_t_mic = jitter(
            &t.cam_t_mic,
            &n[9..15],
            u.calibration_translation,
            u.calibration_rotation,
        );
        TruthDraw {
            truth: t,
            pc: PopConstants::new(&pop, &medium, &self.sim),
        }
    }
}

/// The median and the 5th and 95th percentiles of a set of per-world values, m.
fn spread(values: &mut [f64]) -> serde_json::Value {
    values.sort_by(f64::total_cmp);
    let q = |p: f64| crate::swarm::run::quantile(values, p).unwrap_or(f64::NAN) * 1e6;
    serde_json::json!({ "median_um": q(0.5), "p5_um": q(0.05), "p95_um": q(0.95) })
}

/// Whether a world finished its path (every goal reached, not stopped at `max_time`) with its
/// path error's 95th percentile within `tolerance`.
pub fn succeeded(r: &WorldRecord, tolerance: f64) -> bool {
    !r.stopped_at_max_time && r.goals.iter().all(|g| g.reached) && r.path_error.p95 <= tolerance
}

/// What an ensemble says (summary.json's `ensemble`): over the worlds, the spread of each
/// world's path error mean, 95th percentile and maximum, and the share of worlds that
/// succeeded ([`succeeded`]).
pub fn ensemble_summary(records: &[WorldRecord], u: &Uncertainty) -> serde_json::Value {
    let take = |f: fn(&ErrorStats) -> f64| -> Vec<f64> {
        records.iter().map(|r| f(&r.path_error)).collect()
    };
    let ok = records
        .iter()
        .filter(|r| succeeded(r, u.success_tolerance))
        .count();
    serde_json::json!({
        "worlds": records.len(),
        "path_error_mean": spread(&mut take(|s| s.mean)),
        "path_error_p95": spread(&mut take(|s| s.p95)),
        "path_error_max": spread(&mut take(|s| s.max)),
        "success_tolerance_um": u.success_tolerance * 1e6,
        "succeeded": ok,
        "success_probability": ok as f64 / records.len().max(1) as f64,
    })
}

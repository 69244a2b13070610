//! Design spaces: a TOML file beside a base scene that names the parameters of a family of
//! actuators, the scene keys each one sets, the constraints a design must meet, the metrics
//! to measure and the objective that ranks designs (docs/sweeps.md has the format).
//!
//! ```toml
//! [[parameter]]
//! name = "s1_x"                        # a column of the results table
//! range = [0.012, 0.030]               # or values = [0.015, 0.018, 0.021]
//! bind = [
//!   { key = "actuator.magnet[0].position[0]" },
//!   { key = "actuator.magnet[1].position[0]", scale = -1 },   # the mirror-image magnet
//! ]
//!
//! [constraints]
//! no_overlap = true                    # default
//! clearance = 0.005                    # m between every magnet and the workspace rectangle
//! envelope = { min = [-0.08, -0.02, -0.03], max = [0.08, 0.02, 0.03] }
//!
//! [metrics]
//! force_offsets = [[0.005, 0.0]]       # plane (u, v) offsets from the convergence point, m
//! basin = { resolution = "16x11", duration = 10.0, tolerance = 1e-4 }
//!
//! [objective]
//! sense = "maximize"
//! terms = [{ metric = "basin_fraction", weight = 1.0 },     # weight * value
//!          { metric = "cp_z_m", target = 0.0593, weight = -100.0 },   # weight * |v - target|
//!          { metric = "origin_hess_vv_t_per_m2", at_most = -0.05, weight = -10.0 }]  # max(0, v - limit)
//! ```

use glam::DVec3;
use toml::Table;

use super::keypath;
use super::SweepError;
use crate::io::toml_input::reader::{Node, TableNode};
use crate::scene::SceneError;

/// The values a parameter takes.
#[derive(Debug, Clone, PartialEq)]
pub enum Domain {
    /// A closed interval `[min, max]`, min < max.
    Range {
        /// Lower end.
        min: f64,
        /// Upper end.
        max: f64,
    },
    /// An explicit, non-empty list.
    Values(Vec<f64>),
}

/// One scene key a parameter sets: `key = scale * value + offset`.
#[derive(Debug, Clone, PartialEq)]
pub struct Binding {
    /// The scene key path (`actuator.magnet[1].position[0]`).
    pub key: String,
    /// Factor (-1 ties a mirror-image pair).
    pub scale: f64,
    /// Offset added after scaling.
    pub offset: f64,
}

/// A named design parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    /// Its column name.
    pub name: String,
    /// The values it takes.
    pub domain: Domain,
    /// Levels on a grid sweep (a range's default comes from `--samples`).
    pub steps: Option<usize>,
    /// The scene keys it sets.
    pub bindings: Vec<Binding>,
}

/// What a design must satisfy to be evaluated.
#[derive(Debug, Clone, PartialEq)]
pub struct Constraints {
    /// No two magnets may overlap (default true).
    pub no_overlap: bool,
    /// Every magnet's corners inside this box (actuator frame, m).
    pub envelope: Option<(DVec3, DVec3)>,
    /// The least distance between any magnet and the workspace's rectangle, m.
    pub clearance: Option<f64>,
}

/// The basin metric's grid and run.
#[derive(Debug, Clone, PartialEq)]
pub struct BasinSpec {
    /// Cells along u and v over the workspace's bounding rectangle.
    pub cells: (usize, usize),
    /// Simulated time, s (default: the scene's `simulation.duration`).
    pub duration: Option<f64>,
    /// Convergence radius, m (default: the scene's `simulation.tolerance`).
    pub tolerance: Option<f64>,
    /// Which `[[robots]]` entry gives the robot.
    pub population: usize,
}

/// The metrics measured beyond the convergence point and the magnet volume.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MetricsSpec {
    /// Plane offsets (u, v) from the convergence point at which the force on the scene's
    /// first robot is reported, m.
    pub force_offsets: Vec<[f64; 2]>,
    /// The basin, when asked for.
    pub basin: Option<BasinSpec>,
}

/// Whether the objective is to be maximised or minimised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sense {
    /// Larger is better.
    Maximize,
    /// Smaller is better.
    Minimize,
}

/// What a term measures of its column's value v.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TermKind {
    /// v itself.
    Value,
    /// |v - target| (`target = ...`).
    Target(f64),
    /// max(0, v - limit) (`at_most = ...`): a one-sided penalty.
    AtMost(f64),
    /// max(0, limit - v) (`at_least = ...`).
    AtLeast(f64),
}

/// One term of the objective: `weight` times what [`TermKind`] measures of a column.
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    /// A column of the results table (a metric or a parameter).
    pub metric: String,
    /// Its weight.
    pub weight: f64,
    /// What is measured.
    pub kind: TermKind,
}

/// The objective: the sum of its terms, to be maximised or minimised.
#[derive(Debug, Clone, PartialEq)]
pub struct Objective {
    /// Direction.
    pub sense: Sense,
    /// Terms (none: no objective column).
    pub terms: Vec<Term>,
}

/// A parsed design space.
#[derive(Debug, Clone)]
pub struct DesignSpace {
    /// Where it came from.
    pub origin: String,
    /// Its text, kept with the results so that a sweep folder says what made it.
    pub text: String,
    /// Optional name.
    pub name: Option<String>,
    /// The parameters, in column order.
    pub parameters: Vec<Parameter>,
    /// Constraints.
    pub constraints: Constraints,
    /// Metrics beyond the defaults.
    pub metrics: MetricsSpec,
    /// The objective.
    pub objective: Objective,
}

fn design_err(origin: &str, source: SceneError) -> SweepError {
    SweepError::Design {
        origin: origin.to_string(),
        error: source,
    }
}

impl DesignSpace {
    /// Reads and parses a design file.
    pub fn from_path(path: &std::path::Path) -> Result<Self, SweepError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| SweepError::Read {
            path: origin.clone(),
            message: e.to_string(),
        })?;
        Self::from_toml_str(&text, &origin)
    }

    /// Parses design-file text; errors name the design file's key.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, SweepError> {
        let doc = crate::scene::parse_toml(text, origin).map_err(|e| design_err(origin, e))?;
        Self::parse(&doc, text, origin).map_err(|e| design_err(origin, e))
    }

    /// Checks every binding against the base scene document: the key must exist there and
    /// hold a number. Also checks that the scene has what the metrics need.
    pub fn check_against(
        &self,
        base: &Table,
        scene: &crate::scene::Scene,
    ) -> Result<(), SweepError> {
        for (i, p) in self.parameters.iter().enumerate() {
            for (b, bind) in p.bindings.iter().enumerate() {
                keypath::number_at(base, &bind.key).map_err(|message| SweepError::Binding {
                    origin: self.origin.clone(),
                    key: format!("parameter[{i}].bind[{b}].key"),
                    message: format!("\"{}\": {message}", bind.key),
                })?;
            }
        }
        let need = |message: &str| SweepError::Scene {
            origin: scene.origin.clone(),
            message: message.to_string(),
        };
        let Some(spec) = &scene.swarm else {
            return Err(need(
                "has no `[workspace]`; a sweep measures every design in the scene's workspace plane",
            ));
        };
        if !self.metrics.force_offsets.is_empty() && spec.populations.is_empty() {
            return Err(need(
                "has no `[[robots]]`; `metrics.force_offsets` reports the force on the scene's first robot",
            ));
        }
        if let Some(b) = &self.metrics.basin {
            if b.population >= spec.populations.len() {
                return Err(SweepError::Design {
                    origin: self.origin.clone(),
                    error: SceneError::invalid(
                        "metrics.basin.population",
                        format!(
                            "is {}; the scene has {} `[[robots]]` entries",
                            b.population,
                            spec.populations.len()
                        ),
                    ),
                });
            }
        }
        Ok(())
    }
}

mod parse;
#[cfg(test)]
mod tests;

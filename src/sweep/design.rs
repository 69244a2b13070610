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

fn parse_cells(node: &Node) -> Result<(usize, usize), SceneError> {
    let s = node.string()?;
    let bad = || {
        SceneError::invalid(
            node.path(),
            format!("is \"{s}\"; expected \"WxH\" cells, each 2 to 1024"),
        )
    };
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: usize = w.trim().parse().map_err(|_| bad())?;
    let h: usize = h.trim().parse().map_err(|_| bad())?;
    if !(2..=1024).contains(&w) || !(2..=1024).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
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

    #[expect(clippy::too_many_lines, reason = "still to split")]
    fn parse(doc: &Table, text: &str, origin: &str) -> Result<Self, SceneError> {
        let root = TableNode::root(doc);
        root.deny_unknown(&[
            "name",
            "description",
            "parameter",
            "constraints",
            "metrics",
            "objective",
        ])?;
        let name = root
            .get("name")
            .map(|n| n.string().map(str::to_string))
            .transpose()?;
        if let Some(d) = root.get("description") {
            d.string()?;
        }
        let params_node = root.require("parameter", "`[[parameter]]` entries")?;
        let mut parameters = Vec::new();
        for t in params_node.tables()? {
            parameters.push(parse_parameter(&t)?);
        }
        if parameters.is_empty() {
            return Err(SceneError::invalid(
                "parameter",
                "is empty; a design space needs at least one `[[parameter]]`",
            ));
        }
        for (i, p) in parameters.iter().enumerate() {
            if parameters[..i].iter().any(|q| q.name == p.name) {
                return Err(SceneError::invalid(
                    format!("parameter[{i}].name"),
                    format!(
                        "\"{}\" names two parameters; names are columns and must differ",
                        p.name
                    ),
                ));
            }
            if super::metrics::is_reserved_column(&p.name) {
                return Err(SceneError::invalid(
                    format!("parameter[{i}].name"),
                    format!(
                        "\"{}\" is the name of a metric column; choose another",
                        p.name
                    ),
                ));
            }
            for (b, bind) in p.bindings.iter().enumerate() {
                for (j, q) in parameters[..=i].iter().enumerate() {
                    let upto = if j == i { b } else { q.bindings.len() };
                    if q.bindings[..upto].iter().any(|o| o.key == bind.key) {
                        return Err(SceneError::invalid(
                            format!("parameter[{i}].bind[{b}].key"),
                            format!(
                                "\"{}\" is bound twice (also by parameter \"{}\"); a scene key takes one value",
                                bind.key, q.name
                            ),
                        ));
                    }
                }
            }
        }
        let constraints = match root.subtable("constraints")? {
            Some(t) => parse_constraints(&t)?,
            None => Constraints {
                no_overlap: true,
                envelope: None,
                clearance: None,
            },
        };
        let metrics = match root.subtable("metrics")? {
            Some(t) => parse_metrics(&t)?,
            None => MetricsSpec::default(),
        };
        let objective = match root.subtable("objective")? {
            Some(t) => parse_objective(&t)?,
            None => Objective {
                sense: Sense::Maximize,
                terms: Vec::new(),
            },
        };
        let space = Self {
            origin: origin.to_string(),
            text: text.to_string(),
            name,
            parameters,
            constraints,
            metrics,
            objective,
        };
        let columns = super::metrics::value_columns(&space);
        for (k, t) in space.objective.terms.iter().enumerate() {
            if !columns.contains(&t.metric) {
                return Err(SceneError::invalid(
                    format!("objective.terms[{k}].metric"),
                    format!(
                        "\"{}\" is not a column of this sweep; expected one of: {}",
                        t.metric,
                        columns.join(", ")
                    ),
                ));
            }
        }
        Ok(space)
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

fn parse_parameter(t: &TableNode) -> Result<Parameter, SceneError> {
    t.deny_unknown(&["name", "range", "values", "steps", "bind"])?;
    let name = t.require("name", "a column name")?.string()?.to_string();
    let name_ok = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if !name_ok {
        return Err(SceneError::invalid(
            format!("{}.name", t.path()),
            format!("is \"{name}\"; expected letters, digits, `_` or `-` (it is a CSV column)"),
        ));
    }
    let domain = match (t.get("range"), t.get("values")) {
        (Some(r), None) => {
            let [min, max] = r.range()?;
            Domain::Range { min, max }
        }
        (None, Some(v)) => {
            let values = v.finite_list()?;
            if values.is_empty() {
                return Err(SceneError::invalid(
                    v.path(),
                    "is empty; a parameter needs at least one value",
                ));
            }
            Domain::Values(values)
        }
        (Some(_), Some(_)) => {
            return Err(SceneError::invalid(
                format!("{}.values", t.path()),
                "a parameter has `range` or `values`, not both",
            ))
        }
        (None, None) => {
            return Err(SceneError::invalid(
                format!("{}.range", t.path()),
                "missing; expected `range = [min, max]` or `values = [...]`",
            ))
        }
    };
    let steps = match t.get("steps") {
        Some(s) => {
            let n = s.count()?;
            if !(1..=100_000).contains(&n) {
                return Err(SceneError::invalid(
                    s.path(),
                    format!("is {n}; expected 1 to 100000 grid levels"),
                ));
            }
            if matches!(domain, Domain::Values(_)) {
                return Err(SceneError::invalid(
                    s.path(),
                    "a parameter with `values` takes each of them; `steps` is for ranges",
                ));
            }
            Some(n as usize)
        }
        None => None,
    };
    let bind_node = t.require("bind", "an array of `{ key = \"scene.key.path\" }`")?;
    let mut bindings = Vec::new();
    for b in bind_node.tables()? {
        b.deny_unknown(&["key", "scale", "offset"])?;
        let key = b.require("key", "a scene key path")?.string()?.to_string();
        let scale = b
            .get("scale")
            .map(|n| n.finite_f64())
            .transpose()?
            .unwrap_or(1.0);
        let offset = b
            .get("offset")
            .map(|n| n.finite_f64())
            .transpose()?
            .unwrap_or(0.0);
        if scale == 0.0 {
            return Err(SceneError::invalid(
                format!("{}.scale", b.path()),
                "is 0; the key would not depend on the parameter",
            ));
        }
        bindings.push(Binding { key, scale, offset });
    }
    if bindings.is_empty() {
        return Err(SceneError::invalid(
            bind_node.path(),
            "is empty; a parameter sets at least one scene key",
        ));
    }
    Ok(Parameter {
        name,
        domain,
        steps,
        bindings,
    })
}

fn parse_constraints(t: &TableNode) -> Result<Constraints, SceneError> {
    t.deny_unknown(&["no_overlap", "envelope", "clearance"])?;
    let no_overlap = t
        .get("no_overlap")
        .map(|n| n.boolean())
        .transpose()?
        .unwrap_or(true);
    let clearance = t
        .get("clearance")
        .map(|n| n.non_negative_f64("a clearance"))
        .transpose()?;
    let envelope = match t.subtable("envelope")? {
        Some(e) => {
            e.deny_unknown(&["min", "max"])?;
            let min = e.require("min", "[x, y, z], m")?.vec3()?;
            let max = e.require("max", "[x, y, z], m")?.vec3()?;
            if !(min.x < max.x && min.y < max.y && min.z < max.z) {
                return Err(SceneError::invalid(
                    format!("{}.max", e.path()),
                    format!(
                        "is {:?} against min {:?}; every component of max must exceed min's (no magnet fits otherwise)",
                        max.to_array(),
                        min.to_array()
                    ),
                ));
            }
            Some((min, max))
        }
        None => None,
    };
    Ok(Constraints {
        no_overlap,
        envelope,
        clearance,
    })
}

fn parse_metrics(t: &TableNode) -> Result<MetricsSpec, SceneError> {
    t.deny_unknown(&["force_offsets", "basin"])?;
    let force_offsets = match t.get("force_offsets") {
        Some(n) => n.vec2_list()?,
        None => Vec::new(),
    };
    if force_offsets.len() > 64 {
        return Err(SceneError::invalid(
            "metrics.force_offsets",
            format!("has {} offsets; at most 64", force_offsets.len()),
        ));
    }
    let basin = match t.subtable("basin")? {
        Some(b) => {
            b.deny_unknown(&["resolution", "duration", "tolerance", "population"])?;
            let cells = match b.get("resolution") {
                Some(r) => parse_cells(&r)?,
                None => (16, 11),
            };
            let duration = b
                .get("duration")
                .map(|n| n.positive_f64("a duration"))
                .transpose()?;
            let tolerance = b
                .get("tolerance")
                .map(|n| n.positive_f64("a tolerance"))
                .transpose()?;
            let population = b
                .get("population")
                .map(|n| n.count())
                .transpose()?
                .unwrap_or(0) as usize;
            Some(BasinSpec {
                cells,
                duration,
                tolerance,
                population,
            })
        }
        None => None,
    };
    Ok(MetricsSpec {
        force_offsets,
        basin,
    })
}

fn parse_objective(t: &TableNode) -> Result<Objective, SceneError> {
    t.deny_unknown(&["sense", "terms"])?;
    let sense = match t.get("sense") {
        None => Sense::Maximize,
        Some(s) => match s.string()? {
            "maximize" | "max" => Sense::Maximize,
            "minimize" | "min" => Sense::Minimize,
            other => {
                return Err(SceneError::invalid(
                    s.path(),
                    format!("is \"{other}\"; expected \"maximize\" or \"minimize\""),
                ))
            }
        },
    };
    let mut terms = Vec::new();
    if let Some(n) = t.get("terms") {
        for term in n.tables()? {
            term.deny_unknown(&["metric", "weight", "target", "at_most", "at_least"])?;
            let metric = term
                .require("metric", "a column name")?
                .string()?
                .to_string();
            let weight = term
                .get("weight")
                .map(|n| n.finite_f64())
                .transpose()?
                .unwrap_or(1.0);
            let mut kinds = Vec::new();
            for (key, make) in [
                ("target", TermKind::Target as fn(f64) -> TermKind),
                ("at_most", TermKind::AtMost),
                ("at_least", TermKind::AtLeast),
            ] {
                if let Some(n) = term.get(key) {
                    kinds.push((n.path().to_string(), make(n.finite_f64()?)));
                }
            }
            if kinds.len() > 1 {
                return Err(SceneError::invalid(
                    &kinds[1].0,
                    "a term has at most one of `target`, `at_most`, `at_least`",
                ));
            }
            let kind = kinds.pop().map_or(TermKind::Value, |k| k.1);
            terms.push(Term {
                metric,
                weight,
                kind,
            });
        }
    }
    Ok(Objective { sense, terms })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Scene, PAPER_SCENE_TOML};

    #[test]
    fn the_shipped_design_files_parse_and_bind_the_paper_scene() {
        // Their ranges are around the paper's actuator (the scene their comments name).
        let base: Table = PAPER_SCENE_TOML.parse().unwrap();
        let scene = Scene::paper_scene();
        for (name, text) in [
            (
                "paper_symmetric",
                include_str!("../../scenes/designs/paper_symmetric.toml"),
            ),
            (
                "actuator_search",
                include_str!("../../scenes/designs/actuator_search.toml"),
            ),
            (
                "paper_neighbourhood",
                include_str!("../../scenes/designs/paper_neighbourhood.toml"),
            ),
        ] {
            let s = DesignSpace::from_toml_str(text, name).unwrap();
            s.check_against(&base, &scene).unwrap();
            assert!(s.parameters.len() >= 5, "{name}");
            // Mirror pairs are tied with scale = -1.
            assert!(s.parameters.iter().all(|p| p.bindings.len() == 2));
            assert!(s.metrics.basin.is_some() && !s.objective.terms.is_empty());
        }
    }

    #[test]
    fn term_kinds_and_their_conflicts() {
        let base = r#"
[[parameter]]
name = "a"
range = [0.0, 1.0]
bind = [{ key = "x" }]
[objective]
"#;
        let s = DesignSpace::from_toml_str(
            &format!("{base}terms = [{{ metric = \"a\", at_most = 0.5, weight = -2.0 }}]"),
            "t",
        )
        .unwrap();
        assert_eq!(s.objective.terms[0].kind, TermKind::AtMost(0.5));
        let e = DesignSpace::from_toml_str(
            &format!("{base}terms = [{{ metric = \"a\", at_most = 0.5, target = 1.0 }}]"),
            "t",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("objective.terms[0]") && e.contains("at most one"),
            "{e}"
        );
    }
}

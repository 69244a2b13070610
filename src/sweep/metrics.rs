//! One design's row of the results table: the scene it makes, whether it meets the
//! constraints, and its metrics, all from the existing engines (docs/sweeps.md):
//!
//! - the convergence point of the workspace (the local maximum of |B| within the workspace
//!   plane and boundary nearest its origin, f64, as `basin` and `swarm` find it; the paper's
//!   section 2, Fig. 3): position, |B|, the in-plane Hessian's eigenvalues and the curvature
//!   across the plane;
//! - the force on the scene's first robot at given plane offsets from that point (eq. 18);
//! - the magnets' volume and their least clearance to the workspace rectangle;
//! - the basin (Fig. 4, 15): one robot per cell of a grid over the workspace, run for T on
//!   the sweep's swarm engine: the fraction that converges, its median and 95th-percentile
//!   time, and the radius of the disc around the point that converges whole.

use rayon::prelude::*;
use toml::Table;

use super::design::{DesignSpace, Sense, TermKind};
use super::geometry;
use super::keypath;
use super::SweepError;
use crate::engine::{run_basins, BasinJob, SwarmEngines};
use crate::scene::Scene;
use crate::swarm::basin::BasinCells;
use crate::swarm::run::workspace_convergence_point;

/// Columns before the parameters.
pub const LEAD_COLUMNS: [&str; 2] = ["design", "status"];
/// Columns after the metrics.
pub const TAIL_COLUMNS: [&str; 2] = ["objective", "detail"];

const CP_COLUMNS: [&str; 9] = [
    "cp_x_m",
    "cp_y_m",
    "cp_z_m",
    "cp_u_m",
    "cp_v_m",
    "cp_b_t",
    "cp_hessian_eig1_t_per_m2",
    "cp_hessian_eig2_t_per_m2",
    "cp_curvature_across_t_per_m2",
];
/// |B| and the in-plane gradient of |B| at the workspace origin: defined for every design, so
/// an optimiser can steer towards designs whose convergence point lies at the origin (the
/// gradient vanishes there) even from designs that have none yet.
/// With the in-plane Hessian of |B| there, which says whether a point of zero gradient is a
/// maximum (both curvatures negative) or a saddle.
const ORIGIN_COLUMNS: [&str; 6] = [
    "origin_b_t",
    "origin_grad_u_t_per_m",
    "origin_grad_v_t_per_m",
    "origin_hess_uu_t_per_m2",
    "origin_hess_vv_t_per_m2",
    "origin_hess_uv_t_per_m2",
];
const SHAPE_COLUMNS: [&str; 2] = ["magnet_volume_m3", "min_clearance_m"];
const BASIN_COLUMNS: [&str; 6] = [
    "basin_fraction",
    "basin_cells",
    "basin_converged",
    "basin_t_median_s",
    "basin_t95_s",
    "basin_disc_m",
];

/// Whether `name` is (or could be) a metric or fixed column, and so not a parameter name.
pub fn is_reserved_column(name: &str) -> bool {
    LEAD_COLUMNS.contains(&name)
        || TAIL_COLUMNS.contains(&name)
        || CP_COLUMNS.contains(&name)
        || SHAPE_COLUMNS.contains(&name)
        || ORIGIN_COLUMNS.contains(&name)
        || BASIN_COLUMNS.contains(&name)
        || name.starts_with("force")
}

/// The metric columns of `space`, in table order.
pub fn metric_columns(space: &DesignSpace) -> Vec<String> {
    let mut c: Vec<String> = CP_COLUMNS.iter().map(|s| s.to_string()).collect();
    for k in 0..space.metrics.force_offsets.len() {
        c.push(format!("force{k}_u_n"));
        c.push(format!("force{k}_v_n"));
    }
    c.extend(ORIGIN_COLUMNS.iter().map(|s| s.to_string()));
    c.extend(SHAPE_COLUMNS.iter().map(|s| s.to_string()));
    if space.metrics.basin.is_some() {
        c.extend(BASIN_COLUMNS.iter().map(|s| s.to_string()));
    }
    c
}

/// The numeric columns an objective may name: parameters, then metrics.
pub fn value_columns(space: &DesignSpace) -> Vec<String> {
    let mut c: Vec<String> = space.parameters.iter().map(|p| p.name.clone()).collect();
    c.extend(metric_columns(space));
    c
}

/// Every column of the results table.
pub fn all_columns(space: &DesignSpace) -> Vec<String> {
    let mut c: Vec<String> = LEAD_COLUMNS.iter().map(|s| s.to_string()).collect();
    c.extend(value_columns(space));
    c.extend(TAIL_COLUMNS.iter().map(|s| s.to_string()));
    c
}

/// What became of a design.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Every metric measured.
    Ok,
    /// The workspace holds no local maximum of |B|: no point, no force, no basin.
    NoConvergencePoint,
    /// The designed scene fails validation (a negative size, a bad orientation...).
    InvalidScene,
    /// Two magnets overlap.
    Overlap,
    /// A magnet leaves the envelope.
    Envelope,
    /// A magnet is closer to the workspace than the clearance.
    Clearance,
}

impl Status {
    /// The word in the table.
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::NoConvergencePoint => "no_convergence_point",
            Status::InvalidScene => "invalid_scene",
            Status::Overlap => "overlap",
            Status::Envelope => "envelope",
            Status::Clearance => "clearance",
        }
    }
}

/// One design's row: `values` aligned with [`value_columns`] (None = not measured).
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The design's index in the sweep.
    pub design: usize,
    /// What became of it.
    pub status: Status,
    /// Parameters then metrics.
    pub values: Vec<Option<f64>>,
    /// The objective (None for designs that fail a constraint or lack a metric it names).
    pub objective: Option<f64>,
    /// Why a design failed, in words (empty when ok).
    pub detail: String,
}

/// The designed scene document: the base with every binding of `values` applied.
pub fn designed_doc(space: &DesignSpace, base: &Table, values: &[f64]) -> Result<Table, String> {
    let mut doc = base.clone();
    for (p, v) in space.parameters.iter().zip(values) {
        for b in &p.bindings {
            keypath::set_number(&mut doc, &b.key, b.scale * v + b.offset)?;
        }
    }
    Ok(doc)
}

/// The designed scene's TOML text of `values`.
fn designed_text(space: &DesignSpace, base: &Table, values: &[f64]) -> Result<String, String> {
    let doc = designed_doc(space, base, values)?;
    toml::to_string(&doc).map_err(|e| e.to_string())
}

/// A design's row before its basin.
struct Pending {
    row: Row,
    basin: Option<PendingBasin>,
}

/// A basin still to run: the designed scene, its swarm spec with the basin's duration and
/// tolerance, the cells and the population index of the robot.
pub struct PendingBasin {
    /// The designed scene.
    pub scene: Scene,
    /// Its swarm spec, with the basin's duration and tolerance.
    pub spec: crate::swarm::model::SwarmSpec,
    /// The cells.
    pub cells: BasinCells,
    /// The robot's population in `spec`.
    pub population: usize,
}

impl PendingBasin {
    /// The basin as a job of [`run_basins`].
    pub fn job(&self) -> BasinJob<'_> {
        BasinJob {
            actuator: &self.scene.actuator,
            spec: &self.spec,
            proto: &self.spec.populations[self.population],
            cells: &self.cells,
        }
    }
}

/// The basin columns of a row from its outcome: the fraction and count that converged, the
/// median and 95th-percentile time (nearest rank), the converging disc.
fn set_basin_columns(
    columns: &[String],
    row: &mut Row,
    outcome: &crate::swarm::basin::BasinOutcome,
) {
    let mut set = |name: &str, v: f64| {
        let k = columns
            .iter()
            .position(|c| c == name)
            .expect("a known column");
        row.values[k] = Some(v);
    };
    let mut times: Vec<f64> = outcome
        .t_converge
        .iter()
        .copied()
        .filter(|t| t.is_finite())
        .collect();
    times.sort_by(f64::total_cmp);
    set(
        "basin_fraction",
        outcome.converged as f64 / outcome.valid as f64,
    );
    set("basin_converged", outcome.converged as f64);
    if !times.is_empty() {
        let n = times.len();
        set(
            "basin_t_median_s",
            0.5 * (times[(n - 1) / 2] + times[n / 2]),
        );
        let rank = ((0.95 * n as f64).ceil() as usize).clamp(1, n);
        set("basin_t95_s", times[rank - 1]);
    }
    if let Some(d) = outcome.disc_radius.filter(|d| d.is_finite()) {
        set("basin_disc_m", d);
    }
}

/// Evaluates designs of one design space against one base scene.
pub struct Evaluator<'a> {
    space: &'a DesignSpace,
    base: &'a Table,
    engines: &'a SwarmEngines,
}

impl<'a> Evaluator<'a> {
    /// An evaluator; `space` must have been checked against `base`
    /// ([`DesignSpace::check_against`]). The basin runs on `engines`.
    pub fn new(space: &'a DesignSpace, base: &'a Table, engines: &'a SwarmEngines) -> Self {
        Self {
            space,
            base,
            engines,
        }
    }

    /// The designed scene's TOML text of `values`.
    pub fn scene_text(&self, values: &[f64]) -> Result<String, String> {
        designed_text(self.space, self.base, values)
    }

    /// Design `index` with parameter `values`: its row. A design that fails a constraint or
    /// validation is a row with that status, not an error; an error is an engine failure.
    pub fn evaluate(&self, index: usize, values: &[f64]) -> Result<Row, SweepError> {
        let mut rows = self.evaluate_batch(&[(index, values.to_vec())])?;
        Ok(rows.pop().expect("one row per design"))
    }

    /// Designs `(index, values)`: their rows, in order. Their basins run together
    /// ([`run_basins`]: one batched run on the GPU engine, one after another on the CPU), so
    /// a design's row does not depend on the batch it was in.
    pub fn evaluate_batch(&self, designs: &[(usize, Vec<f64>)]) -> Result<Vec<Row>, SweepError> {
        // The point metrics (f64) of the batch's designs in parallel, one design per task.
        let (space, base) = (self.space, self.base);
        let mut pending = designs
            .par_iter()
            .map(|(i, v)| begin(space, base, *i, v))
            .collect::<Result<Vec<_>, _>>()?;
        let waiting: Vec<usize> = (0..pending.len())
            .filter(|&k| pending[k].basin.is_some())
            .collect();
        if !waiting.is_empty() {
            let jobs: Vec<BasinJob<'_>> = waiting
                .iter()
                .map(|&k| {
                    pending[k]
                        .basin
                        .as_ref()
                        .expect("waiting for its basin")
                        .job()
                })
                .collect();
            let runs = run_basins(self.engines, &jobs, &mut |_, _| {}).map_err(|e| {
                SweepError::Engine {
                    design: pending[waiting[0]].row.design,
                    message: e.to_string(),
                }
            })?;
            drop(jobs);
            let columns = value_columns(self.space);
            for (&k, run) in waiting.iter().zip(runs) {
                set_basin_columns(&columns, &mut pending[k].row, &run.outcome);
            }
        }
        Ok(pending
            .into_iter()
            .map(|mut p| {
                if p.row.status == Status::Ok {
                    p.row.objective = self.objective(&p.row);
                }
                p.row
            })
            .collect())
    }

    /// The basin design `index` would run (None: it has none: no basin metric, no
    /// convergence point, a failed constraint, no valid cell), for benchmarks of the basin
    /// paths.
    pub fn basin_input(
        &self,
        index: usize,
        values: &[f64],
    ) -> Result<Option<PendingBasin>, SweepError> {
        Ok(begin(self.space, self.base, index, values)?.basin)
    }

    /// The objective of a row: the sum of its terms, None if a term's column is missing or
    /// there are no terms.
    pub fn objective(&self, row: &Row) -> Option<f64> {
        objective_of(self.space, row)
    }
}

/// A design's row up to its basin, and the basin still to run (if it needs one).
fn begin(
    space: &DesignSpace,
    base: &Table,
    index: usize,
    values: &[f64],
) -> Result<Pending, SweepError> {
    let n_metrics = metric_columns(space).len();
    let mut row = Row {
        design: index,
        status: Status::Ok,
        values: values
            .iter()
            .map(|v| Some(*v))
            .chain(std::iter::repeat_n(None, n_metrics))
            .collect(),
        objective: None,
        detail: String::new(),
    };
    let fail = |mut row: Row, status: Status, detail: String| {
        row.status = status;
        row.detail = detail;
        Ok(Pending { row, basin: None })
    };
    let text = match designed_text(space, base, values) {
        Ok(t) => t,
        Err(e) => return fail(row, Status::InvalidScene, e),
    };
    let scene = match Scene::from_toml_str(&text, &format!("design {index}")) {
        Ok(s) => s,
        Err(e) => return fail(row, Status::InvalidScene, e.to_string()),
    };
    let columns = value_columns(space);
    let set = |row: &mut Row, name: &str, v: f64| {
        let k = columns
            .iter()
            .position(|c| c == name)
            .expect("a known column");
        row.values[k] = Some(v);
    };
    let actuator = &scene.actuator;
    let Some(spec) = scene.swarm.as_ref() else {
        return fail(
            row,
            Status::InvalidScene,
            "the designed scene lost its [workspace]".into(),
        );
    };
    let ws = &spec.workspace;
    let volume: f64 = actuator.magnets.iter().map(|m| m.volume()).sum();
    set(&mut row, "magnet_volume_m3", volume);
    let clearances: Vec<f64> = actuator
        .magnets
        .iter()
        .map(|m| geometry::clearance(m, ws))
        .collect();
    let min_clearance = clearances.iter().copied().fold(f64::INFINITY, f64::min);
    set(&mut row, "min_clearance_m", min_clearance);
    if let Some((status, detail)) = constraint_failure(&space.constraints, actuator, &clearances) {
        return fail(row, status, detail);
    }
    origin_metrics(actuator, ws, &mut |name, v| set(&mut row, name, v));
    let Some(cp) = workspace_convergence_point(actuator, ws) else {
        if space.metrics.basin.is_some() {
            set(&mut row, "basin_fraction", 0.0);
            set(&mut row, "basin_converged", 0.0);
        }
        row.objective = objective_of(space, &row);
        return fail(
            row,
            Status::NoConvergencePoint,
            "no local maximum of |B| within the workspace".into(),
        );
    };
    for (name, v) in CP_COLUMNS.iter().zip([
        cp.position.x,
        cp.position.y,
        cp.position.z,
        cp.plane_coords[0],
        cp.plane_coords[1],
        cp.b_magnitude,
        cp.hessian_eigenvalues[0],
        cp.hessian_eigenvalues[1],
        cp.curvature_across,
    ]) {
        set(&mut row, name, v);
    }
    force_metrics(space, spec, cp.plane_coords, actuator, &mut |name, v| {
        set(&mut row, name, v)
    });
    let basin = match &space.metrics.basin {
        Some(b) => pending_basin(b, &scene, spec, &mut |name, v| set(&mut row, name, v)),
        None => None,
    };
    Ok(Pending { row, basin })
}

/// The design's basin still to run (`metrics.basin` on the scene's spec, with its duration and
/// tolerance), None where no cell is a valid start; sets `basin_cells`.
fn pending_basin(
    b: &super::design::BasinSpec,
    scene: &Scene,
    spec: &crate::swarm::model::SwarmSpec,
    set: &mut dyn FnMut(&str, f64),
) -> Option<PendingBasin> {
    let mut spec = spec.clone();
    if let Some(d) = b.duration {
        spec.simulation.duration = d;
    }
    if let Some(t) = b.tolerance {
        spec.simulation.tolerance = t;
    }
    let proto = &spec.populations[b.population];
    let cells = BasinCells::new(
        &spec.workspace,
        &scene.actuator,
        proto.radius,
        b.cells.0,
        b.cells.1,
    );
    set("basin_cells", cells.starts.len() as f64);
    if !cells.starts.is_empty() {
        let population = b.population;
        return Some(PendingBasin {
            scene: scene.clone(),
            spec,
            cells,
            population,
        });
    }
    None
}

/// The first constraint the design breaks (overlapping magnets, a corner outside the envelope,
/// a magnet nearer the workspace than the clearance), with its status and why.
fn constraint_failure(
    c: &super::design::Constraints,
    actuator: &crate::physics::Actuator,
    clearances: &[f64],
) -> Option<(Status, String)> {
    if c.no_overlap {
        if let Some((i, j)) = actuator.overlapping_pairs().first() {
            return Some((Status::Overlap, format!("magnets {i} and {j} overlap")));
        }
    }
    if let Some((lo, hi)) = c.envelope {
        for (k, m) in actuator.magnets.iter().enumerate() {
            if let Some(p) = geometry::corners(m)
                .into_iter()
                .find(|p| p.cmplt(lo).any() || p.cmpgt(hi).any())
            {
                return Some((
                    Status::Envelope,
                    format!(
                        "magnet {k} has a corner at {:?} m, outside the envelope",
                        p.to_array()
                    ),
                ));
            }
        }
    }
    if let Some(min) = c.clearance {
        if let Some((k, d)) = clearances.iter().enumerate().find(|(_, d)| **d < min) {
            return Some((
                Status::Clearance,
                format!("magnet {k} is {d:.6} m from the workspace; the clearance is {min} m"),
            ));
        }
    }
    None
}

/// |B|, grad |B| and the Hessian of |B| in the plane at the workspace's origin.
fn origin_metrics(
    actuator: &crate::physics::Actuator,
    ws: &crate::swarm::model::Workspace,
    set: &mut dyn FnMut(&str, f64),
) {
    // grad |B| = J^T B / |B| (undefined where B = 0: left empty); the Hessian by central
    // differences of it with h = 10 um (truncation ~h^2 |d4|B|| ~ 1e-7 of the curvature
    // at these distances, round-off ~1e-12 T/m^2).
    let o = ws.plane.origin;
    let f0 = actuator.field(o);
    set("origin_b_t", f0.b.length());
    if f0.b.length() > 0.0 {
        let g = f0.grad_magnitude();
        let (u, v) = (ws.plane.u, ws.plane.v);
        let d2 = |a, b| crate::analysis::convergence::second_derivative(actuator, o, a, b, 1e-5);
        set("origin_grad_u_t_per_m", g.dot(u));
        set("origin_grad_v_t_per_m", g.dot(v));
        set("origin_hess_uu_t_per_m2", d2(u, u));
        set("origin_hess_vv_t_per_m2", d2(v, v));
        set("origin_hess_uv_t_per_m2", 0.5 * (d2(u, v) + d2(v, u)));
    }
}

/// The force on the scene's first robot at each of `metrics.force_offsets` from the
/// convergence point `cp_uv` (plane coordinates).
fn force_metrics(
    space: &DesignSpace,
    spec: &crate::swarm::model::SwarmSpec,
    cp_uv: [f64; 2],
    actuator: &crate::physics::Actuator,
    set: &mut dyn FnMut(&str, f64),
) {
    let ws = &spec.workspace;
    if !space.metrics.force_offsets.is_empty() {
        let robot = &spec.populations[0];
        for (k, off) in space.metrics.force_offsets.iter().enumerate() {
            let q = glam::DVec3::new(cp_uv[0] + off[0], cp_uv[1] + off[1], 0.0);
            let p = ws.from_plane(q);
            let f = crate::physics::force::force(&robot.model, robot.volume(), &actuator.field(p));
            set(&format!("force{k}_u_n"), f.dot(ws.plane.u));
            set(&format!("force{k}_v_n"), f.dot(ws.plane.v));
        }
    }
}

/// The objective of `row` under `space` (see [`Evaluator::objective`]).
pub fn objective_of(space: &DesignSpace, row: &Row) -> Option<f64> {
    if space.objective.terms.is_empty() {
        return None;
    }
    let columns = value_columns(space);
    let mut sum = 0.0;
    for t in &space.objective.terms {
        let k = columns.iter().position(|c| *c == t.metric)?;
        let v = row.values[k]?;
        sum += t.weight
            * match t.kind {
                TermKind::Value => v,
                TermKind::Target(g) => (v - g).abs(),
                TermKind::AtMost(m) => (v - m).max(0.0),
                TermKind::AtLeast(m) => (m - v).max(0.0),
            };
    }
    Some(sum)
}

/// Whether objective `a` is better than `b` under `sense`.
pub fn better(sense: Sense, a: f64, b: f64) -> bool {
    match sense {
        Sense::Maximize => a > b,
        Sense::Minimize => a < b,
    }
}

//! Design sweeps: a family of actuators described by a design space over a base scene
//! ([`design`]), placed by a grid, Sobol or random design ([`sampling`]), each design's
//! metrics from the existing engines ([`metrics`]), one row per design in a folder that a
//! killed sweep resumes and sharded tasks merge ([`store`]). docs/sweeps.md describes the
//! format, the metrics and the measured costs.

pub mod design;
mod error;
pub mod geometry;
pub mod keypath;
pub mod metrics;
pub mod optimize;
pub mod sampling;
pub mod store;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde_json::json;

pub use design::DesignSpace;
pub use error::SweepError;
pub use metrics::{Row, Status};
pub use sampling::{Method, Sampling};
pub use store::Shard;

use crate::engine::SwarmEngines;
use crate::scene::Scene;

/// A design space over a base scene: what a sweep and the optimiser both start from.
#[derive(Clone, Copy)]
pub struct Study<'a> {
    /// The design space.
    pub space: &'a DesignSpace,
    /// The base scene's text (what the bindings edit).
    pub scene_text: &'a str,
    /// The scene it parses to.
    pub scene: &'a Scene,
}

impl Study<'_> {
    /// The base scene's document, with every binding checked against it and the scene
    /// checked for what the metrics need.
    pub fn base(&self) -> Result<toml::Table, SweepError> {
        let base = crate::scene::parse_toml(self.scene_text, &self.scene.origin).map_err(|e| {
            SweepError::Scene {
                origin: self.scene.origin.clone(),
                message: e.to_string(),
            }
        })?;
        self.space.check_against(&base, self.scene)?;
        Ok(base)
    }

    /// The identity of a folder of this study's rows: what its rows depend on (`format`, the
    /// design and scene text, the engine, the columns), then `extra`'s entries.
    pub fn identity(
        &self,
        format: &str,
        engine: &str,
        extra: serde_json::Value,
    ) -> serde_json::Value {
        let mut id = json!({
            "format": format,
            "design_text": self.space.text,
            "scene_text": self.scene_text,
            "engine": engine,
            "columns": metrics::all_columns(self.space),
            "value_columns": metrics::value_columns(self.space),
        });
        if let (Some(base), serde_json::Value::Object(more)) = (id.as_object_mut(), extra) {
            base.extend(more);
        }
        id
    }
}

/// The memory a study holds, estimated before it starts: `rows` finished rows (a value per
/// column, the detail text, the map entry), and `batch` designs in flight, each with its
/// scene document and the PSO's particle state (8 KiB, generous) and, for a basin metric, its
/// robots (four copies of a robot's state: start, current, the device's readback, the
/// result). Checked arithmetic: an absurd request saturates instead of wrapping to a small
/// number that would pass the check.
pub fn memory_estimate(space: &DesignSpace, batch: usize, rows: u64) -> u64 {
    let columns = metrics::all_columns(space).len() as u64;
    let row = 128 + 24 * columns;
    let cells = space
        .metrics
        .basin
        .as_ref()
        .map_or(0, |b| (b.cells.0 as u64).saturating_mul(b.cells.1 as u64));
    let robot = 4 * std::mem::size_of::<crate::swarm::step::RobotState>() as u64 + 64;
    let design = cells.saturating_mul(robot).saturating_add(8 << 10);
    rows.saturating_mul(row)
        .saturating_add((batch as u64).saturating_mul(design))
}

/// What one sweep run is asked to do.
pub struct SweepConfig<'a> {
    /// The design space and base scene.
    pub study: Study<'a>,
    /// Placement.
    pub method: Method,
    /// `--samples`.
    pub samples: usize,
    /// `--seed`.
    pub seed: u64,
    /// This task's shard, if any.
    pub shard: Option<Shard>,
    /// `--out`: the sweep's folder (a shard writes into `shard-i-of-n` inside it).
    pub out: &'a Path,
    /// Write every design's scene.
    pub save_scenes: bool,
    /// Designs evaluated together (`--batch`): their basins share one GPU run; rows are
    /// written when the batch finishes, so a killed sweep loses at most one batch.
    pub batch: usize,
}

/// What a sweep run did.
#[derive(Debug, Clone)]
pub struct SweepReport {
    /// The folder written (the shard's, when sharded).
    pub root: PathBuf,
    /// Designs in the whole sweep.
    pub designs: usize,
    /// Designs of this task (its shard, or all).
    pub in_task: usize,
    /// Of those, finished by an earlier run and kept.
    pub reused: usize,
    /// Computed by this run.
    pub computed: usize,
    /// The best design of this task by the objective, with its value.
    pub best: Option<(usize, f64)>,
    /// Wall time of this run's evaluations, s.
    pub evaluate_s: f64,
    /// What the user should know (a folder taken over from a run that was killed).
    pub notes: Vec<String>,
}

/// The engine name recorded in a sweep's identity: the basin's engine, or the f64 CPU path
/// when the sweep has no basin (every other metric is f64 on the CPU). The CPU path's results
/// do not depend on its thread count, so it is not part of the name (shards on nodes of
/// different sizes merge); a GPU's float32 results may depend on the adapter, so its
/// description is.
pub fn engine_label(space: &DesignSpace, engines: &SwarmEngines) -> String {
    match (&space.metrics.basin, engines.effective()) {
        // Batched basins (docs/sweeps.md): the GPU's rows differ in rounding from the
        // single-design runs of earlier versions, so a folder of those is not resumed.
        (Some(_), e) if e.gpu().is_some() => format!("gpu (f32, {}), batched", e.adapter()),
        _ => "cpu (f64)".to_string(),
    }
}

/// The identity of a sweep: everything its rows depend on.
pub fn identity(cfg: &SweepConfig, sampling: &Sampling, engine: &str) -> serde_json::Value {
    cfg.study.identity(
        "magswarm sweep 2",
        engine,
        json!({
            "method": cfg.method.name(),
            "samples": cfg.samples,
            "seed": cfg.seed,
            "designs": sampling.count(),
            "shard": cfg.shard.map(|s| json!({ "index": s.index, "count": s.count })),
        }),
    )
}

/// Runs (or resumes) a sweep: every design of this task not already in the folder is
/// evaluated and its row written as it finishes; `results.csv` is rewritten at least every
/// 10 s and at the end. `progress(done, total)` counts this task's designs.
pub fn run(
    cfg: &SweepConfig,
    engines: &SwarmEngines,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<SweepReport, SweepError> {
    let space = cfg.study.space;
    let base = cfg.study.base()?;
    let sampling = Sampling::new(space, cfg.method, cfg.samples, cfg.seed)?;
    let engine = engine_label(space, engines);
    let id = identity(cfg, &sampling, &engine);
    let root = match cfg.shard {
        Some(s) => cfg.out.join(s.folder()),
        None => cfg.out.to_path_buf(),
    };
    let (dir, mut rows) = store::SweepDir::open(&root, &id, metrics::value_columns(space))?;
    let notes: Vec<String> = dir.takeover_note().into_iter().collect();
    let mine: Vec<usize> = (0..sampling.count())
        .filter(|i| cfg.shard.is_none_or(|s| s.holds(*i)))
        .collect();
    let reused = mine.iter().filter(|i| rows.contains_key(i)).count();
    let todo: Vec<usize> = mine
        .iter()
        .copied()
        .filter(|i| !rows.contains_key(i))
        .collect();
    let columns = metrics::all_columns(space);
    let eval = metrics::Evaluator::new(space, &base, engines);
    let t0 = Instant::now();
    let mut last_table = Instant::now();
    let total = mine.len() as u64;
    progress(reused as u64, total);
    let mut done = reused;
    for chunk in todo.chunks(cfg.batch.max(1)) {
        let designs: Vec<(usize, Vec<f64>)> = chunk
            .iter()
            .map(|&i| (i, sampling.values(space, i)))
            .collect();
        if cfg.save_scenes {
            for (i, values) in &designs {
                if let Ok(text) = eval.scene_text(values) {
                    dir.save_scene(*i, &text)?;
                }
            }
        }
        for row in eval.evaluate_batch(&designs)? {
            dir.save_row(&row)?;
            rows.insert(row.design, row);
        }
        done += chunk.len();
        if last_table.elapsed() > Duration::from_secs(10) {
            dir.write_table(&columns, &rows)?;
            last_table = Instant::now();
        }
        progress(done as u64, total);
    }
    let evaluate_s = t0.elapsed().as_secs_f64();
    // The folder is this task's: its rows are this task's designs.
    dir.write_table(&columns, &rows)?;
    let best = best_of(space, rows.values());
    dir.write_manifest(&json!({
        "magswarm_version": env!("CARGO_PKG_VERSION"),
        "command": std::env::args().collect::<Vec<_>>(),
        "scene": cfg.study.scene.origin,
        "design": space.origin,
        "engine": engine,
        "method": cfg.method.name(),
        "samples": cfg.samples,
        "seed": cfg.seed,
        "designs": sampling.count(),
        "designs_in_task": mine.len(),
        "designs_reused": reused,
        "designs_computed": todo.len(),
        "best": best.map(|(i, v)| json!({ "design": i, "objective": v })),
        "files": ["sweep.json", "designs/", "results.csv", "manifest.json"],
        "timings_s": { "evaluate": evaluate_s,
                       "per_design": if todo.is_empty() { None } else { Some(evaluate_s / todo.len() as f64) } },
    }))?;
    Ok(SweepReport {
        root,
        designs: sampling.count(),
        in_task: mine.len(),
        reused,
        computed: todo.len(),
        best,
        evaluate_s,
        notes,
    })
}

/// The best row by the objective (None without an objective or a finite value).
pub fn best_of<'a>(
    space: &DesignSpace,
    rows: impl Iterator<Item = &'a Row>,
) -> Option<(usize, f64)> {
    let mut best: Option<(usize, f64)> = None;
    for r in rows {
        let Some(v) = r.objective.filter(|v| v.is_finite()) else {
            continue;
        };
        if best.is_none_or(|(_, b)| metrics::better(space.objective.sense, v, b)) {
            best = Some((r.design, v));
        }
    }
    best
}

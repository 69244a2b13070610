//! `magswarm optimize`: a derivative-free search of a design space for the best objective,
//! by particle-swarm optimisation from the `argmin` crate (Kennedy & Eberhart 1995, with the
//! constriction weights of Clerc's SPSO 2011 that argmin uses by default).
//!
//! Why PSO from argmin: argmin is an actively maintained, pure-Rust optimisation framework;
//! its PSO takes box bounds (every design parameter is a range), evaluates a whole population
//! per iteration through one bulk call (the batched evaluation), needs no gradient, and
//! copes with the plateaus and infeasible regions of actuator design (most random four-magnet
//! designs have no convergence point at all, docs/sweeps.md), where a local simplex stalls.
//! CMA-ES would be the other usual choice; the Rust crate for it pulls a second nalgebra
//! and a plotting stack.
//!
//! Restartable: every evaluation is a row under `designs/` (the sweep folder's format,
//! written as it finishes), and the search is deterministic for a seed, so a rerun replays
//! the same candidates and takes finished evaluations from disk instead of computing them.

use std::cell::{Cell, RefCell};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::particleswarm::ParticleSwarm;
use rand::SeedableRng;
use serde_json::json;

use super::design::{DesignSpace, Domain, Sense};
use super::metrics::{self, Evaluator, Row};
use super::store::{self, SweepDir};
use super::SweepError;
use crate::engine::SwarmEngines;

/// What an optimisation is asked to do.
pub struct OptimizeConfig<'a> {
    /// The design space (every parameter a range; the objective has terms) and base scene.
    pub study: super::Study<'a>,
    /// Particles per generation.
    pub particles: usize,
    /// Generations after the first.
    pub iterations: u64,
    /// Seed of the search.
    pub seed: u64,
    /// Output folder (a rerun into it resumes).
    pub out: &'a Path,
    /// Formats of the convergence figure (`convergence.png`, `convergence.svg`).
    pub formats: &'a [crate::plot::Format],
}

/// What an optimisation did.
#[derive(Debug, Clone)]
pub struct OptimizeReport {
    /// The folder.
    pub root: PathBuf,
    /// Evaluations in the search.
    pub evaluations: usize,
    /// Of those, taken from an earlier run.
    pub reused: usize,
    /// The best evaluation and its objective.
    pub best: Option<(usize, f64)>,
    /// Wall time, s.
    pub seconds: f64,
    /// What the user should know (a folder taken over from a run that was killed).
    pub notes: Vec<String>,
}

/// The cost argmin minimises: the objective (negated when maximised); designs without an
/// objective (a failed constraint, a missing metric) cost `INFEASIBLE`.
const INFEASIBLE: f64 = 1e30;

struct Problem<'a> {
    space: &'a DesignSpace,
    eval: &'a Evaluator<'a>,
    dir: &'a SweepDir,
    done: RefCell<BTreeMap<usize, Row>>,
    next: Cell<usize>,
    reused: Cell<usize>,
    failure: RefCell<Option<SweepError>>,
    progress: RefCell<&'a mut dyn FnMut(u64, u64)>,
    total: u64,
}

impl Problem<'_> {
    /// The rows of the next evaluations, one per parameter vector of `xs`: taken from disk
    /// when an earlier run finished them (after checking the parameters bit for bit), the
    /// rest evaluated together (one batch: on the GPU their basins share one run) and written
    /// as rows.
    fn rows(&self, xs: &[&[f64]]) -> Result<Vec<Row>, SweepError> {
        let first = self.next.get();
        self.next.set(first + xs.len());
        let mut out: Vec<Option<Row>> = vec![None; xs.len()];
        let mut todo = Vec::new();
        for (k, x) in xs.iter().enumerate() {
            let i = first + k;
            if let Some(r) = self.done.borrow().get(&i) {
                let np = self.space.parameters.len();
                let same = r.values[..np]
                    .iter()
                    .zip(x.iter())
                    .all(|(a, b)| a.map(f64::to_bits) == Some(b.to_bits()));
                if !same {
                    return Err(SweepError::folder(
                        self.dir.root(),
                        format!(
                            "evaluation {i} on disk is of other parameters than this run proposes; the folder is of another search (another build of magswarm?); choose another --out"
                        ),
                    ));
                }
                self.reused.set(self.reused.get() + 1);
                out[k] = Some(r.clone());
            } else {
                todo.push((i, x.to_vec()));
            }
        }
        if !todo.is_empty() {
            for row in self.eval.evaluate_batch(&todo)? {
                self.dir.save_row(&row)?;
                self.done.borrow_mut().insert(row.design, row.clone());
                let k = row.design - first;
                out[k] = Some(row);
            }
        }
        Ok(out
            .into_iter()
            .map(|r| r.expect("every evaluation has a row"))
            .collect())
    }
}

/// The problem as argmin sees it (argmin takes its problem by value; ours stays here).
struct Cost<'p, 'a>(&'p Problem<'a>);

impl CostFunction for Cost<'_, '_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        Ok(self.0.costs(&[x.as_slice()])[0])
    }

    /// A generation at once (argmin's PSO evaluates its particles through this): one batch.
    fn bulk_cost<P>(&self, params: &[P]) -> Result<Vec<f64>, argmin::core::Error>
    where
        P: std::borrow::Borrow<Vec<f64>> + argmin::core::SyncAlias,
        f64: argmin::core::SendAlias,
        Self: argmin::core::SyncAlias,
    {
        let xs: Vec<&[f64]> = params.iter().map(|p| p.borrow().as_slice()).collect();
        Ok(self.0.costs(&xs))
    }
}

impl Problem<'_> {
    /// The costs of the next evaluations. An engine failure is kept and every cost after it
    /// is `INFEASIBLE`; the search is stopped after this generation (argmin's errors are
    /// untyped).
    fn costs(&self, xs: &[&[f64]]) -> Vec<f64> {
        if self.failure.borrow().is_some() {
            return vec![INFEASIBLE; xs.len()];
        }
        match self.rows(xs) {
            Ok(rows) => {
                (self.progress.borrow_mut())(self.next.get() as u64, self.total);
                rows.iter()
                    .map(|r| match r.objective.filter(|v| v.is_finite()) {
                        Some(v) if self.space.objective.sense == Sense::Maximize => -v,
                        Some(v) => v,
                        None => INFEASIBLE,
                    })
                    .collect()
            }
            Err(e) => {
                *self.failure.borrow_mut() = Some(e);
                vec![INFEASIBLE; xs.len()]
            }
        }
    }
}

/// The identity of an optimisation folder.
fn identity(cfg: &OptimizeConfig, engine: &str) -> serde_json::Value {
    cfg.study.identity(
        "magswarm optimize 2",
        engine,
        json!({
            "method": "particle_swarm",
            "particles": cfg.particles,
            "seed": cfg.seed,
            "argmin": "0.11",
        }),
    )
}

/// Runs (or resumes) an optimisation; writes `history.csv` (every evaluation, its generation
/// and the best objective so far), `convergence.png`, `best.toml` (the best design's scene),
/// `best.json` and `manifest.json`.
pub fn run(
    cfg: &OptimizeConfig,
    engines: &SwarmEngines,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<OptimizeReport, SweepError> {
    let space = cfg.study.space;
    let (lower, upper) = search_bounds(cfg)?;
    let base = cfg.study.base()?;
    let engine = super::engine_label(space, engines);
    let (dir, done) = SweepDir::open(
        cfg.out,
        &identity(cfg, &engine),
        metrics::value_columns(space),
    )?;
    let eval = Evaluator::new(space, &base, engines);
    let total = cfg.particles as u64 * (cfg.iterations + 1);
    let t0 = Instant::now();
    let problem = Problem {
        space,
        eval: &eval,
        dir: &dir,
        done: RefCell::new(done),
        next: Cell::new(0),
        reused: Cell::new(0),
        failure: RefCell::new(None),
        progress: RefCell::new(progress),
        total,
    };
    let solver = ParticleSwarm::new((lower, upper), cfg.particles)
        .with_rng_generator(rand::rngs::StdRng::seed_from_u64(cfg.seed));
    let result = Executor::new(Cost(&problem), solver)
        .configure(|state| state.max_iters(cfg.iterations))
        .timer(false)
        .run();
    if let Some(e) = problem.failure.borrow_mut().take() {
        return Err(e);
    }
    let result = result.map_err(|e| SweepError::Engine {
        design: problem.next.get(),
        message: format!("the optimiser stopped: {e}"),
    })?;
    let _ = result.state().get_iter();
    let rows = problem.done.borrow().clone();
    let evaluations = problem.next.get();
    let reused = problem.reused.get();
    let seconds = t0.elapsed().as_secs_f64();
    let rows: BTreeMap<usize, Row> = rows.into_iter().filter(|(i, _)| *i < evaluations).collect();
    let best = super::best_of(space, rows.values());
    write_history(&dir, space, cfg.particles, &rows)?;
    let t_fig = Instant::now();
    let figure_files = write_convergence_figure(cfg, &dir, &rows)?;
    let fig_s = t_fig.elapsed().as_secs_f64();
    if let Some((i, v)) = best {
        write_best(cfg, &eval, &dir, (i, v), &rows[&i])?;
    }
    let files: Vec<String> = ["sweep.json", "designs/", "history.csv"]
        .into_iter()
        .map(String::from)
        .chain(figure_files)
        .chain(
            ["best.toml", "best.json"]
                .into_iter()
                .filter(|_| best.is_some())
                .map(String::from),
        )
        .chain(std::iter::once("manifest.json".to_string()))
        .collect();
    dir.write_manifest(&json!({
        "magswarm_version": env!("CARGO_PKG_VERSION"),
        "command": std::env::args().collect::<Vec<_>>(),
        "scene": cfg.study.scene.origin,
        "design": space.origin,
        "engine": engine,
        "optimizer": "argmin 0.11 ParticleSwarm (default SPSO weights), seeded StdRng",
        "particles": cfg.particles,
        "iterations": cfg.iterations,
        "seed": cfg.seed,
        "evaluations": evaluations,
        "evaluations_reused": reused,
        "evaluations_computed": evaluations - reused,
        "best": best.map(|(i, v)| json!({ "evaluation": i, "objective": v })),
        "files": files,
        "timings_s": { "search": seconds, "figure": fig_s, "total": t0.elapsed().as_secs_f64() },
    }))?;
    Ok(OptimizeReport {
        root: dir.root().to_path_buf(),
        evaluations,
        reused,
        best,
        seconds,
        notes: dir.takeover_note().into_iter().collect(),
    })
}

/// The search's box, each parameter's range (a list of values cannot be searched), with the
/// run's objective, particles and iterations checked.
fn search_bounds(cfg: &OptimizeConfig) -> Result<(Vec<f64>, Vec<f64>), SweepError> {
    let space = cfg.study.space;
    if space.objective.terms.is_empty() {
        return Err(SweepError::Design {
            origin: space.origin.clone(),
            error: crate::scene::SceneError::invalid(
                "objective.terms",
                "is empty; optimize needs an objective to maximise or minimise",
            ),
        });
    }
    let mut lower = Vec::new();
    let mut upper = Vec::new();
    for (i, p) in space.parameters.iter().enumerate() {
        match p.domain {
            Domain::Range { min, max } => {
                lower.push(min);
                upper.push(max);
            }
            Domain::Values(_) => {
                return Err(SweepError::Design {
                    origin: space.origin.clone(),
                    error: crate::scene::SceneError::invalid(
                        format!("parameter[{i}].values"),
                        "optimize searches continuous ranges; give this parameter `range = [min, max]` (or sweep the lists with `magswarm sweep --method grid`)",
                    ),
                })
            }
        }
    }
    if cfg.particles < 2 {
        return Err(SweepError::flag(
            "--particles",
            format!("is {}; expected at least 2", cfg.particles),
        ));
    }
    if cfg.iterations == 0 || cfg.iterations > 100_000 {
        return Err(SweepError::flag(
            "--iterations",
            format!("is {}; expected 1 to 100000", cfg.iterations),
        ));
    }
    Ok((lower, upper))
}

/// `convergence.png` (and the other formats asked for); returns their names.
fn write_convergence_figure(
    cfg: &OptimizeConfig,
    dir: &SweepDir,
    rows: &BTreeMap<usize, Row>,
) -> Result<Vec<String>, SweepError> {
    let fig = convergence_figure(cfg.study.space, cfg.particles, rows);
    let mut figure_files = Vec::new();
    for &f in cfg.formats {
        let name = format!("convergence.{}", f.extension());
        let bytes = fig.encode(f).map_err(|e| SweepError::Read {
            path: name.clone(),
            message: e.to_string(),
        })?;
        crate::output::write_atomic(&dir.root().join(&name), |w| w.write_all(&bytes))?;
        figure_files.push(name);
    }
    Ok(figure_files)
}

/// `best.toml` (the best design's scene) and `best.json` (its evaluation, objective and
/// values), for evaluation `i` of objective `v`.
fn write_best(
    cfg: &OptimizeConfig,
    eval: &Evaluator<'_>,
    dir: &SweepDir,
    (i, v): (usize, f64),
    row: &Row,
) -> Result<(), SweepError> {
    let space = cfg.study.space;
    let np = space.parameters.len();
    let values: Vec<f64> = row.values[..np]
        .iter()
        .map(|v| v.unwrap_or(f64::NAN))
        .collect();
    let text = eval.scene_text(&values).map_err(|m| SweepError::Read {
        path: "best.toml".into(),
        message: m,
    })?;
    let header = format!(
        "# The best design of `magswarm optimize` (evaluation {i}, objective {v}) over\n# {} and {}.\n",
        cfg.study.scene.origin, space.origin
    );
    crate::output::write_atomic(&dir.root().join("best.toml"), |w| {
        w.write_all(header.as_bytes())?;
        w.write_all(text.as_bytes())
    })?;
    let cols = metrics::value_columns(space);
    let named: serde_json::Map<String, serde_json::Value> = cols
        .iter()
        .zip(&row.values)
        .map(|(c, x)| (c.clone(), x.map_or(serde_json::Value::Null, |x| json!(x))))
        .collect();
    let text =
        serde_json::to_string_pretty(&json!({ "evaluation": i, "objective": v, "values": named }))
            .unwrap_or_default();
    crate::output::write_atomic(&dir.root().join("best.json"), |w| {
        w.write_all(text.as_bytes())
    })?;
    Ok(())
}

/// The best objective up to each evaluation (None before the first feasible one).
fn best_so_far(space: &DesignSpace, rows: &BTreeMap<usize, Row>) -> Vec<Option<f64>> {
    let mut best: Option<f64> = None;
    rows.values()
        .map(|r| {
            if let Some(v) = r.objective.filter(|v| v.is_finite()) {
                if best.is_none_or(|b| metrics::better(space.objective.sense, v, b)) {
                    best = Some(v);
                }
            }
            best
        })
        .collect()
}

fn write_history(
    dir: &SweepDir,
    space: &DesignSpace,
    particles: usize,
    rows: &BTreeMap<usize, Row>,
) -> Result<(), SweepError> {
    let mut columns = vec!["generation".to_string(), "best_objective".to_string()];
    columns.extend(metrics::all_columns(space));
    let list: Vec<&Row> = rows.values().collect();
    let body = store::csv_text(&metrics::all_columns(space), &list);
    let best = best_so_far(space, rows);
    let mut text = columns.join(",");
    text.push('\n');
    for ((line, r), b) in body.lines().skip(1).zip(&list).zip(best) {
        text.push_str(&format!(
            "{},{},{line}\n",
            r.design / particles,
            b.map_or(String::new(), store::format_number)
        ));
    }
    crate::output::write_atomic(&dir.root().join("history.csv"), |w| {
        w.write_all(text.as_bytes())
    })?;
    Ok(())
}

fn convergence_figure(
    space: &DesignSpace,
    particles: usize,
    rows: &BTreeMap<usize, Row>,
) -> crate::plot::Figure {
    use crate::plot::{Panel, Swatch};
    let best = best_so_far(space, rows);
    // The axis spans the best-so-far curve (the first feasible design's objective to the
    // best), so that the progress shows; designs far worse than that sit on the lower edge.
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for b in best.iter().flatten() {
        lo = lo.min(*b);
        hi = hi.max(*b);
    }
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-9 * hi.abs().max(1.0));
    let (lo, hi) = (lo - pad, hi + pad);
    let mut dots = Vec::new();
    for r in rows.values() {
        if let Some(v) = r.objective.filter(|v| v.is_finite()) {
            dots.push((r.design as f64, v.clamp(lo, hi), [150, 150, 150]));
        }
    }
    for (r, b) in rows.values().zip(&best) {
        if let Some(b) = b {
            dots.push((r.design as f64, *b, [220, 30, 30]));
        }
    }
    let mut panel = Panel {
        u_range: [-0.5, rows.len().max(1) as f64 - 0.5],
        v_range: [lo, hi],
        u_label: format!("evaluation ({particles} per generation)"),
        v_label: "objective".into(),
        title: "Particle-swarm search: every design and the best so far".into(),
        dots,
        axis_factor: 1.0,
        plot_aspect: Some(0.5),
        dot_size: 5,
        width: 720,
        ..Panel::default()
    };
    panel.legend(
        Swatch::Dots([150, 150, 150]),
        "a design (worse ones on the lower edge)",
    );
    panel.legend(Swatch::Dots([220, 30, 30]), "best so far");
    panel.into()
}

//! `magswarm optimize`: particle-swarm search of a design space for the best objective
//! (docs/sweeps.md); restartable, with its history, a convergence plot and the best scene.

use std::path::PathBuf;

use clap::Args;

use super::choices::{choice, Backend};
use magswarm::sweep::optimize::{self, OptimizeConfig};

use super::progress::resumable;

/// Arguments of `magswarm optimize`.
#[derive(Debug, Args)]
pub struct OptimizeArgs {
    /// Base scene (TOML); the embedded default if omitted.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Design space (TOML) with ranges and an `[objective]`.
    #[arg(long)]
    pub design: PathBuf,
    /// Particles per generation.
    #[arg(long, default_value_t = 16)]
    pub particles: usize,
    /// Generations after the first.
    #[arg(long, default_value_t = 20)]
    pub iterations: u64,
    /// Seed of the search.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Engine of the basin metric (everything else is f64 on the CPU).
    #[arg(long, value_parser = choice::<Backend>(), default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// The output folder and the figures' formats.
    #[command(flatten)]
    pub output: super::args::OutputArgs,
}

/// Runs `magswarm optimize`.
pub fn run(a: &OptimizeArgs) -> anyhow::Result<()> {
    let evaluations = (a.particles as u64).saturating_mul(a.iterations.saturating_add(1));
    let inputs = super::StudyInputs::load(
        a.scene.as_deref(),
        &a.design,
        a.backend,
        (a.particles, evaluations),
        "lower --particles or --iterations",
    )?;
    let cfg = OptimizeConfig {
        study: inputs.study(),
        particles: a.particles,
        iterations: a.iterations,
        seed: a.seed,
        out: &a.output.out,
        formats: &a.output.format.0,
    };
    let kept = format!(
        "the finished evaluations are kept in {} (designs/, sweep.json); rerun the same command \
         to continue the search from them",
        a.output.out.display()
    );
    let r = resumable(
        ("optimize", "evaluations"),
        kept,
        |p| optimize::run(&cfg, &inputs.engines, p),
        |r| &r.notes,
    )?;
    eprintln!(
        "optimize: {} evaluations ({} from an earlier run) in {:.1} s -> {}",
        r.evaluations,
        r.reused,
        r.seconds,
        r.root.join("history.csv").display()
    );
    match r.best {
        Some((i, v)) => eprintln!(
            "optimize: best evaluation {i}, objective {v} -> {}",
            r.root.join("best.toml").display()
        ),
        None => eprintln!("optimize: no evaluated design met the constraints and had every metric of the objective"),
    }
    Ok(())
}

//! `magswarm sweep`: a design sweep over a base scene (docs/sweeps.md), resumable and
//! sharded (`--shard i/n`, or a Slurm array task's shard); `magswarm sweep merge` joins the
//! shards into one table.

use std::path::PathBuf;

use anyhow::bail;
use clap::{Args, Subcommand, ValueEnum};

use super::choices::{choice, Backend};
use magswarm::sweep::{self, DesignSpace, Method, Shard, SweepConfig};

use super::progress::resumable;

/// Designs per batch on the GPU by default: enough robots (64 x a 16 x 11 basin = 11,264) to
/// spread the per-step dispatch cost, few enough that a killed sweep loses little.
pub const GPU_BATCH: usize = 64;

/// `--method`.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum MethodArg {
    /// Every combination of each parameter's levels.
    Grid,
    /// A scrambled Sobol sequence.
    Sobol,
    /// Independent uniform draws.
    Random,
}

/// Arguments of `magswarm sweep`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    /// `merge`: join the shards of a sweep.
    #[command(subcommand)]
    pub command: Option<SweepCommand>,
    /// The sweep itself.
    #[command(flatten)]
    pub run: SweepRunArgs,
}

/// `magswarm sweep merge`.
#[derive(Debug, Subcommand)]
pub enum SweepCommand {
    /// Joins the folders of one sweep (shard folders, or folders holding shard-i-of-n).
    Merge(MergeArgs),
}

/// Arguments of a sweep run.
#[derive(Debug, Args)]
pub struct SweepRunArgs {
    /// Base scene (TOML) whose keys the design's parameters set; the embedded default if omitted.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Design space (TOML): parameters, constraints, metrics, objective.
    #[arg(long, required = true)]
    pub design: Option<PathBuf>,
    /// Designs (Sobol, random); for a grid, the budget that sets the levels of ranges without `steps`.
    #[arg(long, default_value_t = 64)]
    pub samples: usize,
    /// How designs are placed.
    #[arg(long, value_enum, default_value_t = MethodArg::Sobol)]
    pub method: MethodArg,
    /// Seed of the Sobol scrambling and of random draws.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// This task's shard `i/n` (0-based); default: the Slurm array task's, when set.
    #[arg(long)]
    pub shard: Option<String>,
    /// Write every design's scene under `scenes/`.
    #[arg(long)]
    pub save_scenes: bool,
    /// Engine of the basin metric (everything else is f64 on the CPU).
    #[arg(long, value_parser = choice::<Backend>(), default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// Designs evaluated together: on the GPU their basins share one run (one dispatch per
    /// step for all); a killed sweep loses at most one batch. Default: 64 on the GPU, 1 on
    /// the CPU.
    #[arg(long)]
    pub batch: Option<usize>,
    /// The sweep's folder (created; a rerun into it resumes).
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
}

/// Arguments of `magswarm sweep merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Sweep folders, or folders holding shard-i-of-n sweep folders.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder of the merged table.
    #[arg(long)]
    pub out: PathBuf,
    /// Write the table even when designs are missing (they are listed either way).
    #[arg(long)]
    pub allow_missing: bool,
}

/// Runs `magswarm sweep`.
pub fn run(args: &SweepArgs) -> anyhow::Result<()> {
    match &args.command {
        Some(SweepCommand::Merge(m)) => merge(m),
        None => run_sweep(&args.run),
    }
}

fn run_sweep(a: &SweepRunArgs) -> anyhow::Result<()> {
    let (Some(design), Some(out)) = (&a.design, &a.out) else {
        bail!("--design and --out are required");
    };
    if a.batch == Some(0) {
        bail!("--batch must be at least 1 (designs evaluated together)");
    }
    let inputs = super::StudyInputs::load(
        a.scene.as_deref(),
        design,
        a.backend,
        (a.batch.unwrap_or(GPU_BATCH), a.samples as u64),
        "lower --samples or --batch",
    )?;
    let batch = a.batch.unwrap_or(if inputs.engines.batches() {
        GPU_BATCH
    } else {
        1
    });
    let shard = match &a.shard {
        Some(s) => Some(Shard::parse(s)?),
        None => Shard::from_slurm(|k| std::env::var(k).ok())?,
    };
    let method = match a.method {
        MethodArg::Grid => Method::Grid,
        MethodArg::Sobol => Method::Sobol,
        MethodArg::Random => Method::Random,
    };
    let (space, engines) = (&inputs.space, &inputs.engines);
    let cfg = SweepConfig {
        study: inputs.study(),
        method,
        samples: a.samples,
        seed: a.seed,
        shard,
        out,
        save_scenes: a.save_scenes,
        batch,
    };
    if let Some(s) = shard {
        eprintln!(
            "sweep: shard {}/{} (designs i with i mod {} = {})",
            s.index, s.count, s.count, s.index
        );
    }
    let folder = match shard {
        Some(s) => out.join(s.folder()),
        None => out.clone(),
    };
    let kept = format!(
        "the finished designs are kept in {} (designs/, sweep.json, results.csv); rerun the same \
         command to compute only the missing ones",
        folder.display()
    );
    let report = resumable(
        ("sweep", "designs"),
        kept,
        |p| sweep::run(&cfg, engines, p),
        |r| &r.notes,
    )?;
    eprintln!(
        "sweep: {} designs ({} in this task): {} already done, {} computed in {:.1} s on {} -> {}",
        report.designs,
        report.in_task,
        report.reused,
        report.computed,
        report.evaluate_s,
        sweep::engine_label(space, engines),
        report.root.join("results.csv").display()
    );
    if let Some((i, v)) = report.best {
        eprintln!("sweep: best design {i}, objective {v}");
    }
    Ok(())
}

fn merge(m: &MergeArgs) -> anyhow::Result<()> {
    let folders = sweep::store::sweep_folders(&m.dirs)?;
    sweep::store::check_merge_out(&m.out, &m.dirs)?;
    sweep::store::check_merge_out(&m.out, &folders)?;
    let merged = sweep::store::merge(&folders)?;
    let designs = merged
        .identity
        .get("designs")
        .and_then(|v| v.as_u64())
        .unwrap_or(0);
    if !merged.missing.is_empty() {
        let shown: Vec<String> = merged
            .missing
            .iter()
            .take(20)
            .map(|i| i.to_string())
            .collect();
        let more = if merged.missing.len() > 20 {
            ", ..."
        } else {
            ""
        };
        let msg = format!(
            "{} of {designs} designs are missing: {}{more}",
            merged.missing.len(),
            shown.join(", ")
        );
        if !m.allow_missing {
            bail!("{msg}; rerun the sweep's tasks that hold them (a rerun computes only what is missing), or pass --allow-missing");
        }
        eprintln!("warning: {msg}");
    }
    let text = merged
        .identity
        .get("design_text")
        .and_then(|v| v.as_str())
        .unwrap_or("");
    let space = DesignSpace::from_toml_str(text, "the sweep's design")?;
    let columns = sweep::metrics::all_columns(&space);
    let rows: Vec<&sweep::Row> = merged.rows.values().collect();
    let best = sweep::best_of(&space, merged.rows.values());
    let mut staged = super::staged_out(&m.out, &[])?;
    let csv = sweep::store::csv_text(&columns, &rows);
    magswarm::output::write_atomic(&staged.file("results.csv"), |w| w.write_all(csv.as_bytes()))?;
    super::write_json(&mut staged, "sweep.json", &merged.identity)?;
    let manifest = serde_json::json!({
        "magswarm_version": env!("CARGO_PKG_VERSION"),
        "command": std::env::args().collect::<Vec<_>>(),
        "merged_from": merged.folders.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
        "designs": designs,
        "designs_found": merged.rows.len(),
        "designs_missing": merged.missing,
        "best": best.map(|(i, v)| serde_json::json!({ "design": i, "objective": v })),
        "files": ["results.csv", "sweep.json", "manifest.json"],
    });
    super::finish_run(staged, &manifest)?;
    eprintln!(
        "sweep merge: {} of {designs} designs from {} folder(s) -> {}",
        merged.rows.len(),
        merged.folders.len(),
        m.out.join("results.csv").display()
    );
    if let Some((i, v)) = best {
        eprintln!("sweep merge: best design {i}, objective {v}");
    }
    Ok(())
}

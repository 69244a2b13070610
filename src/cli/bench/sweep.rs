//! `magswarm bench sweep`: designs per second of a design sweep, its point metrics and its
//! basins, one design at a time and batched.

use std::time::Instant;

use anyhow::bail;
use clap::Args;

use crate::cli::args::parse_resolution;
use crate::cli::choices::{choice, Backend};

/// Arguments of `magswarm bench sweep`.
#[derive(Debug, Args)]
pub struct BenchSweepArgs {
    /// Base scene; the paper's actuator (scenes/paper_actuator.toml, which the shipped design
    /// spaces are around) if omitted.
    #[arg(long)]
    pub scene: Option<std::path::PathBuf>,
    /// Design space (default: the embedded scenes/designs/paper_symmetric.toml).
    #[arg(long)]
    pub design: Option<std::path::PathBuf>,
    /// Designs for the point metrics (Sobol, seed 1).
    #[arg(long, default_value_t = 256)]
    pub designs: usize,
    /// Designs for the basin metric (the first of the same sequence that have a convergence
    /// point); 0 to skip.
    #[arg(long, default_value_t = 3)]
    pub basin_designs: usize,
    /// Basin cells `WxH` (default: the design file's, else 16x11).
    #[arg(long)]
    pub basin_resolution: Option<String>,
    /// Engine of the basin metric.
    #[arg(long, value_parser = choice::<Backend>(), default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// Time only the batched basins (skip the basin command's path and batches of one, which
    /// cost a run per design), for how the batched cost grows with designs and cells.
    #[arg(long)]
    pub batched_only: bool,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// The design space of `bench sweep` without `--design`.
const BENCH_SWEEP_DESIGN: &str = include_str!("../../../scenes/designs/paper_symmetric.toml");

pub(super) fn run(args: &BenchSweepArgs) -> anyhow::Result<()> {
    use magswarm::engine::SwarmEngines;
    use magswarm::sweep::metrics::Evaluator;
    use magswarm::sweep::{Method, Sampling};
    if args.designs == 0 {
        bail!("--designs must be at least 1");
    }
    let (scene, base, mut space, basin) = bench_space(args)?;
    // The point metrics: the design without its basin, on the f64 CPU path.
    space.metrics.basin = None;
    space
        .objective
        .terms
        .retain(|t| !t.metric.starts_with("basin"));
    space.check_against(&base, &scene)?;
    let (cpu, _) = SwarmEngines::new(magswarm::engine::Backend::Cpu)?;
    let sampling = Sampling::new(&space, Method::Sobol, args.designs, 1)?;
    let eval = Evaluator::new(&space, &base, &cpu);
    let designs: Vec<(usize, Vec<f64>)> = (0..sampling.count())
        .map(|i| (i, sampling.values(&space, i)))
        .collect();
    let (with_cp, point_single_s, point_batch_s) = time_point_metrics(&eval, &designs)?;
    let n_designs = sampling.count() as f64;
    // The basin: the first designs with a convergence point, on the chosen engine: by the
    // basin command's path (run_basin, one run per design), as batches of one design, and as
    // one batch of all of them, in the same run.
    let (basin_json, basin_line) = if args.basin_designs > 0 && !with_cp.is_empty() {
        let (json, line) = time_basins(args, &space, &base, &basin, &with_cp)?;
        (json, Some(line))
    } else {
        (serde_json::Value::Null, None)
    };
    let out = serde_json::json!({
        "design": space.origin,
        "point_metrics": {
            "designs": sampling.count(),
            "with_convergence_point": with_cp.len(),
            "engine": "cpu (f64)",
            "one_at_a_time": { "seconds": point_single_s, "designs_per_s": n_designs / point_single_s },
            "batched": { "seconds": point_batch_s, "designs_per_s": n_designs / point_batch_s },
            "batched_over_one_at_a_time": point_single_s / point_batch_s,
        },
        "basin": basin_json,
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "bench sweep: point metrics {:.1} designs/s batched, {:.1} one at a time ({} of {} with a convergence point, f64 CPU)",
            n_designs / point_batch_s,
            n_designs / point_single_s,
            with_cp.len(),
            sampling.count()
        );
        if let Some(l) = basin_line {
            println!("{l}");
        }
    }
    Ok(())
}

/// The bench's base scene (its TOML table too), design space and basin settings.
fn bench_space(
    args: &BenchSweepArgs,
) -> anyhow::Result<(
    magswarm::scene::Scene,
    toml::Table,
    magswarm::sweep::DesignSpace,
    magswarm::sweep::design::BasinSpec,
)> {
    use magswarm::sweep::DesignSpace;
    // Without --scene, the paper's actuator: the shipped design spaces are around it.
    let (scene, scene_text) = match &args.scene {
        Some(_) => (
            crate::cli::load_scene(args.scene.as_deref())?,
            crate::cli::scene_text(args.scene.as_deref())?,
        ),
        None => (
            magswarm::scene::Scene::paper_scene(),
            magswarm::scene::PAPER_SCENE_TOML.to_string(),
        ),
    };
    let space = match &args.design {
        Some(p) => DesignSpace::from_path(p)?,
        None => DesignSpace::from_toml_str(
            BENCH_SWEEP_DESIGN,
            "<embedded scenes/designs/paper_symmetric.toml>",
        )?,
    };
    let mut basin = space
        .metrics
        .basin
        .clone()
        .unwrap_or(magswarm::sweep::design::BasinSpec {
            cells: (16, 11),
            duration: None,
            tolerance: None,
            population: 0,
        });
    if let Some(r) = &args.basin_resolution {
        basin.cells = parse_resolution(r)?;
    }
    let base: toml::Table = scene_text.parse()?;
    Ok((scene, base, space, basin))
}

/// The point metrics of `designs` one design at a time, then all as one batch (the designs in
/// parallel on the CPU cores), in the same run: the designs with a convergence point and both
/// times, s.
fn time_point_metrics(
    eval: &magswarm::sweep::metrics::Evaluator<'_>,
    designs: &[(usize, Vec<f64>)],
) -> anyhow::Result<(Vec<Vec<f64>>, f64, f64)> {
    use magswarm::sweep::Status;
    let t0 = Instant::now();
    let mut with_cp = Vec::new();
    for (i, values) in designs {
        if eval.evaluate(*i, values)?.status == Status::Ok {
            with_cp.push(values.clone());
        }
    }
    let point_single_s = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let batched_rows = eval.evaluate_batch(designs)?;
    let point_batch_s = t0.elapsed().as_secs_f64();
    let batched_ok = batched_rows
        .iter()
        .filter(|r| r.status == Status::Ok)
        .count();
    if batched_ok != with_cp.len() {
        bail!(
            "bench sweep: the batched point metrics found {batched_ok} designs with a convergence point, one at a time {}",
            with_cp.len()
        );
    }
    Ok((with_cp, point_single_s, point_batch_s))
}

/// The basins of the first `--basin-designs` designs with a convergence point, timed by the
/// basin command's path, as batches of one and as one batch: the JSON entry and the line.
fn time_basins(
    args: &BenchSweepArgs,
    space: &magswarm::sweep::DesignSpace,
    base: &toml::Table,
    basin: &magswarm::sweep::design::BasinSpec,
    with_cp: &[Vec<f64>],
) -> anyhow::Result<(serde_json::Value, String)> {
    use magswarm::sweep::metrics::Evaluator;
    let mut bspace = space.clone();
    bspace.metrics.basin = Some(basin.clone());
    let n = args.basin_designs.min(with_cp.len());
    let engines = crate::cli::swarm_engines(args.backend)?;
    let engine_name = engines.effective().backend_name().to_string();
    let beval = Evaluator::new(&bspace, base, &engines);
    let chosen: Vec<(usize, Vec<f64>)> = with_cp.iter().take(n).cloned().enumerate().collect();
    let inputs: Vec<_> = chosen
        .iter()
        .map(|(i, v)| beval.basin_input(*i, v))
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .flatten()
        .collect();
    let t1 = Instant::now();
    let mut command_converged = Vec::new();
    let mut one_rows = Vec::new();
    let (mut command_s, mut one_s) = (f64::NAN, f64::NAN);
    if !args.batched_only {
        for b in &inputs {
            let j = b.job();
            let run = magswarm::engine::run_basin(
                &engines,
                j.actuator,
                j.spec,
                j.proto,
                j.cells,
                &mut |_, _| {},
            )?;
            command_converged.push(run.outcome.converged);
        }
        command_s = t1.elapsed().as_secs_f64();
        let t1 = Instant::now();
        for (i, v) in &chosen {
            one_rows.push(beval.evaluate(*i, v)?);
        }
        one_s = t1.elapsed().as_secs_f64();
    }
    let t1 = Instant::now();
    let batch_rows = beval.evaluate_batch(&chosen)?;
    let batch_s = t1.elapsed().as_secs_f64();
    // A design's row does not depend on its batch: checked here on every run.
    let same = one_rows
        .iter()
        .zip(&batch_rows)
        .all(|(a, b)| format!("{:?}", a.values) == format!("{:?}", b.values));
    let column = |rows: &[magswarm::sweep::metrics::Row], name: &str| -> Vec<f64> {
        let k = magswarm::sweep::metrics::value_columns(&bspace)
            .iter()
            .position(|c| c == name)
            .expect("a basin column");
        rows.iter()
            .map(|r| r.values[k].unwrap_or(f64::NAN))
            .collect()
    };
    let batch_converged = column(&batch_rows, "basin_converged");
    let cells = column(&batch_rows, "basin_cells");
    let max_cell_difference = command_converged
        .iter()
        .zip(&batch_converged)
        .zip(&cells)
        .map(|((a, b), c)| (*a as f64 - b).abs() / c)
        .fold(0.0, f64::max);
    let per_s = |s: f64| n as f64 / s;
    let nan_null = |x: f64| {
        if x.is_finite() {
            serde_json::json!(x)
        } else {
            serde_json::Value::Null
        }
    };
    let json = serde_json::json!({
        "designs": n,
        "cells": [basin.cells.0, basin.cells.1],
        "engine": engine_name,
        "field_evaluation_batched": if engines.batches() { "interpolated over each design's own workspace tiles (direct at every robot where a design has no tiling), many steps per dispatch for all designs" } else { "as the basin command (CPU: designs one after another)" },
        "basin_command_path": { "seconds": nan_null(command_s), "designs_per_s": nan_null(per_s(command_s)) },
        "batches_of_one": { "seconds": nan_null(one_s), "designs_per_s": nan_null(per_s(one_s)) },
        "batched": { "seconds": batch_s, "designs_per_s": per_s(batch_s) },
        "batched_over_basin_command": nan_null(command_s / batch_s),
        "batched_over_batches_of_one": nan_null(one_s / batch_s),
        "rows_independent_of_batch": if args.batched_only { serde_json::Value::Null } else { serde_json::json!(same) },
        "max_converged_fraction_difference_vs_basin_command": if args.batched_only { serde_json::Value::Null } else { serde_json::json!(max_cell_difference) },
    });
    let line = format!(
        "bench sweep: basin {}x{} cells, {n} designs on {engine_name}: batched {:.3} designs/s, \
         batches of one {:.3}, the basin command's path {:.3} (batched {:.2}x that); rows \
         independent of the batch: {same}; converged fraction within {:.4} of the basin command",
        basin.cells.0,
        basin.cells.1,
        per_s(batch_s),
        per_s(one_s),
        per_s(command_s),
        command_s / batch_s,
        max_cell_difference
    );
    Ok((json, line))
}

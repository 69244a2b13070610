//! `magswarm basin`: the convergence basin of the workspace (Fig. 4, 15): one robot per grid
//! cell, run for a fixed time; per cell whether it converged, when, and where it ended.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::bail;
use clap::Args;
use glam::DVec3;

use magswarm::engine::run_basin;
use magswarm::figures::basin_figure;
use magswarm::output::exr_map::{write_exr_with, ExrLayer, ExrOptions, RowSource};
use magswarm::output::write_atomic;
use magswarm::swarm::basin::BasinCells;

use super::args::load_swarm;
use super::args::parse_resolution;
use super::progress::Progress;

/// Arguments of `magswarm basin`.
#[derive(Debug, Args)]
pub struct BasinArgs {
    /// Scene file with `[workspace]` and a `[[robots]]` entry (its robot is used, its
    /// positions are not); the embedded default if omitted.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Cells `WxH` over the workspace's bounding rectangle (pixel centres).
    #[arg(long, default_value = "64x64")]
    pub resolution: String,
    /// Simulated time per robot, s (default: `simulation.duration`).
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Convergence radius, m (default: `simulation.tolerance`).
    #[arg(long, allow_negative_numbers = true)]
    pub tolerance: Option<f64>,
    /// Which `[[robots]]` entry gives the robot (0-based).
    #[arg(long, default_value_t = 0)]
    pub population: usize,
    /// The engine.
    #[command(flatten)]
    pub engine: super::args::SwarmEngineArgs,
    /// The output folder and the figures' formats.
    #[command(flatten)]
    pub output: super::args::OutputArgs,
}

struct Rows<'a> {
    nu: usize,
    nv: usize,
    data: &'a [[f32; 5]],
    row: Vec<f32>,
}

impl RowSource for Rows<'_> {
    fn row(&mut self, _layer: usize, y: usize) -> std::io::Result<&[f32]> {
        let j = self.nv - 1 - y; // line 0 is the top (largest v)
        self.row.clear();
        for i in 0..self.nu {
            self.row.extend_from_slice(&self.data[j * self.nu + i]);
        }
        Ok(&self.row)
    }
}

/// Runs `magswarm basin`.
pub fn run(args: &BasinArgs) -> anyhow::Result<()> {
    let t_start = Instant::now();
    let (scene, mut spec) = load_swarm(args.scene.as_deref(), args.duration)?;
    if let Some(t) = args.tolerance {
        if !(t.is_finite() && t > 0.0) {
            bail!("--tolerance must be a positive distance in metres, got {t}");
        }
        spec.simulation.tolerance = t;
    }
    let (nu, nv) = parse_resolution(&args.resolution)?;
    if nu * nv > 16_000_000 {
        bail!("--resolution {nu}x{nv} is over 16 million cells");
    }
    let Some(proto) = spec.populations.get(args.population) else {
        bail!(
            "--population {}: the scene has {} `[[robots]]` entries",
            args.population,
            spec.populations.len()
        );
    };
    let actuator = &scene.actuator;
    let ws = spec.workspace.clone();
    // One robot per cell whose centre is a valid start.
    let cells = BasinCells::new(&ws, actuator, proto.radius, nu, nv);
    if cells.starts.is_empty() {
        bail!("no cell of the {nu}x{nv} grid is a valid start inside the workspace");
    }
    let grid = cells.grid;
    let engines = args.engine.engines()?;
    let mut staged = super::staged_out(&args.output.out, &super::scene_inputs(&args.scene))?;
    let sim = spec.simulation;
    let steps = sim.steps();
    let mut progress = Progress::new("basin");
    let t_run = Instant::now();
    let run = run_basin(&engines, actuator, &spec, proto, &cells, &mut |d, t| {
        progress.update(d, t)
    })?;
    let run_s = t_run.elapsed().as_secs_f64();
    if let Some(n) = &run.note {
        log::info!("{n}");
    }
    let field_evaluation = run.field_evaluation.clone();
    eprintln!("basin: field {field_evaluation}");
    let cp = run.cp;
    let cp_uv = cp.map(|c| c.plane_coords);
    let outcome = run.outcome;
    let (data, tmap) = (&outcome.data, &outcome.t_converge);
    let (n_conv, n_valid) = (outcome.converged, outcome.valid);
    let whole = outcome.whole();
    let t_fig = Instant::now();
    let fig = basin_figure(
        tmap,
        &grid,
        &ws,
        cp_uv,
        &format!(
            "Convergence basin: {} of {} cells within {:.0} um in {:.1} s",
            n_conv,
            n_valid,
            sim.tolerance * 1e6,
            steps as f64 * sim.dt
        ),
    );
    super::figure_out::write_figure(&mut staged, "basin", &fig, &args.output.format)?;
    let fig_s = t_fig.elapsed().as_secs_f64();
    write_basin_exr(&mut staged, &ws, &grid, data)?;
    let summary = basin_summary(&ws, &cells, &outcome, cp.as_ref(), &sim, proto);
    super::write_json(&mut staged, "summary.json", &summary)?;
    let manifest = super::manifest(
        &scene,
        engines.effective(),
        serde_json::json!({
            "field_evaluation": field_evaluation,
            "files": staged.names().iter().chain(["manifest.json".to_string()].iter()).collect::<Vec<_>>(),
            "timings_s": { "simulate": run_s, "figure": fig_s, "total": t_start.elapsed().as_secs_f64() },
        }),
    );
    super::finish_run(staged, &manifest)?;
    eprintln!(
        "basin: {n_conv} of {n_valid} cells converged ({:.1} %){} in {run_s:.1} s on {} -> {}",
        100.0 * n_conv as f64 / n_valid as f64,
        if whole { ", the whole workspace" } else { "" },
        engines.effective().backend_name(),
        args.output.out.display()
    );
    Ok(())
}

/// `basin.exr`: per cell whether it converged, when, and where its robot ended, with the
/// plane's pose and the units as attributes.
fn write_basin_exr(
    staged: &mut magswarm::output::staged::StagedDir,
    ws: &magswarm::swarm::model::Workspace,
    grid: &magswarm::grid::PlaneGrid,
    data: &[[f32; 5]],
) -> anyhow::Result<()> {
    let (nu, nv) = (grid.nu, grid.nv);
    let channels: Vec<String> = ["converged", "t_converge", "x_final", "y_final", "z_final"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let v3 = |v: DVec3| format!("[{:e}, {:e}, {:e}]", v.x, v.y, v.z);
    let layer = ExrLayer {
        name: "basin".into(),
        attributes: vec![
            ("magswarm_version".into(), env!("CARGO_PKG_VERSION").into()),
            ("plane_origin_m".into(), v3(ws.plane.origin)),
            ("plane_u_axis".into(), v3(ws.plane.u)),
            ("plane_v_axis".into(), v3(ws.plane.v)),
            ("u_range_m".into(), format!("{:?}", grid.u_range)),
            ("v_range_m".into(), format!("{:?}", grid.v_range)),
            (
                "sampling".into(),
                "pixel centres; line 0 is the largest v".into(),
            ),
            (
                "units".into(),
                "converged: 0/1 (NaN outside the workspace), t_converge: s (NaN never), \
                 x/y/z_final: m, actuator frame"
                    .into(),
            ),
        ],
    };
    let exr_path = staged.file("basin.exr");
    write_atomic(&exr_path, |w| {
        let mut buf = std::io::Cursor::new(Vec::new());
        let mut rows = Rows {
            nu,
            nv,
            data,
            row: Vec::new(),
        };
        let options = ExrOptions::default();
        write_exr_with(&mut buf, nu, nv, &channels, &[layer], &mut rows, options)?;
        w.write_all(buf.get_ref())
    })?;
    Ok(())
}

/// `summary.json`: the cells, how many converged, the basin's area and its largest disc.
fn basin_summary(
    ws: &magswarm::swarm::model::Workspace,
    cells: &BasinCells,
    outcome: &magswarm::swarm::basin::BasinOutcome,
    cp: Option<&magswarm::analysis::convergence::ConvergencePoint>,
    sim: &magswarm::swarm::model::Simulation,
    proto: &magswarm::swarm::model::Population,
) -> serde_json::Value {
    let (nu, nv) = (cells.grid.nu, cells.grid.nv);
    let (n_conv, n_valid) = (outcome.converged, outcome.valid);
    let cell_area = cells.cell_area();
    let disc = outcome.disc_radius;
    let whole = outcome.whole();
    let cp_uv = cp.map(|c| c.plane_coords);
    let steps = sim.steps();
    serde_json::json!({
        "cells": [nu, nv],
        "cells_in_workspace": n_valid,
        "cells_converged": n_conv,
        "cell_area_m2": cell_area,
        "basin_area_m2": n_conv as f64 * cell_area,
        "workspace_area_m2": ws.boundary.area(),
        "fraction_of_workspace_cells": n_conv as f64 / n_valid as f64,
        "whole_workspace_converges": whole,
        "largest_converging_disc_radius_m": disc.map(|r| if r.is_finite() { Some(r) } else { None }),
        "note_disc": "distance from the convergence point to the nearest workspace cell centre that did not converge; null when every cell converged",
        "convergence_point_m": cp.map(|c| c.position.to_array()),
        "convergence_point_plane_m": cp_uv,
        "tolerance_m": sim.tolerance,
        "duration_s": steps as f64 * sim.dt,
        "dt_s": sim.dt,
        "robot": { "name": proto.name, "radius_m": proto.radius, "density_kg_m3": proto.density, "model": format!("{:?}", proto.model) },
    })
}

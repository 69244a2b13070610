//! `magswarm basin`: the convergence basin of the workspace (Fig. 4, 15): one robot per grid
//! cell, run for a fixed time; per cell whether it converged, when, and where it ended.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;
use glam::DVec3;

use magswarm::figures::{basin_figure, workspace_grid};
use magswarm::output::exr_map::{write_exr, ExrLayer, RowSource};
use magswarm::output::write_atomic;
use magswarm::swarm::model::Population;
use magswarm::swarm::run::{to_actuator, workspace_convergence_point, SwarmSetup};
use magswarm::swarm_sim::simulate;

use super::backend::Backend;
use super::bench::parse_resolution;
use super::progress::Progress;
use super::swarm::{apply_duration, swarm_spec, Engines};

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
    /// Engine.
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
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
    let scene = super::load_scene(args.scene.as_deref())?;
    let mut spec = swarm_spec(&scene)?;
    apply_duration(&mut spec, args.duration)?;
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
    let mut grid = workspace_grid(&ws, 2);
    grid.nu = nu;
    grid.nv = nv;
    // One robot per cell whose centre is a valid start.
    let mut cells = Vec::new();
    let mut starts = Vec::new();
    for j in 0..nv {
        for i in 0..nu {
            let [u, v] = grid.coords(i, j);
            let p = ws.from_plane(DVec3::new(u, v, 0.0));
            if magswarm::scene::start_problem(p, proto.radius, &ws, actuator).is_none() {
                cells.push(j * nu + i);
                starts.push(p);
            }
        }
    }
    if starts.is_empty() {
        bail!("no cell of the {nu}x{nv} grid is a valid start inside the workspace");
    }
    let pop = Population {
        starts,
        ..proto.clone()
    };
    let cp = workspace_convergence_point(actuator, &ws);
    let setup =
        SwarmSetup::with_populations(&spec, std::slice::from_ref(&pop), cp.map(|c| c.position));
    let engines = Engines::new(args.backend, setup.initial.len())?;
    let mut staged = super::staged_out(&args.out, &super::scene_inputs(&args.scene))?;
    let sim = spec.simulation;
    let steps = sim.steps();
    let mut engine = engines.swarm_engine(actuator, &setup)?;
    let field_evaluation = engine.field_evaluation();
    eprintln!("basin: field {field_evaluation}");
    let mut progress = Progress::new("basin");
    let t_run = Instant::now();
    // Batches of 1 % of the run, for progress; no frames are read back.
    let every = (steps / 100).max(1);
    let last = simulate(
        &mut engine,
        actuator,
        &setup,
        steps,
        every,
        None,
        &mut |d, t| progress.update(d, t),
    )?;
    let run_s = t_run.elapsed().as_secs_f64();

    // Per cell: converged, t_converge, final position.
    let nan = f32::NAN;
    let mut data = vec![[nan; 5]; nu * nv];
    let mut tmap = vec![f64::NAN; nu * nv];
    let mut valid = vec![false; nu * nv];
    for (k, s) in cells.iter().zip(&last) {
        let (p, _) = to_actuator(&ws, s);
        let conv = s.t_enter >= 0.0;
        data[*k] = [
            conv as u8 as f32,
            if conv { s.t_enter as f32 } else { nan },
            p.x as f32,
            p.y as f32,
            p.z as f32,
        ];
        valid[*k] = true;
        if conv {
            tmap[*k] = s.t_enter;
        }
    }
    let cell_area = (grid.u_range[1] - grid.u_range[0]) / nu as f64
        * (grid.v_range[1] - grid.v_range[0])
        / nv as f64;
    let n_conv = tmap.iter().filter(|t| t.is_finite()).count();
    let n_valid = cells.len();
    // Largest disc around the point that converges entirely: the distance to the nearest
    // valid cell centre that did not converge (None: every cell converged).
    let cp_uv = cp.map(|c| c.plane_coords);
    let disc = cp_uv.map(|c| {
        let mut r = f64::INFINITY;
        for j in 0..nv {
            for i in 0..nu {
                let k = j * nu + i;
                if valid[k] && !tmap[k].is_finite() {
                    let [u, v] = grid.coords(i, j);
                    r = r.min((u - c[0]).hypot(v - c[1]));
                }
            }
        }
        r
    });
    let whole = n_conv == n_valid;
    let canvas = basin_figure(
        &tmap,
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
    let png = canvas.png_bytes().context("cannot encode the PNG")?;
    write_atomic(&staged.file("basin.png"), |w| w.write_all(&png))?;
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
            data: &data,
            row: Vec::new(),
        };
        write_exr(&mut buf, nu, nv, &channels, &[layer], &mut rows)?;
        w.write_all(buf.get_ref())
    })?;
    let summary = serde_json::json!({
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
        "robot": { "name": pop.name, "radius_m": pop.radius, "density_kg_m3": pop.density, "model": format!("{:?}", pop.model) },
    });
    super::write_json(&mut staged, "summary.json", &summary)?;
    let manifest = super::manifest(
        &scene,
        engines.effective(),
        serde_json::json!({
            "field_evaluation": field_evaluation,
            "files": staged.names().iter().chain(["manifest.json".to_string()].iter()).collect::<Vec<_>>(),
            "timings_s": { "simulate": run_s, "total": t_start.elapsed().as_secs_f64() },
        }),
    );
    staged.write_manifest(&manifest)?;
    super::commit(staged)?;
    eprintln!(
        "basin: {n_conv} of {n_valid} cells converged ({:.1} %){} in {run_s:.1} s on {} -> {}",
        100.0 * n_conv as f64 / n_valid as f64,
        if whole { ", the whole workspace" } else { "" },
        engines.effective().backend_name(),
        args.out.display()
    );
    Ok(())
}

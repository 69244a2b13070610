//! `magswarm steer`: a robot steered along the scene's path by the moving actuator (the
//! paper's section 4, Fig. 15-19), open or closed loop, or an actuator schedule replayed;
//! one or many independent worlds.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use super::choices::{choice, Backend};
use magswarm::steer::schedule::Schedule;

use super::steer_run::{run_scene, SteerOptions};

/// Arguments of `magswarm steer`.
#[derive(Debug, Args)]
pub struct SteerArgs {
    /// Scene file (TOML) with `[workspace]`, `[[robots]]` and usually `[steering]`/`[frames]`.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Replay an actuator schedule instead of the controller: CSV `t,dx,dy,dz` (s, m), the
    /// actuator translated by (dx, dy, dz) from its scene pose, linear between rows.
    #[arg(long)]
    pub schedule: Option<PathBuf>,
    /// With `--law track`: the tracking law's speed along the path, m/s (instead of
    /// `steering.speed`; a scene without one takes the law's default gains).
    #[arg(long)]
    pub speed: Option<f64>,
    /// Leave out the scene's perturbation magnets and workspace motion (the undisturbed twin
    /// of a run: the same seed, so the same noise).
    #[arg(long)]
    pub no_disturbances: bool,
    /// Open loop with `law = "track"`: also write the plan (the effector's trajectory) to this
    /// CSV, in the `--schedule` format (the output folder gets it as plan.csv too).
    #[arg(long)]
    pub plan_out: Option<PathBuf>,
    /// Length of a replay, s (default: the schedule's last time).
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Independent worlds (each its own sensor noise, arm error and start).
    #[arg(long, default_value_t = 1)]
    pub robots: usize,
    /// Worlds whose paths are written to path.csv and drawn.
    #[arg(long, default_value_t = 8)]
    pub record: usize,
    /// First run the convergence-point calibration of section 4.1 (eq. 14) and steer with
    /// the measured eff_x_cp.
    #[arg(long)]
    pub calibrate_cp: bool,
    /// Measure the workspace's markers only once, at the start (no compensation of workspace
    /// motion, eq. 16), whatever `steering.compensate` says.
    #[arg(long)]
    pub no_compensate: bool,
    /// Closed loop: the controller's law instead of `steering.law` (`paper`: the convergence
    /// point on the goal; `lead`: plus kp times the observed error, kp = 1; `track`: the
    /// scene's tracking law, which needs its `steering.speed`).
    #[arg(long)]
    pub law: Option<String>,
    /// Engine of the worlds' physics: `gpu` (float32, one swarm of every world's robot),
    /// `cpu` (f64, one world per core), or `auto` (a GPU from 256 worlds on).
    #[arg(long, value_parser = choice::<Backend>(), default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// Skip the check of the outputs' estimated size against the free disk space.
    #[arg(long)]
    pub no_disk_check: bool,
    /// The output folder and the figures' formats.
    #[command(flatten)]
    pub output: super::args::OutputArgs,
}

/// Runs `steer`.
pub fn run(args: &SteerArgs) -> anyhow::Result<()> {
    let scene = super::load_scene(args.scene.as_deref())?;
    let schedule = match &args.schedule {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read --schedule {}", p.display()))?;
            Some(Schedule::parse(&text, &p.display().to_string())?)
        }
        None => None,
    };
    let opts = SteerOptions {
        schedule,
        duration: args.duration,
        robots: args.robots,
        record: args.record,
        calibrate_cp: args.calibrate_cp,
        no_compensate: args.no_compensate,
        law: args.law.clone(),
        speed: args.speed,
        no_disturbances: args.no_disturbances,
        plan_out: args.plan_out.clone(),
        backend: args.backend,
        format: args.output.format.clone(),
        no_disk_check: args.no_disk_check,
    };
    let mut inputs = super::scene_inputs(&args.scene);
    if let Some(p) = &args.schedule {
        inputs.push(p.as_path());
    }
    let report = run_scene(&scene, &inputs, &opts, &args.output.out)?;
    eprintln!("steer: {report} -> {}", args.output.out.display());
    Ok(())
}

//! `magswarm eval`: the field and Jacobian of a scene's magnets at the points of a CSV file.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::{Args, ValueEnum};

use magswarm::eval::{eval_points_cpu, report};
use magswarm::io::points_csv::read_points;
use magswarm::output::field_csv::write_field_csv;
use magswarm::output::write_atomic;

/// Which engine evaluates the field.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum Backend {
    /// The f64 CPU reference, on all cores.
    Cpu,
}

/// Arguments of `magswarm eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Scene file (TOML); the embedded default actuator if omitted.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Points to evaluate: CSV with header `x,y,z`, metres, actuator frame.
    #[arg(long)]
    pub points: PathBuf,
    /// Output CSV: x,y,z,bx,by,bz,jxx..jzz (tesla, T/m; jik = dB_i/dx_k).
    #[arg(long)]
    pub out: PathBuf,
    /// Evaluation engine.
    #[arg(long, value_enum, default_value_t = Backend::Cpu)]
    pub backend: Backend,
}

/// Runs `eval`.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let scene = super::load_scene(args.scene.as_deref())?;
    let points = read_points(&args.points).context("nothing was written")?;
    let t0 = Instant::now();
    let samples = eval_points_cpu(&scene.actuator, &points);
    let elapsed = t0.elapsed();
    let r = report(&scene.actuator, &points, &samples);
    if r.singular > 0 {
        eprintln!(
            "warning: {} point(s) lie exactly on a magnet edge or corner, where the field is \
             infinite; their values are NaN",
            r.singular
        );
    }
    if r.inside > 0 {
        eprintln!(
            "note: {} point(s) lie inside a magnet; B there includes the polarization J",
            r.inside
        );
    }
    write_atomic(&args.out, |w| write_field_csv(w, &points, &samples))?;
    eprintln!(
        "evaluated {} point(s) of {} magnet(s) on the cpu (f64) in {:.3} s -> {}",
        points.len(),
        scene.actuator.magnets.len(),
        elapsed.as_secs_f64(),
        args.out.display()
    );
    Ok(())
}

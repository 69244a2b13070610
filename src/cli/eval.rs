//! `magswarm eval`: the field and Jacobian of a scene's magnets at the points of a CSV file.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;

use magswarm::eval::report;
use magswarm::io::points_csv::read_points;
use magswarm::output::atomic::replaces_a_file;
use magswarm::output::field_csv::write_field_csv;
use magswarm::output::{ensure_not_an_input, write_atomic};

use super::choices::{choice, Backend};
use magswarm::engine::FieldEngine;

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
    /// Evaluation engine: the f64 reference by default (eval is the reference tool); `gpu` and
    /// `auto` use the float32 GPU kernel.
    #[arg(long, value_parser = choice::<Backend>(), default_value_t = Backend::Cpu)]
    pub backend: Backend,
}

/// Runs `eval`.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let scene = super::load_scene(args.scene.as_deref())?;
    let mut inputs = super::scene_inputs(&args.scene);
    inputs.push(&args.points);
    ensure_not_an_input(&args.out, &inputs).context("--out")?;
    let points = read_points(&args.points).context("nothing was written")?;
    let engine = super::engine(args.backend)?;
    let t0 = Instant::now();
    let samples = FieldEngine::new(&engine)?.eval_points(&scene.actuator, &points)?;
    let elapsed = t0.elapsed();
    let r = report(&scene.actuator, &points, &samples);
    if r.singular > 0 {
        eprintln!(
            "warning: {} point(s) lie exactly on a magnet edge or corner, where the field is \
             infinite; their values are NaN",
            r.singular
        );
    }
    if r.non_finite > 0 {
        eprintln!(
            "warning: {} point(s) off the magnets' edges have a non-finite result (an overflow: \
             check the scene's magnitudes); their values are NaN or infinite",
            r.non_finite
        );
    }
    if r.inside > 0 {
        log::info!(
            "{} point(s) lie inside a magnet; B there includes the polarization J",
            r.inside
        );
    }
    let replacing = replaces_a_file(&args.out);
    write_atomic(&args.out, |w| write_field_csv(w, &points, &samples)).context("--out")?;
    if replacing {
        log::info!("replaced the existing file {}", args.out.display());
    }
    eprintln!(
        "evaluated {} point(s) of {} magnet(s) on {} ({}) in {:.3} s -> {}",
        points.len(),
        scene.actuator.magnets.len(),
        engine.adapter(),
        engine.precision(),
        elapsed.as_secs_f64(),
        args.out.display()
    );
    Ok(())
}

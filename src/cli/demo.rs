//! `magswarm demo`: the paper's field figures (Fig. 2-4) from the scenes under `scenes/`
//! (embedded), written as PNG and/or SVG (`--format`) with a manifest.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;

use magswarm::figures::{
    convergence_point, field_magnitude_figure, force_figure, system_vectors_figure,
};
use magswarm::physics::MagnetizationModel;
use magswarm::plot::{Figure, Scale};
use magswarm::scene::{Scene, PAPER_SCENE_TOML};

use super::choices::{choice, Backend};
use magswarm::engine::FieldEngine;

/// Fig. 2(a): system 1 alone.
pub const SYSTEM1_TOML: &str = include_str!("../../scenes/fig2a_system1.toml");
/// Fig. 2(b): system 2 alone.
pub const SYSTEM2_TOML: &str = include_str!("../../scenes/fig2b_system2.toml");

/// Arguments of `magswarm demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder (created if missing).
    #[arg(long, default_value = "demo")]
    pub out: PathBuf,
    /// Evaluation engine for the maps.
    #[arg(long, value_parser = choice::<Backend>(), default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// Instead of the field figures: the steering experiments of Fig. 15-19 (the scenes
    /// scenes/steer_*.toml, embedded), each into OUT/<scene name>/ as `magswarm steer` writes.
    #[arg(long)]
    pub steering: bool,
    /// Figure formats, comma-separated: png, svg (text as text, for papers) or png,svg.
    #[arg(long, default_value = "png")]
    pub format: super::figure_out::Formats,
}

/// The steering experiments: (scene name, TOML, worlds, no compensation).
pub const STEERING_SCENES: [(&str, &str, usize, bool); 10] = [
    (
        "steer_fig15_release",
        include_str!("../../scenes/steer_fig15_release.toml"),
        1,
        false,
    ),
    (
        "steer_fig16_rectangle",
        include_str!("../../scenes/steer_fig16_rectangle.toml"),
        1,
        false,
    ),
    (
        "steer_fig16_spiral",
        include_str!("../../scenes/steer_fig16_spiral.toml"),
        1,
        false,
    ),
    (
        "steer_fig17_rectangle",
        include_str!("../../scenes/steer_fig17_rectangle.toml"),
        1,
        false,
    ),
    (
        "steer_fig17_rectangle_uncompensated",
        include_str!("../../scenes/steer_fig17_rectangle.toml"),
        1,
        true,
    ),
    (
        "steer_fig17_spiral",
        include_str!("../../scenes/steer_fig17_spiral.toml"),
        1,
        false,
    ),
    (
        "steer_fig18_closed_loop",
        include_str!("../../scenes/steer_fig18_closed_loop.toml"),
        3,
        false,
    ),
    (
        "steer_fig19_bristles",
        include_str!("../../scenes/steer_fig19_bristles.toml"),
        1,
        false,
    ),
    (
        "steer_track_closed",
        include_str!("../../scenes/steer_track_closed.toml"),
        1,
        false,
    ),
    (
        "steer_track_open",
        include_str!("../../scenes/steer_track_open.toml"),
        1,
        false,
    ),
];

/// `demo --steering`: every steering experiment into its own folder under `out`.
fn run_steering(
    out: &std::path::Path,
    backend: Backend,
    format: &super::figure_out::Formats,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    for (name, text, robots, no_compensate) in STEERING_SCENES {
        let scene = Scene::from_toml_str(text, &format!("scenes/{name}.toml"))?;
        let opts = super::steer_run::SteerOptions {
            robots,
            record: robots,
            no_compensate,
            backend,
            format: format.clone(),
            ..Default::default()
        };
        let dir = out.join(name);
        let report = super::steer_run::run_scene(&scene, &[], &opts, &dir)?;
        eprintln!("demo --steering: {name}: {report} -> {}", dir.display());
    }
    Ok(())
}

/// Runs `demo`.
pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    if args.steering {
        return run_steering(&args.out, args.backend, &args.format);
    }
    let t0 = Instant::now();
    let s1 = Scene::from_toml_str(SYSTEM1_TOML, "scenes/fig2a_system1.toml")?;
    let s2 = Scene::from_toml_str(SYSTEM2_TOML, "scenes/fig2b_system2.toml")?;
    // The paper's figures are of the paper's actuator (not the optimised default).
    let full = Scene::from_toml_str(PAPER_SCENE_TOML, "scenes/paper_actuator.toml")?;
    let engine = super::engine(args.backend)?;
    let mut staged = super::staged_out(&args.out, &[])?;
    let cp =
        convergence_point(&full.actuator).context("the paper actuator has no convergence point")?;
    let field = FieldEngine::new(&engine)?;
    let figures = paper_figures(&field, [&s1, &s2, &full], &cp)?;
    let (radius, c) = (FIG4_RADIUS, cp.position);
    let t_eval = t0.elapsed().as_secs_f64();
    let mut names = Vec::new();
    let mut render = serde_json::Map::new();
    for (stem, fig) in &figures {
        let w = super::figure_out::write_figure(&mut staged, stem, fig, &args.format)?;
        render.insert(stem.to_string(), w.seconds.into());
        names.extend(w.files);
    }
    let manifest = serde_json::json!({
        "magswarm_version": env!("CARGO_PKG_VERSION"),
        "command": std::env::args().collect::<Vec<_>>(),
        "scenes": ["scenes/fig2a_system1.toml", "scenes/fig2b_system2.toml", "scenes/paper_actuator.toml"],
        "backend": engine.backend_name(),
        "adapter": engine.adapter(),
        "precision": engine.precision(),
        "convergence_point_m": c.to_array(),
        "convergence_point_b_t": cp.b_magnitude,
        "robot_for_fig4": { "radius_m": radius, "ms_a_per_m": 1.0e6, "model": "saturated, aligned" },
        "files": names,
        "timings_s": {
            "total": t0.elapsed().as_secs_f64(),
            "evaluation": t_eval,
            "figures": render,
        },
    });
    let files = super::finish_run(staged, &manifest)?;
    eprintln!(
        "demo: {} figures on {} ({}) in {:.2} s -> {}",
        figures.len(),
        engine.adapter(),
        engine.precision(),
        t0.elapsed().as_secs_f64(),
        args.out.display()
    );
    let _ = files;
    Ok(())
}

/// The robot of Fig. 4: the paper's 250 um sphere, m.
const FIG4_RADIUS: f64 = 250e-6;

/// Fig. 2(a)-(d), 3 and 4 of the paper: `[system 1, system 2, the actuator]` and the
/// actuator's convergence point.
fn paper_figures(
    field: &FieldEngine<'_>,
    [s1, s2, full]: [&Scene; 3],
    cp: &magswarm::analysis::convergence::ConvergencePoint,
) -> anyhow::Result<Vec<(&'static str, Figure)>> {
    let c = cp.position;
    let wide = ([-0.06, 0.06], [-0.02, 0.10]);
    let mark = Some((c, cp.b_magnitude));
    let mut figures: Vec<(&str, Figure)> = Vec::new();
    let overviews = [
        (
            "fig2a_system1",
            s1,
            "Fig. 2(a): |B| of system 1, xz-plane y = 0",
            None,
        ),
        (
            "fig2b_system2",
            s2,
            "Fig. 2(b): |B| of system 2, xz-plane y = 0",
            None,
        ),
        (
            "fig2c_actuator",
            full,
            "Fig. 2(c): |B| of the four-magnet actuator, y = 0",
            mark,
        ),
    ];
    for (name, scene, title, marked) in overviews {
        let a = &scene.actuator;
        let evaluator = &mut field.small_evaluator(a)?;
        let figure = field_magnitude_figure(
            evaluator,
            a,
            title,
            wide.0,
            wide.1,
            Scale::Log10,
            marked,
            false,
        )?;
        figures.push((name, figure));
    }
    figures.push((
        "fig2d_convergence_zoom",
        field_magnitude_figure(
            &mut field.small_evaluator(&full.actuator)?,
            &full.actuator,
            &format!(
                "Fig. 2(d): |B| near the convergence point, z = {:.2} cm",
                c.z * 100.0
            ),
            [c.x - 0.015, c.x + 0.015],
            [c.z - 0.015, c.z + 0.015],
            Scale::Linear,
            mark,
            true,
        )?,
    ));
    figures.push((
        "fig3_system_vectors",
        system_vectors_figure(&s1.actuator, &s2.actuator, c),
    ));
    let radius = FIG4_RADIUS;
    let volume = 4.0 / 3.0 * std::f64::consts::PI * radius * radius * radius;
    let model = MagnetizationModel::SaturatedAligned { ms: 1.0e6 };
    figures.push((
        "fig4_force",
        force_figure(
            &mut field.small_evaluator(&full.actuator)?,
            &full.actuator,
            volume,
            model,
            c,
            radius,
        )?,
    ));
    Ok(figures)
}

//! `magswarm bench swarm`: robot steps per second of the swarm integrator, beside the field
//! bench in the same process, and `--breakdown` dispatch by dispatch.

use std::time::Instant;

use anyhow::bail;
use clap::Args;

use magswarm::engine::bench::{measure_field, BenchPoints};
use magswarm::gpu::field::Output;
use magswarm::gpu::swarm::StepProfile;
use magswarm::grid::bench_plane;

use crate::cli::args::parse_resolution;
use crate::cli::choices::{choice, Backend};

use super::{all_threads, check_min_time};

/// Arguments of `magswarm bench swarm`.
#[derive(Debug, Args)]
pub struct BenchSwarmArgs {
    /// Scene file with `[workspace]` and `[[robots]]` (the first population's robot is used);
    /// the embedded default if omitted.
    #[arg(long)]
    pub scene: Option<std::path::PathBuf>,
    /// Robots, placed uniformly at random in the workspace.
    #[arg(long, default_value_t = 100_000)]
    pub robots: usize,
    /// Steps per timed run.
    #[arg(long, default_value_t = 20)]
    pub steps: u64,
    /// Engine.
    #[arg(long, value_parser = choice::<Backend>(), default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// Minimum measured time, seconds (at least 3 runs).
    #[arg(long, default_value_t = 2.0)]
    pub min_time: f64,
    /// Also run the field bench (this resolution, `WxH`) in the same process and report the
    /// ratio; `none` to skip.
    #[arg(long, default_value = "1024x1024")]
    pub field_resolution: String,
    /// How the GPU evaluates the field at the robots (overrides the scene's
    /// `simulation.field`): `auto`, `interpolated` (over workspace tiles) or `direct`.
    #[arg(long)]
    pub field: Option<String>,
    /// Steps per GPU dispatch where the field is evaluated directly at every robot (1 to
    /// 65536, within the device's limit; default: about 2 M robot steps a dispatch).
    #[arg(long)]
    pub steps_per_dispatch: Option<u32>,
    /// Also run `--steps` more steps stage by stage (reset, plan, finalize, each field
    /// kernel, the tile interpolation, the step; or each fused dispatch), each submitted
    /// alone (GPU only).
    #[arg(long)]
    pub breakdown: bool,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// The stages of the profiled steps as JSON (seconds); `pipelined` is the timed runs' median
/// for the same number of steps.
fn step_breakdown_json(p: &StepProfile, pipelined: f64) -> serde_json::Value {
    serde_json::json!({
        "note": "a fresh run of the same steps after the timed ones, each dispatch submitted and waited for alone",
        "robots": p.robots,
        "steps": p.steps,
        "total_seconds": p.total(),
        "pipelined_seconds": pipelined,
        "stages": p.stages.iter().map(|s| serde_json::json!({
            "stage": s.stage.to_string(),
            "dispatches": s.dispatches,
            "workgroups_last_step": s.workgroups_last_step,
            "seconds": s.seconds,
        })).collect::<Vec<_>>(),
    })
}

/// The table of [`step_breakdown_json`].
fn print_step_breakdown(p: &StepProfile, pipelined: f64) {
    let total = p.total();
    println!(
        "{} more steps, each dispatch submitted alone: {:.4} s (pipelined {:.4} s)",
        p.steps, total, pipelined
    );
    let rows = p.stages.iter().map(|s| {
        vec![
            s.stage.to_string(),
            s.dispatches.to_string(),
            s.workgroups_last_step.to_string(),
            format!("{:.4}", s.seconds),
            format!("{:.1}%", 100.0 * s.seconds / total.max(f64::MIN_POSITIVE)),
        ]
    });
    super::print_table(
        &[44, 10, 11, 9, 6],
        &["stage", "dispatches", "groups/step", "seconds", "share"],
        rows,
    );
}

pub(super) fn run(args: &BenchSwarmArgs) -> anyhow::Result<()> {
    let scene = crate::cli::load_scene(args.scene.as_deref())?;
    check_min_time(args.min_time)?;
    if args.robots == 0 || args.steps == 0 {
        bail!("--robots and --steps must be at least 1");
    }
    // Measured: 10^6 robots peak at 329 MB resident; 400 B a robot bounds it.
    magswarm::output::budget::check_memory(
        &format!("bench swarm --robots {}", args.robots),
        args.robots as u64 * 400,
        "choose fewer --robots",
    )?;
    let setup = bench_setup(args, &scene)?;
    let actuator = &scene.actuator;
    // A benchmark measures the engine asked for: no small-swarm fallback.
    let engines = crate::cli::args::SwarmEngineArgs {
        backend: args.backend,
        steps_per_dispatch: args.steps_per_dispatch,
    }
    .engines()?;
    if args.breakdown && engines.effective().gpu().is_none() {
        bail!(
            "--breakdown times the GPU path's dispatches, and the cpu backend has none: use \
             --backend gpu, or leave out --breakdown"
        );
    }
    let mut engine = crate::cli::swarm_engine(&engines, actuator, &setup)?;
    let field_evaluation = engine.field_evaluation();
    engine.advance(actuator, &setup, 1)?; // warm-up (shader compile)
    let mut times = Vec::new();
    let start = Instant::now();
    while times.len() < 3 || start.elapsed().as_secs_f64() < args.min_time {
        let t = Instant::now();
        engine.advance(actuator, &setup, args.steps)?;
        times.push(t.elapsed().as_secs_f64());
    }
    drop(engine);
    // The breakdown on a fresh run, so that it shows the tile nodes' field (the warm-up step
    // of the timed run evaluated them) as well as the fused steps.
    let breakdown = if args.breakdown {
        crate::cli::swarm_engine(&engines, actuator, &setup)?.advance_profiled(args.steps)?
    } else {
        None
    };
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let rsps = args.robots as f64 * args.steps as f64 / median;
    let (field, scattered) = field_rates(args, &engines, actuator, &setup)?;
    let mut report = serde_json::json!({
        "benchmark": "swarm",
        "scene": scene.origin,
        "robots": args.robots,
        "steps_per_run": args.steps,
        "backend": engines.effective().backend_name(),
        "adapter": engines.effective().adapter(),
        "precision": engines.effective().precision(),
        "runs": times.len(),
        "median_seconds": median,
        "robot_steps_per_second": rsps,
        "field_evaluation": field_evaluation,
        "field_points_per_second": field,
        "ratio_to_field": field.map(|f| rsps / f),
        "field_at_robots_points_per_second": scattered,
        "ratio_to_field_at_robots": scattered.map(|f| rsps / f),
        "version": env!("CARGO_PKG_VERSION"),
    });
    if let Some(p) = &breakdown {
        report["breakdown"] = step_breakdown_json(p, median);
    }
    if args.json {
        println!("{report}");
    } else {
        println!(
            "swarm, {} robots x {} steps on {} (field {field_evaluation}): {:.3} M robot steps/s{}",
            args.robots,
            args.steps,
            engines.effective().adapter(),
            rsps / 1e6,
            match (field, scattered) {
                (Some(f), Some(g)) => format!(
                    "; field bench {:.3} Mpoints/s (ratio {:.2}), field at the robots {:.3} Mpoints/s (ratio {:.2})",
                    f / 1e6,
                    rsps / f,
                    g / 1e6,
                    rsps / g
                ),
                _ => String::new(),
            }
        );
        if let Some(p) = &breakdown {
            print_step_breakdown(p, median);
        }
    }
    Ok(())
}

/// The bench's swarm: the scene's first population's robot, `--robots` of them placed at
/// random over the workspace (seeded by the scene's seed).
fn bench_setup(
    args: &BenchSwarmArgs,
    scene: &magswarm::scene::Scene,
) -> anyhow::Result<magswarm::swarm::run::SwarmSetup> {
    use magswarm::swarm::run::SwarmSetup;
    let mut spec = crate::cli::args::swarm_spec(scene)?;
    if let Some(f) = &args.field {
        spec.simulation.field = crate::cli::args::parse_field_evaluation(f)?;
    }
    let Some(proto) = spec.populations.first() else {
        bail!(
            "scene `{}` has no `[[robots]]` entry to take the robot from",
            scene.origin
        );
    };
    let actuator = &scene.actuator;
    let ws = &spec.workspace;
    let [hu, hv] = ws.boundary.half_extent();
    let mut rng = magswarm::rng::SplitMix64::new(spec.simulation.seed);
    let starts = magswarm::swarm::starts::random_starts(
        ws,
        actuator,
        proto.radius,
        [-hu, hu],
        [-hv, hv],
        args.robots,
        &mut rng,
    )
    .map_err(|k| anyhow::anyhow!("cannot place robot {k} of {} in the workspace", args.robots))?;
    let pop = proto.with_starts(starts);
    let (setup, _) = SwarmSetup::prepare(actuator, &spec, Some(std::slice::from_ref(&pop)));
    Ok(setup)
}

/// The field bench's rate on its plane and the field's rate at the robots' own positions
/// (points/s), None with `--field-resolution none`.
fn field_rates(
    args: &BenchSwarmArgs,
    engines: &magswarm::engine::SwarmEngines,
    actuator: &magswarm::physics::Actuator,
    setup: &magswarm::swarm::run::SwarmSetup,
) -> anyhow::Result<(Option<f64>, Option<f64>)> {
    let field_pps = |points: &[glam::DVec3]| -> anyhow::Result<f64> {
        let (m, _, _) = measure_field(
            engines.effective(),
            actuator,
            BenchPoints::Held(points),
            all_threads(0),
            args.min_time,
            Output::BAndJacobian,
            magswarm::engine::PlanGoal::Throughput,
        )?;
        Ok(points.len() as f64 / m)
    };
    Ok(if args.field_resolution == "none" {
        (None, None)
    } else {
        let (nu, nv) = parse_resolution(&args.field_resolution)?;
        // The field alone at the robots' own positions (scattered, in the swarm's Morton
        // order): the evaluation a swarm step does, without the interpolation along grid rows
        // that the field bench's plane allows.
        let ws = &setup.ctx.workspace;
        let at_robots: Vec<glam::DVec3> = magswarm::gpu::swarm::morton_order(setup)
            .iter()
            .map(|&i| ws.from_plane(setup.initial[i as usize].q))
            .collect();
        (
            Some(field_pps(&bench_plane(nu, nv).points())?),
            Some(field_pps(&at_robots)?),
        )
    })
}

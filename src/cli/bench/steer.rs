//! `magswarm bench steer`: world steps per second of steering ensembles, beside the swarm's
//! robot steps per second on the same engine in the same run, and on the GPU where the time of
//! the ensemble goes (`--breakdown`).

use std::time::Instant;

use anyhow::bail;
use clap::Args;

use crate::cli::choices::{choice, Backend};
use magswarm::steer::gpu::SteerProfile;

/// Arguments of `magswarm bench steer`.
#[derive(Debug, Args)]
pub struct BenchSteerArgs {
    /// Scene with `[steering]` (default: the embedded Fig. 18 closed-loop scene).
    #[arg(long)]
    pub scene: Option<std::path::PathBuf>,
    /// Independent worlds.
    #[arg(long, default_value_t = 1000)]
    pub worlds: usize,
    /// Simulated time per world, s.
    #[arg(long, default_value_t = 2.0)]
    pub duration: f64,
    /// Engine: `gpu`, `cpu`, or `auto` (a GPU where there is one, at any number of worlds).
    #[arg(long, value_parser = choice::<Backend>(), default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// On the GPU, where the ensemble's time goes: the host's controllers, the device's round
    /// trips (upload, kernel, readback) and the host's records, per segment.
    #[arg(long)]
    pub breakdown: bool,
}

/// The scene of `bench steer` without `--scene`.
const BENCH_STEER_SCENE: &str = include_str!("../../../scenes/steer_fig18_closed_loop.toml");

/// Runs `magswarm bench steer`.
pub fn run(args: &BenchSteerArgs) -> anyhow::Result<()> {
    use magswarm::scene::Scene;
    use magswarm::steer::gpu::{run_worlds_gpu_profiled, run_worlds_on};
    use magswarm::steer::SteerSetup;

    if args.worlds == 0 || !(args.duration.is_finite() && args.duration > 0.0) {
        bail!("--worlds must be at least 1 and --duration a positive number of seconds");
    }
    let scene = match &args.scene {
        Some(p) => crate::cli::load_scene(Some(p))?,
        None => Scene::from_toml_str(BENCH_STEER_SCENE, "scenes/steer_fig18_closed_loop.toml")?,
    };
    let swarm = crate::cli::args::swarm_spec(&scene)?;
    let mut spec = scene.steering_spec()?;
    spec.max_time = args.duration;
    spec.max_time_is_default = false;
    spec.hold = args.duration;
    let setup = SteerSetup::new(&spec, &scene.actuator, &swarm)?;
    let plan = match spec.control {
        magswarm::steer::spec::Control::OpenLoop { .. } => Some(setup.plan()?),
        _ => None,
    };
    // Any size on the engine asked for (auto: a GPU where there is one).
    let (engine, pipe) = crate::cli::steer_run::open_steer_engine(
        args.backend,
        true,
        args.worlds,
        scene.actuator.magnets.len(),
    )?;
    let gpu = engine.gpu().zip(pipe.as_ref());
    if args.breakdown && gpu.is_none() {
        bail!(
            "--breakdown times the GPU ensemble's segments, and the cpu backend has none: use \
             --backend gpu, or leave out --breakdown"
        );
    }
    let t = Instant::now();
    let ensemble = magswarm::steer::run::Ensemble::of(args.worlds).with_plan(plan.as_ref());
    let (records, profile) = match (gpu, args.breakdown) {
        (Some(device), true) => {
            let (r, p) = run_worlds_gpu_profiled(&setup, device, &ensemble)?;
            (r, Some(p))
        }
        _ => (run_worlds_on(&setup, gpu, &ensemble, &|_| {})?, None),
    };
    let steer_s = t.elapsed().as_secs_f64();
    let dt = swarm.simulation.dt;
    let world_steps: f64 = records.iter().map(|r| (r.end / dt).round()).sum();
    let wsps = world_steps / steer_s;
    let rsps = swarm_rate(&scene, swarm, &spec.goals[0], args.worlds, gpu)?;
    let report = serde_json::json!({
        "benchmark": "steer",
        "scene": scene.origin,
        "worlds": args.worlds,
        "simulated_seconds_per_world": args.duration,
        "backend": engine.backend_name(),
        "adapter": engine.adapter(),
        "precision": engine.precision(),
        "world_steps_per_second": wsps,
        "swarm_robot_steps_per_second": rsps,
        "ratio_to_swarm": wsps / rsps,
        "breakdown": profile.map(|p| serde_json::json!({
            "segments": p.segments,
            "tiled_segments": p.tiled_segments,
            "steps": p.steps,
            "host_controllers_s": p.plan_s,
            "device_round_trips_s": p.device_s,
            "host_records_s": p.records_s,
            "per_segment_ms": {
                "host_controllers": 1e3 * p.plan_s / p.segments.max(1) as f64,
                "device_round_trips": 1e3 * p.device_s / p.segments.max(1) as f64,
                "host_records": 1e3 * p.records_s / p.segments.max(1) as f64,
            },
        })),
        "version": env!("CARGO_PKG_VERSION"),
    });
    if args.json {
        println!("{report}");
    } else {
        println!(
            "steer, {} worlds x {} s on {} ({}): {:.3} M world steps/s; the swarm on the same \
             engine, field at every robot, {:.3} M robot steps/s (ratio {:.2})",
            args.worlds,
            args.duration,
            engine.backend_name(),
            engine.precision(),
            wsps / 1e6,
            rsps / 1e6,
            wsps / rsps
        );
    }
    if let (Some(p), false) = (profile, args.json) {
        print_breakdown(&p, steer_s);
    }
    Ok(())
}

/// Robot steps per second of the swarm on the same engine, the field at every robot (as the
/// ensembles evaluate it), as many robots as worlds, each near its world's start (`goal0`).
fn swarm_rate(
    scene: &magswarm::scene::Scene,
    mut swarm: magswarm::swarm::model::SwarmSpec,
    goal0: &glam::DVec3,
    worlds: usize,
    gpu: Option<(&magswarm::GpuContext, &magswarm::gpu::swarm::SwarmPipeline)>,
) -> anyhow::Result<f64> {
    use magswarm::gpu::swarm::SwarmRun;
    use magswarm::swarm::run::{CpuSwarm, SwarmSetup};
    swarm.simulation.field = magswarm::swarm::model::FieldEvaluation::Direct;
    let mut pop = swarm.populations[0].clone();
    let ws = &swarm.workspace;
    pop.starts = (0..worlds)
        .map(|i| ws.from_plane(*goal0 + glam::DVec3::new(1e-4 * (i % 7) as f64, 0.0, 0.0)))
        .collect();
    let (sw, _) = SwarmSetup::prepare(&scene.actuator, &swarm, Some(std::slice::from_ref(&pop)));
    let steps = ((2.0e6 / worlds as f64).ceil() as u64).clamp(2, 2000);
    let swarm_s = match gpu {
        Some((ctx, pipe)) => {
            let mut run = SwarmRun::new(ctx, pipe, &scene.actuator, &sw)?;
            run.advance(ctx, pipe, 1)?;
            let t = Instant::now();
            run.advance(ctx, pipe, steps)?;
            t.elapsed().as_secs_f64()
        }
        None => {
            let mut cpu = CpuSwarm::new(&sw);
            let t = Instant::now();
            cpu.advance(&scene.actuator, &sw, steps);
            t.elapsed().as_secs_f64()
        }
    };
    Ok((worlds as u64 * steps) as f64 / swarm_s)
}

/// The ensemble's time by stage, and per segment.
fn print_breakdown(p: &SteerProfile, total: f64) {
    let per = |s: f64| 1e3 * s / p.segments.max(1) as f64;
    println!(
        "  {} segments of {:.1} steps on average ({} steps; {} with the field from the tiles):",
        p.segments,
        p.steps as f64 / p.segments.max(1) as f64,
        p.steps,
        p.tiled_segments
    );
    for (name, s) in [
        ("host controllers (plan)", p.plan_s),
        ("device round trips (upload, kernel, readback)", p.device_s),
        ("host records", p.records_s),
        (
            "other (set-up, worlds' start and end)",
            total - p.plan_s - p.device_s - p.records_s,
        ),
    ] {
        println!(
            "  {name:<48} {s:8.3} s  {:5.1} %  {:7.3} ms/segment",
            100.0 * s / total,
            per(s)
        );
    }
}

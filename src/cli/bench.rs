//! `magswarm bench field`: throughput of field-plus-Jacobian evaluation on the default scene's
//! workspace plane, steady state after a warm-up, as JSON for scripts that compare paths.

use std::time::Instant;

use anyhow::bail;
use clap::{Args, Subcommand};

use magswarm::engine::bench::{measure_field, profile_field, BenchPoints};
use magswarm::gpu::field::{ChunkProfile, Output};
use magswarm::gpu::swarm::StepProfile;
use magswarm::grid::bench_plane;

use super::choices::{Backend, PlanGoal};

use super::args::{box_arg, parse_resolution};

/// `magswarm bench ...`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// B and Jacobian of the scene on its xz-plane (x in [-3, 3] cm, z in [2, 10] cm), or at
    /// the points of a `field --box` map (`--box`).
    Field(BenchFieldArgs),
    /// Robot steps per second of the swarm integrator (field + force + step per robot).
    Swarm(BenchSwarmArgs),
    /// World steps per second of closed-loop steering ensembles, beside the swarm's robot
    /// steps per second on the same engine in the same run.
    Steer(super::bench_steer::BenchSteerArgs),
    /// Designs per second of a design sweep: the convergence-point metrics, and the basin
    /// metric on the chosen engine, one design at a time.
    Sweep(BenchSweepArgs),
}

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
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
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
const BENCH_SWEEP_DESIGN: &str = include_str!("../../scenes/designs/paper_symmetric.toml");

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
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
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

/// Arguments of `magswarm bench field`.
#[derive(Debug, Args)]
pub struct BenchFieldArgs {
    /// Scene file (TOML); the embedded default actuator if omitted.
    #[arg(long)]
    pub scene: Option<std::path::PathBuf>,
    /// Grid size `WxH` of the plane, or `NXxNYxNZ` with `--box`.
    #[arg(long, default_value = "1024x1024")]
    pub resolution: String,
    /// The points of `field --box` instead of the plane: `x0,x1,y0,y1,z0,z1` (m), sampled
    /// `--resolution NXxNYxNZ`, slice by slice in the chunks that map evaluates, each chunk's
    /// points made outside the timing (so that a 512^3 box needs no 3 GB of points). A run
    /// is the whole box: at least one run, not three.
    #[arg(long = "box", value_delimiter = ',', allow_hyphen_values = true)]
    pub box_extent: Option<Vec<f64>>,
    /// Evaluation engine.
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// CPU threads (cpu backend): 0 = all cores, 1 = the calling thread only.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Minimum measured time, seconds (repeats until reached, at least 3 runs; 1 of a box).
    #[arg(long, default_value_t = 2.0)]
    pub min_time: f64,
    /// B alone, without the Jacobian: the GPU kernel `field --quantities b` and Python's
    /// `getB` run (the CPU path computes both either way).
    #[arg(long)]
    pub b_only: bool,
    /// Also time one run stage by stage (upload, plan, encode, device, readback) and kernel by
    /// kernel, each dispatch submitted alone (GPU backend only).
    #[arg(long)]
    pub breakdown: bool,
    /// What the GPU kernel's plan minimises: throughput (the kernel time; the default) or
    /// single-run (the plan of a `field` map, which also counts the pipelines it compiles);
    /// docs/gpu.md, "Long rows only where they pay".
    #[arg(long, value_enum, default_value_t = PlanGoal::Throughput)]
    pub plan: PlanGoal,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Runs `bench`.
pub fn run(cmd: &BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Field(a) => run_field(a),
        BenchCommand::Swarm(a) => run_swarm(a),
        BenchCommand::Steer(a) => super::bench_steer::run(a),
        BenchCommand::Sweep(a) => run_sweep(a),
    }
}

fn all_threads(threads: usize) -> usize {
    if threads == 0 {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    } else {
        threads
    }
}

fn check_min_time(t: f64) -> anyhow::Result<()> {
    if !(t.is_finite() && t >= 0.0) {
        bail!("--min-time must be a non-negative number of seconds, got {t}");
    }
    Ok(())
}

fn run_field(args: &BenchFieldArgs) -> anyhow::Result<()> {
    let scene = super::load_scene(args.scene.as_deref())?;
    check_min_time(args.min_time)?;
    let boxed = match &args.box_extent {
        Some(b) => Some(box_arg(b, &args.resolution)?),
        None => None,
    };
    if args.breakdown && boxed.is_some() {
        bail!(
            "--breakdown profiles the plane's points (held in memory), not a --box: leave out \
             --box, or leave out --breakdown"
        );
    }
    let (held, resolution) = match &boxed {
        // A box is made a chunk at a time: its points are never all held.
        Some(b) => (Vec::new(), vec![b.slice0.nu, b.slice0.nv, b.z.len()]),
        None => {
            let (nu, nv) = parse_resolution(&args.resolution)?;
            // The points (24 B) and the f64 results (96 B) are held for the whole benchmark.
            magswarm::output::budget::check_memory(
                &format!("bench field --resolution {nu}x{nv}"),
                (nu * nv) as u64 * 120,
                "choose a smaller --resolution (the benchmark holds every point and result)",
            )?;
            (bench_plane(nu, nv).points(), vec![nu, nv])
        }
    };
    let points = match &boxed {
        Some(b) => BenchPoints::Box(b),
        None => BenchPoints::Held(&held),
    };
    let engine = super::engine(args.backend)?;
    let actuator = &scene.actuator;
    let threads = all_threads(args.threads);
    let output = if args.b_only {
        Output::B
    } else {
        Output::BAndJacobian
    };
    if args.breakdown && engine.gpu().is_none() {
        bail!(
            "--breakdown times the GPU path's stages and kernels, and the cpu backend has none: \
             use --backend gpu, or leave out --breakdown"
        );
    }
    let (median, min, runs) = measure_field(
        &engine,
        actuator,
        points,
        threads,
        args.min_time,
        output,
        args.plan.into(),
    )?;
    let breakdown = if args.breakdown {
        profile_field(&engine, actuator, &held, output, args.plan.into())?
    } else {
        None
    };
    let pps = points.len() as f64 / median;
    let adapter = match engine.gpu() {
        None => format!(
            "cpu ({threads} thread{})",
            if threads == 1 { "" } else { "s" }
        ),
        Some(_) => engine.adapter(),
    };
    let mut report = serde_json::json!({
        "benchmark": "field",
        "quantities": if args.b_only { "b" } else { "b+jacobian" },
        "scene": scene.origin,
        "magnets": actuator.magnets.len(),
        "grid": if boxed.is_some() { "box" } else { "plane" },
        "box_m": args.box_extent,
        "resolution": resolution,
        "points": points.len(),
        "backend": engine.backend_name(),
        "adapter": adapter,
        "threads": if engine.gpu().is_none() { Some(threads) } else { None },
        "precision": engine.precision(),
        "plan": if engine.gpu().is_some() { Some(args.plan.name()) } else { None },
        "runs": runs,
        "median_seconds": median,
        "min_seconds": min,
        "points_per_second": pps,
        "version": env!("CARGO_PKG_VERSION"),
    });
    if let Some(p) = &breakdown {
        report["breakdown"] = breakdown_json(p);
    }
    if args.json {
        println!("{report}");
    } else {
        println!(
            "{}, {} points{}, {} {}{} on {adapter}: {:.3} Mpoints/s (median of {} run{})",
            if args.b_only { "B" } else { "field + Jacobian" },
            points.len(),
            if boxed.is_some() {
                format!(" of the box {}", args.resolution)
            } else {
                String::new()
            },
            engine.backend_name(),
            engine.precision(),
            if engine.gpu().is_some() {
                format!(" ({} plan)", args.plan.name())
            } else {
                String::new()
            },
            pps / 1e6,
            runs,
            if runs == 1 { "" } else { "s" }
        );
        if let Some(p) = &breakdown {
            print_breakdown(p);
        }
    }
    Ok(())
}

/// The stages and kernels of one profiled run, as JSON (seconds).
fn breakdown_json(p: &ChunkProfile) -> serde_json::Value {
    serde_json::json!({
        "note": "one run after the timed ones, each dispatch submitted and waited for alone",
        "upload_seconds": p.upload,
        "plan_seconds": p.plan,
        "encode_seconds": p.encode,
        "device_seconds": p.device,
        "readback_seconds": p.readback,
        "total_seconds": p.total(),
        "kernels": p.kernels.iter().map(|k| serde_json::json!({
            "kernel": k.kernel.to_string(),
            "dispatches": k.dispatches,
            "items": k.items,
            "seconds": k.seconds,
            "compile_seconds": k.compile_seconds,
        })).collect::<Vec<_>>(),
    })
}

fn print_breakdown(p: &ChunkProfile) {
    println!(
        "one more run, each dispatch submitted alone: {:.4} s = upload {:.4} + plan {:.4} + \
         encode {:.4} + device {:.4} + readback {:.4}",
        p.total(),
        p.upload,
        p.plan,
        p.encode,
        p.device,
        p.readback
    );
    println!(
        "  {:<38} {:>10} {:>8} {:>9} {:>8} {:>10}",
        "kernel", "dispatches", "items", "seconds", "us/item", "compile ms"
    );
    for k in &p.kernels {
        println!(
            "  {:<38} {:>10} {:>8} {:>9.4} {:>8.2} {:>10}",
            k.kernel.to_string(),
            k.dispatches,
            k.items,
            k.seconds,
            k.seconds / k.items.max(1) as f64 * 1e6,
            k.compile_seconds
                .map_or("-".to_string(), |s| format!("{:.1}", s * 1e3))
        );
    }
    let compiled: f64 = p.kernels.iter().filter_map(|k| k.compile_seconds).sum();
    println!(
        "  compiling these pipelines took {:.3} s of thread time (side by side on the cores, \
         once per process: a single run's fixed cost)",
        compiled
    );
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
    println!(
        "  {:<44} {:>10} {:>11} {:>9} {:>6}",
        "stage", "dispatches", "groups/step", "seconds", "share"
    );
    for s in &p.stages {
        println!(
            "  {:<44} {:>10} {:>11} {:>9.4} {:>5.1}%",
            s.stage.to_string(),
            s.dispatches,
            s.workgroups_last_step,
            s.seconds,
            100.0 * s.seconds / total.max(f64::MIN_POSITIVE)
        );
    }
}

fn run_swarm(args: &BenchSwarmArgs) -> anyhow::Result<()> {
    use magswarm::swarm::run::SwarmSetup;

    let scene = super::load_scene(args.scene.as_deref())?;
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
    let mut spec = super::args::swarm_spec(&scene)?;
    if let Some(f) = &args.field {
        spec.simulation.field = super::args::parse_field_evaluation(f)?;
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
    // A benchmark measures the engine asked for: no small-swarm fallback.
    let engines = super::swarm_engines(args.backend)?
        .with_steps_per_dispatch(super::args::steps_per_dispatch(args.steps_per_dispatch)?);
    if args.breakdown && engines.effective().gpu().is_none() {
        bail!(
            "--breakdown times the GPU path's dispatches, and the cpu backend has none: use \
             --backend gpu, or leave out --breakdown"
        );
    }
    let mut engine = super::swarm_engine(&engines, actuator, &setup)?;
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
        super::swarm_engine(&engines, actuator, &setup)?.advance_profiled(args.steps)?
    } else {
        None
    };
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let rsps = args.robots as f64 * args.steps as f64 / median;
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
    let (field, scattered) = if args.field_resolution == "none" {
        (None, None)
    } else {
        let (nu, nv) = parse_resolution(&args.field_resolution)?;
        // The field alone at the robots' own positions (scattered, in the swarm's Morton
        // order): the evaluation a swarm step does, without the interpolation along grid rows
        // that the field bench's plane allows.
        let ws = &setup.ctx.workspace;
        let at_robots: Vec<glam::DVec3> = magswarm::gpu::swarm::morton_order(&setup)
            .iter()
            .map(|&i| ws.from_plane(setup.initial[i as usize].q))
            .collect();
        (
            Some(field_pps(&bench_plane(nu, nv).points())?),
            Some(field_pps(&at_robots)?),
        )
    };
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

fn run_sweep(args: &BenchSweepArgs) -> anyhow::Result<()> {
    use magswarm::engine::SwarmEngines;
    use magswarm::sweep::metrics::Evaluator;
    use magswarm::sweep::{DesignSpace, Method, Sampling, Status};
    // Without --scene, the paper's actuator: the shipped design spaces are around it.
    let (scene, scene_text) = match &args.scene {
        Some(_) => (
            super::load_scene(args.scene.as_deref())?,
            super::scene_text(args.scene.as_deref())?,
        ),
        None => (
            magswarm::scene::Scene::paper_scene(),
            magswarm::scene::PAPER_SCENE_TOML.to_string(),
        ),
    };
    let mut space = match &args.design {
        Some(p) => DesignSpace::from_path(p)?,
        None => DesignSpace::from_toml_str(
            BENCH_SWEEP_DESIGN,
            "<embedded scenes/designs/paper_symmetric.toml>",
        )?,
    };
    if args.designs == 0 {
        bail!("--designs must be at least 1");
    }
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
    // Point metrics one design at a time, then all designs as one batch (the designs in
    // parallel on the CPU cores), in the same run.
    let t0 = Instant::now();
    let mut with_cp = Vec::new();
    for (i, values) in &designs {
        if eval.evaluate(*i, values)?.status == Status::Ok {
            with_cp.push(values.clone());
        }
    }
    let point_single_s = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let batched_rows = eval.evaluate_batch(&designs)?;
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
    let n_designs = sampling.count() as f64;
    // The basin: the first designs with a convergence point, on the chosen engine: by the
    // basin command's path (run_basin, one run per design), as batches of one design, and as
    // one batch of all of them, in the same run.
    let mut basin_json = serde_json::Value::Null;
    let mut basin_line = None;
    if args.basin_designs > 0 && !with_cp.is_empty() {
        let mut bspace = space.clone();
        bspace.metrics.basin = Some(basin.clone());
        let n = args.basin_designs.min(with_cp.len());
        let engines = super::swarm_engines(args.backend)?;
        let engine_name = engines.effective().backend_name().to_string();
        let beval = Evaluator::new(&bspace, &base, &engines);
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
        basin_json = serde_json::json!({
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
        basin_line = Some(format!(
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
        ));
    }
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

//! `magswarm bench field`: throughput of field-plus-Jacobian evaluation on the default scene's
//! workspace plane, steady state after a warm-up, as JSON for scripts that compare paths.

use std::time::Instant;

use anyhow::{bail, Context};
use clap::{Args, Subcommand};

use magswarm::eval::{eval_points_cpu, eval_points_cpu_serial};
use magswarm::gpu::field::{FieldPipeline, FieldRun};
use magswarm::grid::bench_plane;

use super::backend::{Backend, Engine};

/// `magswarm bench ...`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// B and Jacobian of the scene on its xz-plane (x in [-3, 3] cm, z in [2, 10] cm).
    Field(BenchFieldArgs),
}

/// Arguments of `magswarm bench field`.
#[derive(Debug, Args)]
pub struct BenchFieldArgs {
    /// Scene file (TOML); the embedded default actuator if omitted.
    #[arg(long)]
    pub scene: Option<std::path::PathBuf>,
    /// Grid size `WxH`.
    #[arg(long, default_value = "1024x1024")]
    pub resolution: String,
    /// Evaluation engine.
    #[arg(long, value_enum, default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// CPU threads (cpu backend): 0 = all cores, 1 = the calling thread only.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Minimum measured time, seconds (repeats until reached, at least 3 runs).
    #[arg(long, default_value_t = 2.0)]
    pub min_time: f64,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Parses `WxH` into positive sizes, naming the flag in errors.
pub fn parse_resolution(s: &str) -> anyhow::Result<(usize, usize)> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("--resolution must be WxH, e.g. 1024x1024, got `{s}`"))?;
    let w: usize = w
        .trim()
        .parse()
        .with_context(|| format!("--resolution width `{w}` is not a whole number"))?;
    let h: usize = h
        .trim()
        .parse()
        .with_context(|| format!("--resolution height `{h}` is not a whole number"))?;
    if w == 0 || h == 0 {
        bail!("--resolution must be at least 1x1, got {s}");
    }
    Ok((w, h))
}

/// Runs `bench`.
pub fn run(cmd: &BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Field(a) => run_field(a),
    }
}

fn run_field(args: &BenchFieldArgs) -> anyhow::Result<()> {
    let scene = super::load_scene(args.scene.as_deref())?;
    let (nu, nv) = parse_resolution(&args.resolution)?;
    if !(args.min_time.is_finite() && args.min_time >= 0.0) {
        bail!(
            "--min-time must be a non-negative number of seconds, got {}",
            args.min_time
        );
    }
    let grid = bench_plane(nu, nv);
    let points = grid.points();
    let engine = Engine::resolve(args.backend)?;
    let actuator = &scene.actuator;
    let threads = if args.threads == 0 {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    } else {
        args.threads
    };
    let mut run_once: Box<dyn FnMut() -> anyhow::Result<f64>> = match &engine {
        Engine::Cpu => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()?;
            let points = &points;
            Box::new(move || {
                let t = Instant::now();
                let out = if threads == 1 {
                    eval_points_cpu_serial(actuator, points)
                } else {
                    pool.install(|| eval_points_cpu(actuator, points))
                };
                std::hint::black_box(&out);
                Ok(t.elapsed().as_secs_f64())
            })
        }
        Engine::Gpu(ctx) => {
            let ctx: &magswarm::gpu::GpuContext = ctx;
            let pipeline = FieldPipeline::new(ctx)?;
            let run = FieldRun::new(
                ctx,
                &pipeline,
                actuator,
                magswarm::gpu::field::default_chunk(ctx).min(points.len()),
            )?;
            let points = &points;
            let mut out = Vec::with_capacity(points.len());
            Box::new(move || {
                let t = Instant::now();
                out.clear();
                run.run_all(ctx, &pipeline, actuator, points, &mut out)?;
                std::hint::black_box(&out);
                Ok(t.elapsed().as_secs_f64())
            })
        }
    };
    run_once()?; // warm-up (includes the shader compile on the GPU)
    let mut times = Vec::new();
    let start = Instant::now();
    while times.len() < 3 || start.elapsed().as_secs_f64() < args.min_time {
        times.push(run_once()?);
    }
    drop(run_once);
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let pps = points.len() as f64 / median;
    let adapter = match &engine {
        Engine::Cpu => format!(
            "cpu ({threads} thread{})",
            if threads == 1 { "" } else { "s" }
        ),
        Engine::Gpu(_) => engine.adapter(),
    };
    let report = serde_json::json!({
        "benchmark": "field",
        "quantities": "b+jacobian",
        "scene": scene.origin,
        "magnets": actuator.magnets.len(),
        "resolution": [nu, nv],
        "points": points.len(),
        "backend": engine.backend_name(),
        "adapter": adapter,
        "threads": if matches!(engine, Engine::Cpu) { Some(threads) } else { None },
        "precision": engine.precision(),
        "runs": times.len(),
        "median_seconds": median,
        "min_seconds": times[0],
        "points_per_second": pps,
        "version": env!("CARGO_PKG_VERSION"),
    });
    if args.json {
        println!("{report}");
    } else {
        println!(
            "field + Jacobian, {} points, {} {} on {adapter}: {:.3} Mpoints/s (median of {} runs)",
            points.len(),
            engine.backend_name(),
            engine.precision(),
            pps / 1e6,
            times.len()
        );
    }
    Ok(())
}

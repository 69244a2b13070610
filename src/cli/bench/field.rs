//! `magswarm bench field`: points per second of B and the Jacobian (or B alone) on the scene's
//! workspace plane or a `field --box` map's points, and `--breakdown` stage by stage.

use anyhow::bail;
use clap::Args;

use magswarm::engine::bench::{measure_field, profile_field, BenchPoints};
use magswarm::gpu::field::{ChunkProfile, Output};
use magswarm::grid::bench_plane;

use crate::cli::args::{box_arg, parse_resolution};
use crate::cli::choices::{choice, Backend, PlanGoal};

use super::{all_threads, check_min_time};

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
    #[arg(long, value_parser = choice::<Backend>(), default_value_t = Backend::Auto)]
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
    /// What the GPU kernel's plan minimises (the values below; a `field` map's is
    /// single-run); docs/gpu.md, "Long rows only where they pay".
    #[arg(long, value_parser = choice::<PlanGoal>(), default_value_t = PlanGoal::Throughput)]
    pub plan: PlanGoal,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

pub(super) fn run(args: &BenchFieldArgs) -> anyhow::Result<()> {
    let scene = crate::cli::load_scene(args.scene.as_deref())?;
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
    let (held, resolution) = held_points(args, boxed.as_ref())?;
    let points = match &boxed {
        Some(b) => BenchPoints::Box(b),
        None => BenchPoints::Held(&held),
    };
    let engine = crate::cli::engine(args.backend)?;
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
        args.plan,
    )?;
    let breakdown = if args.breakdown {
        profile_field(&engine, actuator, &held, output, args.plan)?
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
            "{}",
            field_line(
                args,
                boxed.is_some(),
                points.len(),
                &engine,
                &adapter,
                (pps, runs)
            )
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
    let rows = p.kernels.iter().map(|k| {
        vec![
            k.kernel.to_string(),
            k.dispatches.to_string(),
            k.items.to_string(),
            format!("{:.4}", k.seconds),
            format!("{:.2}", k.seconds / k.items.max(1) as f64 * 1e6),
            k.compile_seconds
                .map_or("-".to_string(), |s| format!("{:.1}", s * 1e3)),
        ]
    });
    super::print_table(
        &[38, 10, 8, 9, 8, 10],
        &[
            "kernel",
            "dispatches",
            "items",
            "seconds",
            "us/item",
            "compile ms",
        ],
        rows,
    );
    let compiled: f64 = p.kernels.iter().filter_map(|k| k.compile_seconds).sum();
    println!(
        "  compiling these pipelines took {:.3} s of thread time (side by side on the cores, \
         once per process: a single run's fixed cost)",
        compiled
    );
}

/// The plane's points, held for the whole benchmark (none for a box, made a chunk at a time),
/// and the resolution to report.
fn held_points(
    args: &BenchFieldArgs,
    boxed: Option<&magswarm::grid::BoxGrid>,
) -> anyhow::Result<(Vec<glam::DVec3>, Vec<usize>)> {
    Ok(match boxed {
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
    })
}

/// The bench's line of text.
fn field_line(
    args: &BenchFieldArgs,
    boxed: bool,
    points: usize,
    engine: &magswarm::engine::Engine,
    adapter: &str,
    (pps, runs): (f64, usize),
) -> String {
    format!(
        "{}, {} points{}, {} {}{} on {adapter}: {:.3} Mpoints/s (median of {} run{})",
        if args.b_only { "B" } else { "field + Jacobian" },
        points,
        if boxed {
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
    )
}

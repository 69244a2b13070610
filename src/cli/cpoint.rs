//! `magswarm cpoint`: the convergence points (local maxima of |B| within a plane) of a scene.

use std::path::PathBuf;

use anyhow::bail;
use clap::Args;

use magswarm::analysis::{refine_scan, scan_points};

use super::choices::{choice, Backend};
use magswarm::engine::FieldEngine;

use super::args::{AxisPlane, PlaneRanges};

/// Arguments of `magswarm cpoint`.
#[derive(Debug, Args)]
pub struct CpointArgs {
    /// Scene file (TOML); the embedded default actuator if omitted.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// The plane to search in.
    #[arg(long, value_enum, default_value_t = AxisPlane::Xz)]
    pub plane: AxisPlane,
    /// Offset of the plane along its normal axis, m.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub offset: f64,
    /// The in-plane ranges.
    #[command(flatten)]
    pub ranges: PlaneRanges,
    /// Scan grid points per side before refinement.
    #[arg(long, default_value_t = 121)]
    pub scan: usize,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Engine of the scan (the refinement is always f64 on the CPU).
    #[arg(long, value_parser = choice::<Backend>(), default_value_t = Backend::Auto)]
    pub backend: Backend,
}

/// Runs `cpoint`.
pub fn run(args: &CpointArgs) -> anyhow::Result<()> {
    let scene = super::load_scene(args.scene.as_deref())?;
    if !args.offset.is_finite() {
        bail!("--offset must be finite, got {}", args.offset);
    }
    if args.scan < 3 || args.scan > 4096 {
        bail!("--scan must be between 3 and 4096, got {}", args.scan);
    }
    let u = args.ranges.u()?;
    let v = args.ranges.v()?;
    let plane = args.plane.plane(args.offset);
    let engine = super::engine(args.backend)?;
    // The scan on either engine (float32 values on a GPU only choose the starting points);
    // the refinement is always f64.
    let pts = scan_points(&plane, u, v, args.scan);
    let samples = FieldEngine::new(&engine)?.eval_points(&scene.actuator, &pts)?;
    let mags: Vec<f64> = pts
        .iter()
        .zip(&samples)
        .map(|(p, s)| {
            if scene.actuator.contains(*p) {
                f64::NAN
            } else {
                s.magnitude()
            }
        })
        .collect();
    let found = refine_scan(&scene.actuator, &plane, u, v, args.scan, &mags);
    if args.json {
        let items: Vec<_> = found
            .iter()
            .map(|c| {
                serde_json::json!({
                    "position_m": c.position.to_array(),
                    "b_magnitude_t": c.b_magnitude,
                    "in_plane_hessian_t_per_m2": c.hessian,
                    "in_plane_hessian_eigenvalues_t_per_m2": c.hessian_eigenvalues,
                    "curvature_across_plane_t_per_m2": c.curvature_across,
                    "gradient_residual_t_per_m": c.gradient_residual,
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "scene": scene.origin,
                "scan_backend": engine.backend_name(),
                "scan_adapter": engine.adapter(),
                "plane": format!("{:?}", args.plane).to_lowercase(),
                "offset_m": args.offset,
                "convergence_points": items,
            }))?
        );
        return Ok(());
    }
    if found.is_empty() {
        println!("no local maximum of |B| in that region of the plane");
    }
    // A coordinate that prints as zero is printed without the sign of its rounding residue
    // (-1e-18 m reads "0.000000", not "-0.000000"); --json keeps every digit.
    let micro = |v: f64| if (v * 1e6).round() == 0.0 { 0.0 } else { v };
    for (k, c) in found.iter().enumerate() {
        let p = c.position;
        println!(
            "convergence point {k}: ({:.6}, {:.6}, {:.6}) m, |B| = {:.6} mT",
            micro(p.x),
            micro(p.y),
            micro(p.z),
            c.b_magnitude * 1e3
        );
        println!(
            "  in-plane Hessian eigenvalues of |B|: {:.5}, {:.5} T/m^2; across the plane: {:+.5} T/m^2{}",
            c.hessian_eigenvalues[0],
            c.hessian_eigenvalues[1],
            c.curvature_across,
            if c.curvature_across > 0.0 {
                " (a saddle in 3D: robots must be held in the plane)"
            } else {
                ""
            }
        );
    }
    Ok(())
}

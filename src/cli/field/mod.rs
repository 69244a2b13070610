//! `magswarm field`: B, the Jacobian, grad |B| and the force over a plane, written as a float32
//! EXR (streamed in chunks), a PNG heat map of |B| and a manifest.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Args;
use glam::DVec3;

use super::choices::ExrCompression;
use magswarm::analysis::Plane;
use magswarm::fieldmap::{default_map_chunk, Quantity, RobotModel};
use magswarm::grid::{BoxGrid, PlaneGrid};
use magswarm::output::exr_zip::DEFAULT_ZIP_LEVEL;
use magswarm::physics::MagnetizationModel;

use super::args::parse_resolution;
use super::args::{AxisPlane, PlaneRanges};
use super::choices::{choice, Backend, PlanGoal};
use magswarm::engine::{Engine, FieldEngine};

mod checkpoint;
mod run;

pub use run::run_map;

/// Arguments of `magswarm field`.
#[derive(Debug, Clone, Args)]
pub struct FieldArgs {
    /// Scene file (TOML); the embedded default actuator if omitted. Several `--scene` (or a
    /// folder of `.toml` scenes) map every scene on one device, the fixed costs paid once,
    /// each into its own folder under `--out` named by its file's stem.
    #[arg(long = "scene", value_name = "SCENE")]
    pub scenes: Vec<PathBuf>,
    /// The scene of the map being made (from `scenes`, one map at a time).
    #[arg(skip)]
    pub scene: Option<PathBuf>,
    /// A coordinate plane of the actuator frame (ignored with --origin).
    #[arg(long, value_enum, default_value_t = AxisPlane::Xz)]
    pub plane: AxisPlane,
    /// Offset of the coordinate plane along its normal, m.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub offset: f64,
    /// Custom plane: its origin `x,y,z` (m); needs --u-axis and --v-axis.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub origin: Option<Vec<f64>>,
    /// Custom plane: first in-plane axis `x,y,z` (normalised).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub u_axis: Option<Vec<f64>>,
    /// Custom plane: second in-plane axis `x,y,z` (made orthogonal to the first).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub v_axis: Option<Vec<f64>>,
    /// The in-plane ranges.
    #[command(flatten)]
    pub ranges: PlaneRanges,
    /// A box instead of a plane: `x0,x1,y0,y1,z0,z1` (m); written as one EXR layer per z slice.
    #[arg(long = "box", value_delimiter = ',', allow_hyphen_values = true)]
    pub box_extent: Option<Vec<f64>>,
    /// Samples `WxH` for a plane, `NXxNYxNZ` for a box (pixel centres).
    #[arg(long, default_value = "512x512")]
    pub resolution: String,
    /// Comma list of: b, jacobian, grad, force.
    #[arg(long, default_value = "b")]
    pub quantities: String,
    /// Robot radius for --quantities force, m (the paper's 250 um sphere).
    #[arg(long, default_value_t = 250e-6)]
    pub robot_radius: f64,
    /// Robot saturation magnetisation for the force, A/m (saturated, aligned with B).
    #[arg(long, default_value_t = 1.0e6)]
    pub robot_ms: f64,
    /// Evaluation engine.
    #[arg(long, value_parser = choice::<Backend>(), default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// The output folder and the figures' formats.
    #[command(flatten)]
    pub output: super::args::OutputArgs,
    /// Skip the check that the estimated output (uncompressed float32 channels) fits the
    /// free disk space.
    #[arg(long)]
    pub no_disk_check: bool,
    /// Keep every finished chunk in OUT/.magswarm-resume-field/ so that an interrupted or
    /// killed run, rerun with the same arguments and --resume, continues where it stopped
    /// (and writes the same bytes). Needs disk for the raw float32 chunks; docs/output.md.
    #[arg(long)]
    pub resume: bool,
    /// EXR block compression, all lossless (the values below); sizes and times:
    /// docs/output.md.
    #[arg(long, value_parser = choice::<ExrCompression>(), default_value_t = ExrCompression::Zip)]
    pub exr_compression: ExrCompression,
    /// Level of zip and zips blocks: 0 (the default, the fastest: the block's channel lines
    /// that repeat others, such as the Jacobian's symmetric half, are matched and nothing else
    /// searched) or deflate's 1 (fast) to 9 (the smallest); any EXR reader reads every level.
    /// Sizes and times: docs/output.md.
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=9))]
    pub exr_zip_level: Option<u8>,
    /// Points evaluated per chunk (whole rows); the unit of progress and of --resume.
    /// Default: a sixteenth of the map, at least 262144 and at most what the engine allows
    /// (GPU: 1 Mi points or the device's buffer limits; CPU: 262144); docs/output.md.
    #[arg(long)]
    pub chunk_points: Option<usize>,
    /// What the GPU kernel's plan minimises (the values below); both are within the same
    /// tolerances of the f64 field; docs/gpu.md, "Long rows only where they pay".
    #[arg(long, value_parser = choice::<PlanGoal>(), default_value_t = PlanGoal::SingleRun)]
    pub plan: PlanGoal,
}

/// The deflate level, where the compression deflates (`None` for the others); a level asked
/// of a compression that has none is refused rather than ignored.
fn zip_level_of(args: &FieldArgs) -> anyhow::Result<Option<u8>> {
    match (args.exr_compression, args.exr_zip_level) {
        (ExrCompression::Zip | ExrCompression::Zips, level) => {
            Ok(Some(level.unwrap_or(DEFAULT_ZIP_LEVEL)))
        }
        (_, None) => Ok(None),
        (other, Some(level)) => bail!(
            "--exr-zip-level {level} applies to --exr-compression zip or zips, not {}: \
             drop --exr-zip-level or choose zip",
            other.name()
        ),
    }
}

fn vec3_arg(name: &str, v: &Option<Vec<f64>>) -> anyhow::Result<Option<DVec3>> {
    match v {
        None => Ok(None),
        Some(v) if v.len() == 3 && v.iter().all(|x| x.is_finite()) => {
            Ok(Some(DVec3::new(v[0], v[1], v[2])))
        }
        Some(v) => bail!("--{name} must be three finite numbers x,y,z, got {v:?}"),
    }
}

/// The plane and a description of it for titles.
fn plane_of(args: &FieldArgs) -> anyhow::Result<(Plane, String, String, String)> {
    let origin = vec3_arg("origin", &args.origin)?;
    let u = vec3_arg("u-axis", &args.u_axis)?;
    let v = vec3_arg("v-axis", &args.v_axis)?;
    match (origin, u, v) {
        (None, None, None) => {
            if !args.offset.is_finite() {
                bail!("--offset must be finite, got {}", args.offset);
            }
            let (name, normal, ul, vl) = match args.plane {
                AxisPlane::Xz => ("xz", "y", "x (cm)", "z (cm)"),
                AxisPlane::Xy => ("xy", "z", "x (cm)", "y (cm)"),
                AxisPlane::Yz => ("yz", "x", "y (cm)", "z (cm)"),
            };
            Ok((
                args.plane.plane(args.offset),
                format!("{name}-plane, {normal} = {} cm", args.offset * 100.0),
                ul.into(),
                vl.into(),
            ))
        }
        (Some(o), Some(u), Some(v)) => {
            let plane = Plane::new(o, u, v).with_context(|| {
                format!(
                    "--u-axis {:?} and --v-axis {:?} must be non-zero and not parallel",
                    u.to_array(),
                    v.to_array()
                )
            })?;
            Ok((
                plane,
                "custom plane".into(),
                "u (cm)".into(),
                "v (cm)".into(),
            ))
        }
        _ => bail!("a custom plane needs all of --origin, --u-axis and --v-axis"),
    }
}

/// What the map covers: a plane, or a box as a stack of xy-slices at pixel-centre z values.
struct MapGrid {
    /// The z of each slice of a box.
    box_z: Option<Vec<f64>>,
    /// The plane (of a box: the first slice).
    grid: PlaneGrid,
    /// The plane's description for titles.
    desc: String,
    /// Axis labels of the heat map.
    u_label: String,
    /// Second axis label.
    v_label: String,
}

impl MapGrid {
    /// Layers of the map (slices of a box, or 1).
    fn layers(&self) -> usize {
        self.box_z.as_ref().map_or(1, Vec::len)
    }
}

/// The grid from `--plane`/`--origin`/`--box`, `--u-range`, `--v-range` and `--resolution`.
fn map_grid(args: &FieldArgs) -> anyhow::Result<MapGrid> {
    let map = match &args.box_extent {
        None => {
            let (plane, desc, u_label, v_label) = plane_of(args)?;
            let u_range = args.ranges.u()?;
            let v_range = args.ranges.v()?;
            let (nu, nv) = parse_resolution(&args.resolution)?;
            let grid = PlaneGrid {
                plane,
                u_range,
                v_range,
                nu,
                nv,
            };
            MapGrid {
                box_z: None,
                grid,
                desc,
                u_label,
                v_label,
            }
        }
        Some(b) => {
            let BoxGrid { slice0: grid, z } = super::args::box_arg(b, &args.resolution)?;
            MapGrid {
                box_z: Some(z),
                grid,
                desc: String::new(),
                u_label: "x (cm)".into(),
                v_label: "y (cm)".into(),
            }
        }
    };
    let (nu, nv) = (map.grid.nu, map.grid.nv);
    if nu > 65_536 || nv > 65_536 {
        bail!("--resolution {nu}x{nv}: at most 65536 samples per side");
    }
    Ok(map)
}

/// `--quantities`, without repeats, in the order given.
fn quantities_of(args: &FieldArgs) -> anyhow::Result<Vec<Quantity>> {
    let mut quantities = Vec::new();
    for q in args.quantities.split(',') {
        let q = Quantity::parse(q).with_context(|| {
            format!("--quantities: unknown quantity `{q}`; choose from b, jacobian, grad, force")
        })?;
        if !quantities.contains(&q) {
            quantities.push(q);
        }
    }
    Ok(quantities)
}

/// The robot of `--quantities force` (a saturated sphere aligned with B).
fn robot_of(args: &FieldArgs) -> anyhow::Result<RobotModel> {
    if !(args.robot_radius.is_finite() && args.robot_radius > 0.0) {
        bail!(
            "--robot-radius must be a positive length in metres, got {}",
            args.robot_radius
        );
    }
    if !(args.robot_ms.is_finite() && args.robot_ms > 0.0) {
        bail!(
            "--robot-ms must be a positive magnetisation in A/m, got {}",
            args.robot_ms
        );
    }
    Ok(RobotModel {
        volume: 4.0 / 3.0 * std::f64::consts::PI * args.robot_radius.powi(3),
        model: MagnetizationModel::SaturatedAligned { ms: args.robot_ms },
    })
}

/// Refuses a map that cannot fit the free disk space (unless `--no-disk-check`).
fn check_disk(args: &FieldArgs, quantities: &[Quantity], map: &MapGrid) -> anyhow::Result<()> {
    if args.no_disk_check {
        return Ok(());
    }
    // Upper bound: every channel as uncompressed float32 (ZIP usually halves it).
    let channels: usize = quantities.iter().map(|q| q.channels().len()).sum();
    // --resume keeps the raw chunks (channels and |B|) beside the map until it is done.
    let kept = if args.resume { channels + 1 } else { 0 };
    let bytes = (map.grid.len() * map.layers() * (channels + kept)) as u64 * 4 + (1 << 20);
    if bytes > 1 << 30 {
        log::info!(
            "this map writes up to {} (uncompressed estimate)",
            magswarm::output::budget::human(bytes)
        );
    }
    magswarm::output::budget::check_disk(
        &format!("field --resolution {}", args.resolution),
        &args.output.out,
        bytes,
        "choose a smaller --resolution or fewer --quantities",
    )?;
    Ok(())
}

/// The field engine for these quantities (their pipelines compiled).
pub fn field_engine<'e>(
    args: &FieldArgs,
    engine: &'e Engine,
    quantities: &[Quantity],
) -> anyhow::Result<FieldEngine<'e>> {
    let mut field = FieldEngine::new(engine)?.with_goal(args.plan);
    if quantities
        .iter()
        .any(|q| matches!(q, Quantity::Grad | Quantity::Force))
    {
        field = field.with_derived()?;
    }
    Ok(field)
}

/// The points per chunk of a map (whole rows) on `field`.
fn map_chunk(
    args: &FieldArgs,
    field: &FieldEngine<'_>,
    n_magnets: usize,
    (nu, map_points): (usize, usize),
) -> anyhow::Result<usize> {
    if args.chunk_points == Some(0) {
        bail!("--chunk-points must be at least 1 (it is rounded up to whole rows)");
    }
    if let (Some(c), Some(limit)) = (args.chunk_points, field.max_chunk(n_magnets)) {
        if c > limit {
            bail!(
                "--chunk-points {c}: this device and scene allow at most {limit} points per chunk"
            );
        }
    }
    let requested = args
        .chunk_points
        .unwrap_or_else(|| default_map_chunk(map_points, field.default_chunk(n_magnets)));
    Ok((requested / nu).max(1) * nu)
}

/// What the maps of one `field` run share: the device, opened by the first map where it would
/// open for a map of its own (after its scene and grid are checked), and the compiled field
/// engine.
pub struct SharedDevice<'e> {
    /// The engine, once the first map has opened it.
    pub engine: &'e std::cell::OnceCell<Engine>,
    /// The field engine, made by the first map.
    pub field: Option<FieldEngine<'e>>,
}

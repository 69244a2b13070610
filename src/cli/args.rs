//! Flag parsing shared by the subcommands: resolutions, ranges, coordinate planes, the swarm
//! sections of a scene and the flags that override them. Subcommands import from here, never
//! from each other.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use glam::DVec3;

use super::choices::{choice, Backend};

use magswarm::analysis::Plane;
use magswarm::grid::BoxGrid;
use magswarm::scene::Scene;
use magswarm::swarm::model::{FieldEvaluation, SwarmSpec};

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

/// The box of `--box x0,x1,y0,y1,z0,z1` (m) sampled `NXxNYxNZ` (`--resolution`), shared by
/// `field --box` and `bench field --box` so that both mean the same points.
pub fn box_arg(extent: &[f64], resolution: &str) -> anyhow::Result<BoxGrid> {
    if extent.len() != 6 {
        bail!("--box must be six numbers x0,x1,y0,y1,z0,z1 (metres), got {extent:?}");
    }
    let x = range_arg("box x", &extent[0..2])?;
    let y = range_arg("box y", &extent[2..4])?;
    let z = range_arg("box z", &extent[4..6])?;
    let dims: Vec<&str> = resolution.split(['x', 'X']).collect();
    if dims.len() != 3 {
        bail!("--resolution for a box must be NXxNYxNZ, e.g. 512x512x512, got `{resolution}`");
    }
    let mut n = [0usize; 3];
    for ((n, d), name) in n.iter_mut().zip(&dims).zip(["NX", "NY", "NZ"]) {
        *n = d.trim().parse().with_context(|| {
            format!("--resolution {resolution}: {name} `{d}` is not a whole number")
        })?;
        if *n == 0 || *n > 65_536 {
            bail!("--resolution {resolution}: {name} must be 1 to 65536 samples, got {n}");
        }
    }
    Ok(BoxGrid::new(x, y, z, n))
}

/// A `min,max` range flag, validated: two finite numbers with min < max (metres).
pub fn range_arg(name: &str, r: &[f64]) -> anyhow::Result<[f64; 2]> {
    if r.len() != 2 || !r.iter().all(|v| v.is_finite()) || r[0] >= r[1] {
        anyhow::bail!(
            "--{name} must be two finite numbers min,max with min < max (metres), got {r:?}"
        );
    }
    Ok([r[0], r[1]])
}

/// `--u-range` and `--v-range`: the window of a plane, in its coordinates (m). The defaults
/// cover the paper's Fig. 2 view of the xz-plane: x in [-3, 3] cm, z in [2, 10] cm.
/// The engine of a swarm run, shared by `swarm` and `basin`.
#[derive(Debug, Clone, Args)]
pub struct SwarmEngineArgs {
    /// Engine.
    #[arg(long, value_parser = choice::<Backend>(), default_value_t = Backend::Auto)]
    pub backend: Backend,
    /// Steps per GPU dispatch where every robot's field is evaluated directly (1 to 65536,
    /// within the device's limit; default: about 2 M robot steps a dispatch). Results do not
    /// depend on it (docs/gpu.md, "Many steps per dispatch").
    #[arg(long)]
    pub steps_per_dispatch: Option<u32>,
}

impl SwarmEngineArgs {
    /// The swarm engines these flags ask for.
    pub fn engines(&self) -> anyhow::Result<magswarm::engine::SwarmEngines> {
        Ok(super::swarm_engines(self.backend)?
            .with_steps_per_dispatch(steps_per_dispatch(self.steps_per_dispatch)?))
    }
}

/// Where a run writes, shared by every command that writes a folder: the folder and the
/// formats of its figures.
#[derive(Debug, Clone, Args)]
pub struct OutputArgs {
    /// Figure formats, comma-separated: png, svg (text as text, for papers) or png,svg.
    #[arg(long, default_value = "png")]
    pub format: super::figure_out::Formats,
    /// Output folder (created if missing; the run's files are moved into it once they are all
    /// written, and `optimize` resumes from what its folder holds).
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, Clone, Args)]
pub struct PlaneRanges {
    /// Range of the first in-plane coordinate, m: `min,max`.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "-0.03,0.03",
        allow_hyphen_values = true
    )]
    pub u_range: Vec<f64>,
    /// Range of the second in-plane coordinate, m: `min,max`.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "0.02,0.10",
        allow_hyphen_values = true
    )]
    pub v_range: Vec<f64>,
}

impl PlaneRanges {
    /// The first range, checked.
    pub fn u(&self) -> anyhow::Result<[f64; 2]> {
        range_arg("u-range", &self.u_range)
    }

    /// The second range, checked.
    pub fn v(&self) -> anyhow::Result<[f64; 2]> {
        range_arg("v-range", &self.v_range)
    }
}

/// A coordinate plane of the actuator frame.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum AxisPlane {
    /// u = x, v = z, at y = offset (the paper's workspace plane).
    Xz,
    /// u = x, v = y, at z = offset.
    Xy,
    /// u = y, v = z, at x = offset.
    Yz,
}

impl AxisPlane {
    /// The plane at `offset` along its normal axis.
    pub fn plane(self, offset: f64) -> Plane {
        match self {
            Self::Xz => Plane::xz(offset),
            Self::Xy => Plane {
                origin: DVec3::new(0.0, 0.0, offset),
                u: DVec3::X,
                v: DVec3::Y,
            },
            Self::Yz => Plane {
                origin: DVec3::new(offset, 0.0, 0.0),
                u: DVec3::Y,
                v: DVec3::Z,
            },
        }
    }
}

/// The scene's swarm sections, or an error that says what to add.
pub fn swarm_spec(scene: &Scene) -> anyhow::Result<SwarmSpec> {
    match &scene.swarm {
        Some(s) => {
            let r = s.populations.iter().map(|p| p.radius).fold(0.0, f64::max);
            for i in s.workspace.magnets_cut(&scene.actuator, r) {
                eprintln!(
                    "warning: the workspace intersects actuator.magnet[{i}]: robots there would \
                     lie inside the magnet; move [workspace] origin or shrink its boundary"
                );
            }
            Ok(s.clone())
        }
        None => bail!(
            "scene `{}` has no `[workspace]` section; add `[workspace]` (origin, normal, boundary) \
             and `[[robots]]` (see scenes/paper_actuator.toml)",
            scene.origin
        ),
    }
}

/// The scene of `--scene` (the embedded default without one) and its swarm, with
/// `--duration` applied under the same check as the scene key.
pub fn load_swarm(
    scene: Option<&std::path::Path>,
    duration: Option<f64>,
) -> anyhow::Result<(Scene, SwarmSpec)> {
    let scene = super::load_scene(scene)?;
    let mut spec = swarm_spec(&scene)?;
    if let Some(d) = duration {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration must be a positive number of seconds, got {d}");
        }
        spec.simulation.duration = d;
        spec.simulation
            .check_steps("--duration")
            .map_err(anyhow::Error::msg)?;
    }
    Ok((scene, spec))
}

/// The `--field` value: `auto`, `interpolated` or `direct`.
pub fn parse_field_evaluation(s: &str) -> anyhow::Result<FieldEvaluation> {
    FieldEvaluation::from_name(s).ok_or_else(|| {
        anyhow::anyhow!("--field is \"{s}\"; expected \"auto\", \"interpolated\" or \"direct\"")
    })
}

/// `--steps-per-dispatch`, checked against the largest any device takes (the device's own
/// limit is checked when its run is made).
pub fn steps_per_dispatch(k: Option<u32>) -> anyhow::Result<Option<u32>> {
    match k {
        Some(k) => magswarm::gpu::swarm::check_steps_per_dispatch(k)
            .map(Some)
            .map_err(|m| anyhow::anyhow!("--steps-per-dispatch {m}")),
        None => Ok(None),
    }
}

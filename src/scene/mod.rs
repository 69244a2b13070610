//! Scene files: TOML in SI units, parsed into physics parameters with errors that name the key.
//!
//! The format grows section by section (robots, medium, workspace and trajectories come with
//! later features); the `[[actuator.magnet]]` part is fixed so that other tools can write it.

pub mod actuator;
pub(crate) mod steering;
mod steering_control;
mod steering_path;
mod steering_uncertainty;
pub(crate) mod swarm;

pub use crate::io::toml_input::SceneError;
pub(crate) use crate::io::toml_input::{parse_toml, reader};

use crate::physics::Actuator;
use crate::steer::spec::SteerSpec;
use crate::swarm::model::SwarmSpec;
use reader::TableNode;

/// The default scene: the optimised four-magnet actuator (scenes/optimized_actuator.toml,
/// found by `magswarm optimize`, docs/sweeps.md), whose convergence point lies at the paper's
/// height and whose basin covers the whole workspace; embedded so that every command works
/// without `--scene`.
pub const DEFAULT_SCENE_TOML: &str = include_str!("../../scenes/optimized_actuator.toml");

/// The label used for the embedded scene in messages and manifests.
pub const DEFAULT_SCENE_ORIGIN: &str = "<embedded default: scenes/optimized_actuator.toml>";

/// The paper's starting actuator (docs/conventions.md; the default scene until 2026-12-17),
/// embedded for `demo`, which reproduces the paper's Fig. 2-4 with it.
pub const PAPER_SCENE_TOML: &str = include_str!("../../scenes/paper_actuator.toml");

/// The label of the embedded paper scene.
pub const PAPER_SCENE_ORIGIN: &str = "<embedded: scenes/paper_actuator.toml>";

/// A loaded, validated scene.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Where it came from (a path, or the embedded default's label).
    pub origin: String,
    /// Optional human-readable name.
    pub name: Option<String>,
    /// The magnets, in the actuator frame.
    pub actuator: Actuator,
    /// Robots, fluid, workspace and run settings, when the scene has a `[workspace]`.
    pub swarm: Option<SwarmSpec>,
    /// The frames and the steering run, when the scene has `[frames]` or `[steering]`.
    pub steering: Option<SteerSpec>,
    /// Non-fatal findings (overlapping magnets, normalised quaternions), for the user.
    pub warnings: Vec<String>,
}

impl Scene {
    /// Parses and validates scene text; `origin` names it in messages.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, SceneError> {
        let doc = parse_toml(text, origin)?;
        let root = TableNode::root(&doc);
        root.deny_unknown(&[
            "name",
            "description",
            "actuator",
            "medium",
            "robots",
            "workspace",
            "simulation",
            "frames",
            "steering",
        ])?;
        let name = match root.get("name") {
            Some(n) => Some(n.string()?.to_string()),
            None => None,
        };
        if let Some(d) = root.get("description") {
            d.string()?;
        }
        let mut warnings = Vec::new();
        let actuator_node = root.require_table(
            "actuator",
            "an `[actuator]` section with `[[actuator.magnet]]` entries",
        )?;
        let actuator = actuator::parse_actuator(&actuator_node, &mut warnings)?;
        let swarm = swarm::parse_swarm(&root, &actuator)?;
        let steering = steering::parse_steering(&root, origin, swarm.as_ref())?;
        Ok(Self {
            origin: origin.to_string(),
            name,
            actuator,
            swarm,
            steering,
            warnings,
        })
    }

    /// Reads a scene file.
    pub fn from_path(path: &std::path::Path) -> Result<Self, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// The embedded default scene (the optimised actuator).
    pub fn default_scene() -> Self {
        Self::from_toml_str(DEFAULT_SCENE_TOML, DEFAULT_SCENE_ORIGIN)
            .expect("the embedded default scene is valid (tested)")
    }

    /// The embedded paper scene: the paper's starting actuator (Fig. 2-4).
    pub fn paper_scene() -> Self {
        Self::from_toml_str(PAPER_SCENE_TOML, PAPER_SCENE_ORIGIN)
            .expect("the embedded paper scene is valid (tested)")
    }

    /// The scene's steering run: its `[frames]` and `[steering]`, or, when it has neither,
    /// the defaults (every frame the actuator's start frame, one goal at the workspace's
    /// origin, open loop). Needs a `[workspace]` and a `[[robots]]` population.
    pub fn steering_spec(&self) -> Result<SteerSpec, SceneError> {
        if let Some(s) = &self.steering {
            return Ok(s.clone());
        }
        let mut doc = toml::Table::new();
        doc.insert("steering".into(), toml::Value::Table(toml::Table::new()));
        steering::parse_steering(&TableNode::root(&doc), &self.origin, self.swarm.as_ref())?
            .ok_or_else(|| SceneError::invalid("steering", "missing"))
    }

    /// `path` if given, else the embedded default.
    pub fn load(path: Option<&std::path::Path>) -> Result<Self, SceneError> {
        match path {
            Some(p) => Self::from_path(p),
            None => Ok(Self::default_scene()),
        }
    }
}

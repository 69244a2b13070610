//! The command-line interface: one file per subcommand. Thin: parsing, messages, files.

pub mod backend;
pub mod bench;
pub mod calibrate;
pub mod cpoint;
pub mod demo;
pub mod eval;
pub mod field;
pub mod info;

use std::path::Path;

use anyhow::Context;

use magswarm::scene::Scene;

/// Loads `--scene` (or the embedded default) and prints its warnings on stderr.
pub fn load_scene(path: Option<&Path>) -> anyhow::Result<Scene> {
    let scene = Scene::load(path).context("cannot load the scene")?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    Ok(scene)
}

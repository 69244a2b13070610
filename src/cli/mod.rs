//! The command-line interface: one file per subcommand. Thin: parsing, messages, files.

pub mod args;
pub mod basin;
pub mod bench;
pub mod calibrate;
mod calibrate_detect;
pub mod choices;
pub mod cpoint;
pub mod demo;
pub mod eval;
pub mod field;
pub mod field_batch;
pub mod figure_out;
pub mod info;
pub mod logger;
pub mod optimize;
pub mod progress;
pub mod steer;
mod steer_law;
pub mod steer_run;
pub mod swarm;
pub mod sweep;

use std::path::Path;

use anyhow::Context;

use self::choices::Backend;
use magswarm::engine::{Engine, SwarmEngine, SwarmEngines};
use magswarm::physics::Actuator;
use magswarm::scene::Scene;
use magswarm::swarm::run::SwarmSetup;

/// Resolves `--backend` (the engine layer's policy) and prints its note, if any.
pub fn engine(backend: Backend) -> anyhow::Result<Engine> {
    let (engine, note) = Engine::resolve(backend).context("--backend")?;
    if let Some(n) = note {
        log::info!("{n}");
    }
    Ok(engine)
}

/// The swarm engines of `--backend`, their notes printed.
pub fn swarm_engines(backend: Backend) -> anyhow::Result<SwarmEngines> {
    let (engines, notes) = SwarmEngines::new(backend).context("--backend")?;
    for n in notes {
        log::info!("{n}");
    }
    Ok(engines)
}

/// A swarm engine at `setup`'s initial state, a fallback note printed.
pub fn swarm_engine<'a>(
    engines: &'a SwarmEngines,
    actuator: &Actuator,
    setup: &SwarmSetup,
) -> anyhow::Result<SwarmEngine<'a>> {
    let (engine, note) = engines.swarm_engine(actuator, setup)?;
    if let Some(n) = note {
        log::info!("{n}");
    }
    Ok(engine)
}

/// The text of `--scene` (or of the embedded default): what a design's bindings edit.
pub fn scene_text(path: Option<&Path>) -> anyhow::Result<String> {
    match path {
        Some(p) => std::fs::read_to_string(p)
            .with_context(|| format!("cannot read scene file `{}`", p.display())),
        None => Ok(magswarm::scene::DEFAULT_SCENE_TOML.to_string()),
    }
}

/// The inputs of `sweep` and `optimize`: the base scene and its text, the design space, and
/// the swarm engines of its basin metric (a GPU is opened only when the design has a basin;
/// `auto` chooses by the basin's robot count).
pub struct StudyInputs {
    /// The base scene.
    pub scene: Scene,
    /// Its text.
    pub scene_text: String,
    /// The design space.
    pub space: magswarm::sweep::DesignSpace,
    /// The engines of the basin metric.
    pub engines: SwarmEngines,
}

impl StudyInputs {
    /// Loads `--scene` and `--design` and resolves `--backend` for basins of `batch` designs
    /// at a time, printing notes; refuses a study whose `rows` rows and `batch` designs in
    /// flight would not fit in memory (`hint` says what to lower) before opening any engine.
    pub fn load(
        scene: Option<&Path>,
        design: &Path,
        backend: Backend,
        (batch, rows): (usize, u64),
        hint: &str,
    ) -> anyhow::Result<Self> {
        let loaded = load_scene(scene)?;
        let text = scene_text(scene)?;
        let space = magswarm::sweep::DesignSpace::from_path(design)?;
        magswarm::output::budget::check_memory(
            &format!("a study of {rows} design(s), {batch} at a time"),
            magswarm::sweep::memory_estimate(&space, batch, rows),
            hint,
        )?;
        let backend = match &space.metrics.basin {
            Some(_) => backend,
            None => Backend::Cpu,
        };
        Ok(Self {
            scene: loaded,
            scene_text: text,
            space,
            engines: swarm_engines(backend)?,
        })
    }

    /// The study these inputs make.
    pub fn study(&self) -> magswarm::sweep::Study<'_> {
        magswarm::sweep::Study {
            space: &self.space,
            scene_text: &self.scene_text,
            scene: &self.scene,
        }
    }
}

/// Loads `--scene` (or the embedded default) and prints its warnings on stderr.
pub fn load_scene(path: Option<&Path>) -> anyhow::Result<Scene> {
    let scene = Scene::load(path).context("cannot load the scene")?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    Ok(scene)
}

/// The staged output folder of `--out`, with a message naming the flag when it cannot be made.
/// `inputs` are files the run reads: no output file may replace one of them.
pub fn staged_out(
    out: &Path,
    inputs: &[&Path],
) -> anyhow::Result<magswarm::output::staged::StagedDir> {
    let mut staged = magswarm::output::staged::StagedDir::create(out)
        .with_context(|| format!("--out {}: cannot create the output folder", out.display()))?;
    for input in inputs {
        staged.protect(input);
    }
    Ok(staged)
}

/// Finishes a run: writes its `manifest.json` and moves the staged files into place; returns
/// the files written.
pub fn finish_run(
    mut staged: magswarm::output::staged::StagedDir,
    manifest: &serde_json::Value,
) -> anyhow::Result<Vec<std::path::PathBuf>> {
    staged.write_manifest(manifest)?;
    commit(staged)
}

/// Moves the staged files into place, saying on stderr which existing files were replaced
/// (magswarm replaces outputs of earlier runs, as compilers and plotting tools do; docs/output.md).
pub fn commit(
    staged: magswarm::output::staged::StagedDir,
) -> anyhow::Result<Vec<std::path::PathBuf>> {
    let replaced = staged.existing_targets();
    let files = staged.commit().context("--out: nothing was written")?;
    if !replaced.is_empty() {
        let names: Vec<String> = replaced
            .iter()
            .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .collect();
        let dir = replaced[0].parent().unwrap_or(Path::new("."));
        log::info!(
            "replaced {} existing file(s) in {}: {}",
            replaced.len(),
            dir.display(),
            names.join(", ")
        );
    }
    Ok(files)
}

/// The scene file of `--scene`, if any, as the list of inputs an output must not replace.
pub fn scene_inputs(scene: &Option<std::path::PathBuf>) -> Vec<&Path> {
    scene.iter().map(std::path::PathBuf::as_path).collect()
}

/// Writes `value` as pretty JSON to the staged file `name` (atomically).
pub fn write_json(
    staged: &mut magswarm::output::staged::StagedDir,
    name: &str,
    value: &serde_json::Value,
) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(value).unwrap_or_default();
    magswarm::output::write_atomic(&staged.file(name), |w| w.write_all(text.as_bytes()))?;
    Ok(())
}

/// A manifest: the entries every output folder of one scene shares (version, command, scene,
/// engine), then `extra`'s.
pub fn manifest(scene: &Scene, engine: &Engine, extra: serde_json::Value) -> serde_json::Value {
    let mut m = serde_json::json!({
        "magswarm_version": env!("CARGO_PKG_VERSION"),
        "command": std::env::args().collect::<Vec<_>>(),
        "scene": scene.origin,
        "scene_name": scene.name,
        "backend": engine.backend_name(),
        "adapter": engine.adapter(),
        "precision": engine.precision(),
    });
    if let (Some(base), serde_json::Value::Object(more)) = (m.as_object_mut(), extra) {
        base.extend(more);
    }
    m
}

//! `magswarm field` with several scenes: every map on one device, its pipelines compiled
//! once, each scene into its own folder under `--out` (docs/gpu.md, "Fixed costs of a run").

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};

use super::field::{run_map, FieldArgs, SharedDevice};

/// Runs `field`: one map, or one per scene of several `--scene` (files or folders of them).
pub fn run(args: &FieldArgs) -> anyhow::Result<()> {
    let scenes = scene_list(&args.scenes)?;
    let engine = std::cell::OnceCell::new();
    let mut shared = SharedDevice {
        engine: &engine,
        field: None,
    };
    if scenes.len() <= 1 {
        let mut one = args.clone();
        one.scene = scenes.into_iter().next();
        return run_map(&one, &mut shared);
    }
    if args.resume {
        bail!(
            "--resume continues one map: give one --scene (this run has {})",
            scenes.len()
        );
    }
    let outs = folders(&args.output.out, &scenes)?;
    // Every scene read before the first map: a bad one fails the run with no map written.
    for s in &scenes {
        magswarm::scene::Scene::load(Some(s))
            .with_context(|| format!("--scene {}: cannot load the scene", s.display()))?;
    }
    let t = Instant::now();
    for (scene, out) in scenes.iter().zip(outs) {
        let mut one = args.clone();
        one.scene = Some(scene.clone());
        one.output.out = out;
        run_map(&one, &mut shared).with_context(|| format!("--scene {}", scene.display()))?;
    }
    eprintln!(
        "field: {} maps on one device in {:.2} s -> {}",
        scenes.len(),
        t.elapsed().as_secs_f64(),
        args.output.out.display()
    );
    Ok(())
}

/// The scene files of `--scene`: files as given, folders as their `.toml` files in name order.
fn scene_list(given: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in given {
        if !p.is_dir() {
            out.push(p.clone());
            continue;
        }
        let mut found: Vec<PathBuf> = std::fs::read_dir(p)
            .with_context(|| format!("--scene {}: cannot read the folder", p.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|f| f.is_file() && f.extension().is_some_and(|x| x == "toml"))
            .collect();
        if found.is_empty() {
            bail!("--scene {}: the folder holds no .toml scene", p.display());
        }
        found.sort();
        out.extend(found);
    }
    Ok(out)
}

/// Each scene's folder under `out`, named by its file's stem; two scenes of one stem are
/// refused (their maps would share a folder).
fn folders(out: &Path, scenes: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut seen: Vec<(String, &PathBuf)> = Vec::new();
    for s in scenes {
        let stem = s
            .file_stem()
            .map(|n| n.to_string_lossy().into_owned())
            .filter(|n| !n.is_empty())
            .with_context(|| format!("--scene {}: not a file name", s.display()))?;
        if let Some((_, other)) = seen.iter().find(|(n, _)| *n == stem) {
            bail!(
                "--scene {} and --scene {} would both be mapped into {}; rename one",
                other.display(),
                s.display(),
                out.join(&stem).display()
            );
        }
        seen.push((stem, s));
    }
    Ok(seen.into_iter().map(|(n, _)| out.join(n)).collect())
}

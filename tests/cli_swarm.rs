//! `magswarm swarm`, `basin` and `bench swarm` end to end on small scenes: file formats,
//! manifests, and bad requests (clear error, non-zero exit, no output folder).

use crate::common;
use crate::common::{assert_says, cli, magswarm};

use std::path::{Path, PathBuf};

/// The default scene with 24 robots and 0.2 s.
fn small_scene(dir: &Path) -> String {
    let text = magswarm::scene::DEFAULT_SCENE_TOML
        .replace("count = 200", "count = 24")
        .replace("duration = 10.0 ", "duration = 0.2 ");
    let p = dir.join("small.toml");
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

/// A scratch folder holding the small scene, for runs that must succeed.
struct Small {
    dir: tempfile::TempDir,
    scene: String,
}

impl Small {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let scene = small_scene(dir.path());
        Self { dir, scene }
    }

    /// `magswarm WORDS --scene SMALL --out DIR/NAME`, which must succeed: the output folder
    /// and what the run printed.
    fn run(&self, words: &str, name: &str) -> (PathBuf, std::process::Output) {
        let out = self.dir.path().join(name);
        let o = cli(words).scene(&self.scene).out(&out).ok();
        (out, o)
    }
}

fn check_swarm_outputs(out: &Path, robots: usize) {
    let final_csv = std::fs::read_to_string(out.join("final.csv")).unwrap();
    let mut lines = final_csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "robot,x,y,z,vx,vy,vz,converged,t_converge"
    );
    assert_eq!(lines.count(), robots);
    let traj = std::fs::read_to_string(out.join("trajectories.csv")).unwrap();
    assert_eq!(traj.lines().next().unwrap(), "robot,t,x,y,z,vx,vy,vz");
    let manifest = common::read_manifest(out);
    for key in [
        "magswarm_version",
        "scene",
        "backend",
        "adapter",
        "precision",
        "timings_s",
    ] {
        assert!(manifest.get(key).is_some(), "manifest lacks {key}");
    }
    let shape = manifest["trajectories_bin"]["shape"].as_array().unwrap();
    let frames = shape[0].as_u64().unwrap() as usize;
    assert_eq!(shape[1].as_u64().unwrap() as usize, robots);
    let bin = std::fs::metadata(out.join("trajectories.bin"))
        .unwrap()
        .len() as usize;
    assert_eq!(bin, frames * robots * 6 * 4);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "fraction_converged",
        "t_converge_median_s",
        "t_converge_p95_s",
        "convergence_point_m",
    ] {
        assert!(summary.get(key).is_some(), "summary lacks {key}");
    }
    let png = std::fs::read(out.join("trajectories.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn swarm_writes_states_trajectories_summary_and_figure() {
    let small = Small::new();
    let (out, _) = small.run("swarm --backend cpu --format png,svg", "cpu");
    check_swarm_outputs(&out, 24);
    common::assert_svg_says(
        &out.join("trajectories.svg"),
        &[
            "x (cm)",
            "z (cm)",
            "|F| in the plane (µN)",
            "robot paths",
            "final positions",
            "convergence point",
            "zero-force arc",
            "workspace outline",
        ],
    );
    // The same run again gives the same bytes (seeded, deterministic).
    let (out2, _) = small.run("swarm --backend cpu", "cpu2");
    for f in [
        "final.csv",
        "trajectories.bin",
        "trajectories.csv",
        "trajectories.png",
    ] {
        assert_eq!(
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(out2.join(f)).unwrap(),
            "{f} differs between identical runs"
        );
    }
    if common::gpu("swarm_writes_states_trajectories_summary_and_figure").is_some() {
        let (g, _) = small.run("swarm --backend gpu", "gpu");
        check_swarm_outputs(&g, 24);
    }
}

#[test]
fn basin_writes_map_exr_and_summary() {
    let small = Small::new();
    let (out, _) = small.run(
        "basin --resolution 9x6 --duration 0.5 --tolerance 2e-3 --backend cpu",
        "basin",
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["cells"], serde_json::json!([9, 6]));
    let n_valid = summary["cells_in_workspace"].as_u64().unwrap();
    let n_conv = summary["cells_converged"].as_u64().unwrap();
    assert!(n_valid == 54 && n_conv <= n_valid);
    // The cell at the convergence point converges within 2 mm at once.
    assert!(n_conv >= 1, "{summary}");
    let img = exr::prelude::read_first_flat_layer_from_file(out.join("basin.exr")).unwrap();
    assert_eq!(img.layer_data.size.width(), 9);
    let names: Vec<String> = img
        .layer_data
        .channel_data
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    for c in ["converged", "t_converge", "x_final", "y_final", "z_final"] {
        assert!(
            names.iter().any(|n| n == c),
            "missing channel {c}: {names:?}"
        );
    }
    assert!(out.join("basin.png").exists() && out.join("manifest.json").exists());
}

#[test]
fn bench_swarm_prints_robot_steps_per_second() {
    let o = cli("bench swarm --robots 500 --steps 2 --backend cpu --min-time 0 --field-resolution 64x64 --json").ok();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["robot_steps_per_second"].as_f64().unwrap() > 0.0);
    assert!(v["ratio_to_field"].as_f64().unwrap() > 0.0);
    assert!(v["ratio_to_field_at_robots"].as_f64().unwrap() > 0.0);
    assert_eq!(v["backend"], "cpu");
    assert!(v["field_evaluation"]
        .as_str()
        .unwrap()
        .starts_with("direct"));
    // On the GPU, `--field interpolated` is used and reported.
    if common::gpu("bench_swarm_prints_robot_steps_per_second").is_some() {
        let o = cli("bench swarm --robots 500 --steps 2 --backend gpu --field interpolated --min-time 0 --field-resolution none --breakdown --json").ok();
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let how = v["field_evaluation"].as_str().unwrap();
        assert!(how.starts_with("interpolated over"), "{how}");
        // --breakdown: the two profiled steps stage by stage (the tile nodes' field once, then
        // the fused steps), adding up to the total.
        let b = &v["breakdown"];
        assert_eq!(b["steps"], 2);
        let stages = b["stages"].as_array().unwrap();
        let names: Vec<&str> = stages
            .iter()
            .map(|s| s["stage"].as_str().unwrap())
            .collect();
        for want in ["tile nodes", "fused steps"] {
            assert!(
                names.iter().any(|n| n.starts_with(want)),
                "{want}: {names:?}"
            );
        }
        let sum: f64 = stages.iter().map(|s| s["seconds"].as_f64().unwrap()).sum();
        let total = b["total_seconds"].as_f64().unwrap();
        assert!(
            (sum - total).abs() <= 1e-9 * total.max(1.0),
            "{sum} vs {total}"
        );
    }
    // --breakdown times GPU dispatches: refused on the CPU, saying what to change.
    let err = cli("bench swarm --robots 10 --backend cpu --breakdown").fails();
    assert_says(&err, &["--breakdown", "--backend gpu"]);
    // A bad --field value names the flag and the value.
    let err = cli("bench swarm --robots 10 --field fast").fails();
    assert_says(&err, &["--field", "fast"]);
}

#[test]
fn bad_swarm_requests_fail_without_output() {
    let dir = tempfile::tempdir().unwrap();
    // A scene without a workspace.
    let bare = dir.path().join("bare.toml");
    std::fs::write(
        &bare,
        "[[actuator.magnet]]\ndimension = [0.01, 0.01, 0.01]\npolarization = [0.0, 0.0, 1.0]\n",
    )
    .unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["swarm".into(), "--scene".into(), bare.display().to_string()],
            "[workspace]",
        ),
        (
            vec!["swarm".into(), "--duration".into(), "-1".into()],
            "--duration",
        ),
        (
            vec!["basin".into(), "--resolution".into(), "0x4".into()],
            "--resolution",
        ),
        (
            vec!["basin".into(), "--tolerance".into(), "0".into()],
            "--tolerance",
        ),
        (
            vec!["basin".into(), "--population".into(), "3".into()],
            "--population",
        ),
    ];
    for (k, (args, mention)) in cases.iter().enumerate() {
        let out = dir.path().join(format!("out{k}"));
        let mut a: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
        a.extend(["--backend", "cpu", "--out", out.to_str().unwrap()]);
        let o = magswarm(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{a:?} should fail");
        assert!(
            err.contains(mention),
            "{a:?}: `{err}` should mention {mention}"
        );
        assert!(!out.exists(), "{a:?} left an output folder");
    }
}

#[test]
fn auto_backend_runs_small_swarms_on_the_gpu_when_there_is_an_adapter() {
    let small = Small::new();
    let (out, o) = small.run("swarm", "auto");
    let manifest = common::read_manifest(&out);
    // A CPU adapter (lavapipe) counts: the interpolated field puts it ahead of the f64 path.
    let expected = match common::gpu("auto_backend_small_swarm") {
        Some(_) => "gpu",
        None => "cpu",
    };
    assert_eq!(
        manifest["backend"],
        expected,
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

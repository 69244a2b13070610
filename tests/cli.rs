//! The `magswarm` binary end to end: output format, round-tripping, errors and atomicity.

use crate::common;
use crate::common::{assert_says, cli, magswarm};

use std::path::Path;
use std::process::Command;

use glam::DVec3;
use magswarm::scene::Scene;

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

#[test]
fn eval_writes_round_trippable_field_and_jacobian() {
    let dir = tempfile::tempdir().unwrap();
    let actuator = Scene::default_scene().actuator;
    let points = [
        DVec3::new(0.0, 0.0, 0.05902),
        DVec3::new(0.01, -0.002, 0.04),
        actuator.magnets[0].position + DVec3::new(1e-4, 0.0, 0.0), // inside a magnet
        DVec3::new(1.0 / 3.0, 0.1, -0.25),
    ];
    let mut text = String::from("x,y,z\n");
    for p in &points {
        text += &format!("{:?},{:?},{:?}\n", p.x, p.y, p.z);
    }
    let pts = write(dir.path(), "p.csv", &text);
    let out = dir.path().join("o.csv");
    let o = cli("eval").points(&pts).out(&out).ok();
    assert!(String::from_utf8_lossy(&o.stderr).contains("1 point(s) lie inside a magnet"));
    let csv = std::fs::read_to_string(&out).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "x,y,z,bx,by,bz,jxx,jxy,jxz,jyx,jyy,jyz,jzx,jzy,jzz"
    );
    for (line, p) in lines.zip(&points) {
        let v: Vec<f64> = line.split(',').map(|f| f.parse().unwrap()).collect();
        assert_eq!(v.len(), 15);
        assert_eq!(
            [v[0], v[1], v[2]],
            p.to_array(),
            "points must round-trip exactly"
        );
        let f = actuator.field(*p);
        assert_eq!(
            [v[3], v[4], v[5]],
            f.b.to_array(),
            "B must round-trip exactly"
        );
        let rows = f.jacobian_rows();
        for i in 0..3 {
            for k in 0..3 {
                assert_eq!(v[6 + 3 * i + k], rows[i][k], "j{i}{k} = dB_{i}/dx_{k}");
            }
        }
    }
    // jxy = dBx/dy: check the column order against a central difference.
    let p = points[1];
    let h = 1e-6;
    let dbx_dy = (actuator.b(p + DVec3::Y * h).x - actuator.b(p - DVec3::Y * h).x) / (2.0 * h);
    let line1: Vec<f64> = csv
        .lines()
        .nth(2)
        .unwrap()
        .split(',')
        .map(|f| f.parse().unwrap())
        .collect();
    assert!((line1[7] - dbx_dy).abs() < 1e-6 * dbx_dy.abs().max(1e-3));
}

#[test]
fn malformed_points_name_the_line_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let pts = write(dir.path(), "p.csv", "x,y,z\n0,0,0.05\n0,0.01\n");
    let out = dir.path().join("o.csv");
    std::fs::write(&out, "previous contents").unwrap();
    let err = cli("eval").points(&pts).out(&out).fails();
    assert_says(&err, &["p.csv line 3", "expected 3 values"]);
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        "previous contents",
        "output was touched"
    );
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        2,
        "stray temporary files"
    );
}

#[test]
fn bad_scene_names_the_key_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write(dir.path(), "s.toml", "[[actuator.magnet]]\ndimension = [0.01, 0.01, 0.01]\npolarization = [0, 0, 1]\ncolor = 1\n");
    let pts = write(dir.path(), "p.csv", "x,y,z\n0,0,0.05\n");
    let out = dir.path().join("o.csv");
    let err = cli("eval").scene(&scene).points(&pts).out(&out).fails();
    assert_says(&err, &["actuator.magnet[0].color", "unknown key"]);
    assert!(!out.exists());
}

#[test]
fn missing_output_folder_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let pts = write(dir.path(), "p.csv", "x,y,z\n0,0,0.05\n");
    let out = dir.path().join("no/such/folder/o.csv");
    let err = cli("eval").points(&pts).out(&out).fails();
    assert_says(&err, &["does not exist", "no/such/folder"]);
}

#[test]
fn points_on_an_edge_are_nan_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write(dir.path(), "s.toml", common::CUBE_SCENE);
    let pts = write(dir.path(), "p.csv", "x,y,z\n0.01,0.01,0\n0,0,0.05\n");
    let out = dir.path().join("o.csv");
    let o = cli("eval").scene(&scene).points(&pts).out(&out).run();
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("1 point(s) lie exactly on a magnet edge"));
    let csv = std::fs::read_to_string(&out).unwrap();
    let row: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    assert!(row[3..].iter().all(|v| *v == "NaN"), "{row:?}");
}

/// The paper's starting actuator (a named scene since the optimised one became the default).
fn paper_scene() -> String {
    format!("{}/scenes/paper_actuator.toml", env!("CARGO_MANIFEST_DIR"))
}

fn cpoint_heights(args: &[&str]) -> Vec<f64> {
    let o = magswarm(args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    v["convergence_points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["position_m"][2].as_f64().unwrap())
        .collect()
}

#[test]
fn cpoint_finds_the_default_and_the_paper_convergence_points() {
    // The paper's actuator: magpylib's z = 0.05902 m (docs/conventions.md).
    let paper = paper_scene();
    let z = cpoint_heights(&["cpoint", "--scene", &paper, "--json"]);
    assert!(z.iter().any(|z| (z - 0.05902).abs() < 5e-5), "{z:?}");
    // The default (optimised) actuator: within 1 mm of the paper's 5.93 cm, and the CLI's
    // point is the library's.
    let z = cpoint_heights(&["cpoint", "--json"]);
    let scene = Scene::default_scene();
    let want = magswarm::swarm::run::workspace_convergence_point(
        &scene.actuator,
        &scene.swarm.as_ref().unwrap().workspace,
    )
    .unwrap()
    .position
    .z;
    assert!((want - 0.0593).abs() < 1e-3, "{want}");
    assert!(z.iter().any(|z| (z - want).abs() < 1e-9), "{z:?} vs {want}");
    let bad = cli("cpoint --u-range 0.02,-0.02").run();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr)
        .contains("--u-range must be two finite numbers min,max with min < max"));
}

/// The GPU engine through the CLI: eval agrees with the f64 path within the float32 tolerance
/// (2e-4 relative near magnets) and cpoint's GPU scan refines to the same point.
#[test]
fn gpu_backend_eval_and_cpoint() {
    if common::gpu("cli_gpu").is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("x,y,z\n");
    for k in 0..200 {
        let t = k as f64 / 200.0;
        text += &format!(
            "{},{},{}\n",
            -0.03 + 0.06 * t,
            0.001 * k as f64 / 200.0,
            0.02 + 0.08 * t
        );
    }
    let pts = write(dir.path(), "p.csv", &text);
    let read = |backend: &str| -> Vec<Vec<f64>> {
        let out = dir.path().join(format!("{backend}.csv"));
        cli("eval")
            .flag("--backend", backend)
            .points(&pts)
            .out(&out)
            .ok();
        std::fs::read_to_string(out)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect()
    };
    let (g, c) = (read("gpu"), read("cpu"));
    for (a, b) in g.iter().zip(&c) {
        let db = ((a[3] - b[3]).powi(2) + (a[4] - b[4]).powi(2) + (a[5] - b[5]).powi(2)).sqrt();
        let nb = (b[3].powi(2) + b[4].powi(2) + b[5].powi(2)).sqrt();
        assert!(db <= 2e-4 * nb, "gpu {a:?} vs cpu {b:?}");
    }
    let paper = paper_scene();
    let o = cli("cpoint --backend gpu")
        .scene(&paper)
        .words("--json")
        .run();
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["scan_backend"], "gpu");
    let z = v["convergence_points"][0]["position_m"][2]
        .as_f64()
        .unwrap();
    assert!((z - 0.05902).abs() < 5e-5, "{z}");
}

/// A reader that goes away (`magswarm cpoint | head -0`) ends the run quietly: no panic, no
/// backtrace on stderr. The pipe is closed before `cpoint` prints its first line (its scan
/// takes a tenth of a second or more), so the print meets a broken pipe.
#[test]
fn a_closed_stdout_ends_the_run_without_a_panic() {
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_magswarm"))
        .args(["cpoint", "--backend", "cpu"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start magswarm");
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = common::stderr_of(&out);
    assert!(!err.contains("panicked"), "{err}");
    assert!(!err.contains("backtrace"), "{err}");
}

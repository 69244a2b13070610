//! `magswarm sweep`: a sweep's rows equal what `basin` and `cpoint` report for each design's
//! scene; a sweep killed mid-run resumes without losing or redoing a finished design; shards
//! merged equal one process; bad inputs fail with the key or flag named and nothing written.
//! The Slurm array version of the shard check runs on real daemons in CI
//! (tools/slurm_sweep_check.sh).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::common;

/// The paper's starting actuator: every design here (FOUR, CHEAP, ...) sets keys of it, so
/// every `sweep` and `optimize` below runs on it unless it names its own `--scene` (the
/// embedded default is the optimised actuator).
fn paper_scene() -> String {
    format!("{}/scenes/paper_actuator.toml", env!("CARGO_MANIFEST_DIR"))
}

fn magswarm(args: &[&str]) -> Output {
    let mut args: Vec<String> = args.iter().map(|a| a.to_string()).collect();
    let runs_designs = matches!(args.first().map(String::as_str), Some("sweep" | "optimize"))
        && args.get(1).map(String::as_str) != Some("merge");
    if runs_designs && !args.iter().any(|a| a == "--scene") {
        args.extend(["--scene".to_string(), paper_scene()]);
    }
    Command::new(env!("CARGO_BIN_EXE_magswarm"))
        .args(&args)
        .output()
        .expect("run magswarm")
}

fn ok(o: &Output) -> String {
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "magswarm failed: {e}");
    e
}

fn fails(o: &Output) -> String {
    assert!(!o.status.success(), "magswarm should have failed");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Four designs around the default actuator (system 1's spacing, system 2's height); three
/// keep a convergence point in the workspace, one does not (measured).
const FOUR: &str = r#"
[[parameter]]
name = "s1_x"
values = [0.0179, 0.0183]
bind = [
  { key = "actuator.magnet[0].position[0]" },
  { key = "actuator.magnet[1].position[0]", scale = -1 },
]
[[parameter]]
name = "s2_z"
values = [-0.003, -0.0025]
bind = [
  { key = "actuator.magnet[2].position[2]" },
  { key = "actuator.magnet[3].position[2]" },
]
[metrics]
force_offsets = [[0.004, 0.0], [0.0, -0.003]]
basin = { resolution = "8x6", duration = 8.0, tolerance = 1e-4 }
[objective]
terms = [{ metric = "basin_fraction" }]
"#;

/// Many cheap designs (no basin): for shards and bad inputs.
const CHEAP: &str = r#"
[[parameter]]
name = "s1_x"
range = [0.016, 0.020]
bind = [
  { key = "actuator.magnet[0].position[0]" },
  { key = "actuator.magnet[1].position[0]", scale = -1 },
]
[[parameter]]
name = "s2_angle_deg"
range = [-66.0, -63.0]
bind = [
  { key = "actuator.magnet[2].orientation.angle_deg" },
  { key = "actuator.magnet[3].orientation.angle_deg", scale = -1 },
]
[objective]
sense = "minimize"
terms = [{ metric = "cp_z_m", target = 0.0593 }]
"#;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// results.csv as rows of column -> text.
fn table(path: &Path) -> Vec<BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    lines
        .map(|l| {
            // The detail column (last) may hold commas inside quotes; the others never do.
            let fields: Vec<&str> = l.splitn(header.len(), ',').collect();
            header
                .iter()
                .cloned()
                .zip(fields.iter().map(|f| f.to_string()))
                .collect()
        })
        .collect()
}

fn num(row: &BTreeMap<String, String>, c: &str) -> f64 {
    row[c]
        .parse()
        .unwrap_or_else(|_| panic!("{c} = {:?}", row[c]))
}

#[test]
#[expect(clippy::too_many_lines, reason = "still to split")]
fn a_sweeps_rows_equal_basin_and_cpoint_on_each_designs_scene() {
    let d = tempfile::tempdir().unwrap();
    let design = write(d.path(), "four.toml", FOUR);
    let out = d.path().join("sweep");
    ok(&magswarm(&[
        "sweep",
        "--design",
        s(&design),
        "--method",
        "grid",
        "--backend",
        "cpu",
        "--save-scenes",
        "--out",
        s(&out),
    ]));
    let rows = table(&out.join("results.csv"));
    assert_eq!(rows.len(), 4);
    let mut checked = 0;
    for row in &rows {
        let i: usize = row["design"].parse().unwrap();
        let scene = out.join("scenes").join(format!("{i:06}.toml"));
        let b = d.path().join(format!("basin{i}"));
        ok(&magswarm(&[
            "basin",
            "--scene",
            s(&scene),
            "--resolution",
            "8x6",
            "--duration",
            "8",
            "--tolerance",
            "1e-4",
            "--backend",
            "cpu",
            "--out",
            s(&b),
        ]));
        let sum: Value =
            serde_json::from_str(&std::fs::read_to_string(b.join("summary.json")).unwrap())
                .unwrap();
        let cp = d.path().join(format!("cp{i}.json"));
        let o = magswarm(&[
            "cpoint",
            "--scene",
            s(&scene),
            "--json",
            "--u-range=-0.015,0.015",
            "--v-range=0.049,0.069",
        ]);
        ok(&o);
        std::fs::write(&cp, &o.stdout).unwrap();
        let found: Value = serde_json::from_slice(&o.stdout).unwrap();
        let points = found["convergence_points"].as_array().unwrap();
        if row["status"] == "no_convergence_point" {
            assert!(points.is_empty(), "design {i}: cpoint finds {points:?}");
            assert!(sum["convergence_point_m"].is_null());
            assert_eq!(sum["cells_converged"], 0);
            continue;
        }
        assert_eq!(row["status"], "ok", "design {i}: {row:?}");
        checked += 1;
        // basin runs the same engine on the same cells: equal to the bit.
        assert_eq!(
            num(row, "basin_cells"),
            sum["cells_in_workspace"].as_f64().unwrap()
        );
        assert_eq!(
            num(row, "basin_converged"),
            sum["cells_converged"].as_f64().unwrap()
        );
        assert_eq!(
            num(row, "basin_fraction"),
            sum["fraction_of_workspace_cells"].as_f64().unwrap()
        );
        match sum["largest_converging_disc_radius_m"].as_f64() {
            Some(r) => assert_eq!(num(row, "basin_disc_m"), r),
            None => assert_eq!(row["basin_disc_m"], ""),
        }
        let cpb: Vec<f64> = sum["convergence_point_m"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(
            [num(row, "cp_x_m"), num(row, "cp_y_m"), num(row, "cp_z_m")],
            cpb[..]
        );
        // cpoint refines from its own scan grid: the same maximum to well under a nanometre
        // (the refinement stops on a gradient residual far below that), and its |B|.
        let p = &points[0];
        let pos: Vec<f64> = p["position_m"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let dist =
            ((pos[0] - cpb[0]).powi(2) + (pos[1] - cpb[1]).powi(2) + (pos[2] - cpb[2]).powi(2))
                .sqrt();
        assert!(
            dist < 1e-9,
            "design {i}: cpoint and sweep differ by {dist} m"
        );
        let b_rel = (p["b_magnitude_t"].as_f64().unwrap() / num(row, "cp_b_t") - 1.0).abs();
        assert!(b_rel < 1e-12, "design {i}: |B| differs by {b_rel}");
        let eig = p["in_plane_hessian_eigenvalues_t_per_m2"]
            .as_array()
            .unwrap();
        for (k, c) in ["cp_hessian_eig1_t_per_m2", "cp_hessian_eig2_t_per_m2"]
            .iter()
            .enumerate()
        {
            let rel = (eig[k].as_f64().unwrap() / num(row, c) - 1.0).abs();
            assert!(rel < 1e-6, "design {i}: {c} differs by {rel}");
        }
        // The force at each offset, from the scene's field and the aligned-moment law written
        // out here (F = Vm Ms J^T B / |B|, eq. 18), in the workspace's u = x, v = z.
        let sc = magswarm::Scene::from_path(&scene).unwrap();
        let ws = &sc.swarm.as_ref().unwrap().workspace;
        let vm = 4.0 / 3.0 * std::f64::consts::PI * 250e-6f64.powi(3);
        for (k, off) in [[0.004, 0.0], [0.0, -0.003]].iter().enumerate() {
            let q = glam::DVec3::new(
                num(row, "cp_u_m") + off[0],
                num(row, "cp_v_m") + off[1],
                0.0,
            );
            let f = sc.actuator.field(ws.from_plane(q));
            let force = f.jacobian.transpose() * f.b / f.b.length() * (vm * 1.0e6);
            for (c, want) in [("u", force.x), ("v", force.z)] {
                let got = num(row, &format!("force{k}_{c}_n"));
                assert!(
                    (got - want).abs() <= 1e-12 * force.length(),
                    "design {i} force{k}_{c}: {got} vs {want}"
                );
            }
        }
        // The gradient of |B| at the workspace origin against central differences of |B|
        // (h = 1 um: truncation ~h^2/6 |d3|B|/dx3| ~ 1e-10 T/m here, far below the tolerance).
        let h = 1e-6;
        for (c, dir) in [("u", ws.plane.u), ("v", ws.plane.v)] {
            let bm = |t: f64| sc.actuator.field(ws.plane.origin + dir * t).b.length();
            let fd = (bm(h) - bm(-h)) / (2.0 * h);
            let got = num(row, &format!("origin_grad_{c}_t_per_m"));
            assert!(
                (got - fd).abs() <= 1e-4 * fd.abs() + 1e-9,
                "design {i} origin_grad_{c}: {got} vs {fd}"
            );
        }
        // The Hessian at the origin against second differences of |B| itself (h = 0.1 mm).
        let h = 1e-4;
        let bm = |p: glam::DVec3| sc.actuator.field(p).b.length();
        let o = ws.plane.origin;
        for (c, dir) in [("uu", ws.plane.u), ("vv", ws.plane.v)] {
            let fd = (bm(o + dir * h) - 2.0 * bm(o) + bm(o - dir * h)) / (h * h);
            let got = num(row, &format!("origin_hess_{c}_t_per_m2"));
            assert!(
                (got - fd).abs() <= 1e-3 * fd.abs() + 1e-6,
                "design {i} origin_hess_{c}: {got} vs {fd}"
            );
        }
        // The objective is the basin fraction.
        assert_eq!(num(row, "objective"), num(row, "basin_fraction"));
    }
    assert!(
        checked >= 2,
        "only {checked} designs had a convergence point"
    );
    let manifest = common::read_manifest(&out);
    assert_eq!(manifest["designs_computed"], 4);
    assert_eq!(
        manifest["engine"].as_str().unwrap().split(' ').next(),
        Some("cpu")
    );
}

fn mtimes(dir: &Path) -> BTreeMap<String, (std::time::SystemTime, Vec<u8>)> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                (
                    e.metadata().unwrap().modified().unwrap(),
                    std::fs::read(e.path()).unwrap(),
                ),
            )
        })
        .collect()
}

#[test]
fn a_killed_sweep_resumes_without_losing_or_redoing_a_design() {
    let d = tempfile::tempdir().unwrap();
    // Twelve designs with a small basin each (about 0.2 s apiece on the CPU path).
    let design = write(
        d.path(),
        "slow.toml",
        &CHEAP.replace(
            "[objective]",
            "[metrics]\nbasin = { resolution = \"6x4\", duration = 4.0 }\n[objective]",
        ),
    );
    let paper = paper_scene();
    let args = |out: &Path| -> Vec<String> {
        [
            "sweep",
            "--scene",
            &paper,
            "--design",
            s(&design),
            "--samples",
            "12",
            "--backend",
            "cpu",
            "--out",
            s(out),
        ]
        .iter()
        .map(|a| a.to_string())
        .collect()
    };
    let reference = d.path().join("reference");
    ok(&Command::new(env!("CARGO_BIN_EXE_magswarm"))
        .args(args(&reference))
        .output()
        .unwrap());

    let out = d.path().join("killed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_magswarm"))
        .args(args(&out))
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let designs = out.join("designs");
    let start = Instant::now();
    let count = || {
        std::fs::read_dir(&designs)
            .map(|r| {
                r.flatten()
                    .filter(|e| e.file_name().to_string_lossy().ends_with(".json"))
                    .count()
            })
            .unwrap_or(0)
    };
    while count() < 3 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the sweep made no progress"
        );
        if child.try_wait().unwrap().is_some() {
            panic!("the sweep finished before it could be killed; make its designs slower");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL: no handler runs
    child.wait().unwrap();
    let before = mtimes(&designs);
    let done: Vec<&String> = before
        .keys()
        .filter(|n| n.ends_with(".json") && !n.starts_with('.'))
        .collect();
    let k = done.len();
    assert!((3..12).contains(&k), "{k} designs finished before the kill");

    let o = Command::new(env!("CARGO_BIN_EXE_magswarm"))
        .args(args(&out))
        .output()
        .unwrap();
    let err = ok(&o);
    assert!(
        err.contains(&format!("{k} already done, {} computed", 12 - k)),
        "the rerun must compute only the {} missing designs: {err}",
        12 - k
    );
    // The finished designs were not rewritten.
    let after = mtimes(&designs);
    for name in done {
        assert_eq!(before[name], after[name], "{name} was rewritten");
    }
    assert_eq!(after.keys().filter(|n| n.ends_with(".json")).count(), 12);
    // Nothing lost, nothing different: the table equals the uninterrupted run's.
    assert_eq!(
        std::fs::read(out.join("results.csv")).unwrap(),
        std::fs::read(reference.join("results.csv")).unwrap()
    );
    // A third run has nothing to do.
    let err = ok(&Command::new(env!("CARGO_BIN_EXE_magswarm"))
        .args(args(&out))
        .output()
        .unwrap());
    assert!(err.contains("12 already done, 0 computed"), "{err}");
}

#[test]
#[expect(clippy::too_many_lines, reason = "still to split")]
fn shards_merged_equal_one_process_and_slurm_variables_pick_the_shard() {
    let d = tempfile::tempdir().unwrap();
    let design = write(d.path(), "cheap.toml", CHEAP);
    let one = d.path().join("one");
    ok(&magswarm(&[
        "sweep",
        "--design",
        s(&design),
        "--samples",
        "40",
        "--seed",
        "5",
        "--out",
        s(&one),
    ]));
    let sharded = d.path().join("sharded");
    for i in 0..2 {
        let shard = format!("{i}/3");
        ok(&magswarm(&[
            "sweep",
            "--design",
            s(&design),
            "--samples",
            "40",
            "--seed",
            "5",
            "--shard",
            &shard,
            "--out",
            s(&sharded),
        ]));
    }
    // The third task as a Slurm array task would see it (array 1-3, this is task 3).
    let paper = paper_scene();
    let o = Command::new(env!("CARGO_BIN_EXE_magswarm"))
        .args([
            "sweep",
            "--scene",
            &paper,
            "--design",
            s(&design),
            "--samples",
            "40",
            "--seed",
            "5",
            "--out",
            s(&sharded),
        ])
        .env("SLURM_ARRAY_TASK_ID", "3")
        .env("SLURM_ARRAY_TASK_MIN", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "3")
        .output()
        .unwrap();
    let err = ok(&o);
    assert!(err.contains("shard 2/3"), "{err}");
    for i in 0..3 {
        let rows = table(&sharded.join(format!("shard-{i}-of-3")).join("results.csv"));
        assert!(rows
            .iter()
            .all(|r| r["design"].parse::<usize>().unwrap() % 3 == i));
        assert_eq!(rows.len(), if i == 0 { 14 } else { 13 });
    }
    // Merging with one shard left out names the missing designs and writes nothing.
    let partial = d.path().join("partial");
    let e = fails(&magswarm(&[
        "sweep",
        "merge",
        s(&sharded.join("shard-0-of-3")),
        s(&sharded.join("shard-1-of-3")),
        "--out",
        s(&partial),
    ]));
    assert!(e.contains("13 of 40 designs are missing: 2, 5, 8"), "{e}");
    assert!(!partial.exists());
    let merged = d.path().join("merged");
    ok(&magswarm(&[
        "sweep",
        "merge",
        s(&sharded),
        "--out",
        s(&merged),
    ]));
    assert_eq!(
        std::fs::read(merged.join("results.csv")).unwrap(),
        std::fs::read(one.join("results.csv")).unwrap()
    );
    // A sweep of other designs (another seed) is not merged with these.
    let other = d.path().join("other");
    ok(&magswarm(&[
        "sweep",
        "--design",
        s(&design),
        "--samples",
        "40",
        "--seed",
        "6",
        "--shard",
        "0/3",
        "--out",
        s(&other),
    ]));
    let e = fails(&magswarm(&[
        "sweep",
        "merge",
        s(&sharded),
        s(&other),
        "--out",
        s(&d.path().join("mixed")),
    ]));
    assert!(
        e.contains("not a shard of the same sweep") && e.contains("seed"),
        "{e}"
    );
    assert!(!d.path().join("mixed").exists());
    // Resuming into a folder of another sweep is refused, naming what differs.
    let e = fails(&magswarm(&[
        "sweep",
        "--design",
        s(&design),
        "--samples",
        "41",
        "--seed",
        "5",
        "--out",
        s(&one),
    ]));
    assert!(
        e.contains("holds another sweep") && e.contains("samples"),
        "{e}"
    );
}

#[test]
#[expect(clippy::too_many_lines, reason = "still to split")]
fn bad_design_files_and_flags_name_the_key_and_write_nothing() {
    let d = tempfile::tempdir().unwrap();
    let cases: Vec<(String, &str)> = vec![
        (
            CHEAP.replace("actuator.magnet[1].position[0]", "actuator.magnet[7].position[0]"),
            "parameter[0].bind[1].key",
        ),
        (CHEAP.replace("actuator.magnet[0].position[0]", "actuator.magnet[0].postion[0]"), "postion"),
        (CHEAP.replace("range = [0.016, 0.020]", "range = [0.02, 0.02]"), "parameter[0].range"),
        (CHEAP.replace("range = [0.016, 0.020]", "values = []"), "parameter[0].values"),
        (
            format!("{CHEAP}\n[constraints]\nenvelope = {{ min = [0.0, 0.0, 0.0], max = [0.1, -0.1, 0.1] }}\n"),
            "constraints.envelope.max",
        ),
        (CHEAP.replace("cp_z_m", "cp_height"), "objective.terms[0].metric"),
        (
            CHEAP.replace("name = \"s2_angle_deg\"", "name = \"s1_x\""),
            "parameter[1].name",
        ),
        (
            CHEAP.replace("actuator.magnet[2].orientation.angle_deg", "actuator.magnet[0].position[0]"),
            "bound twice",
        ),
        (CHEAP.replace("[[parameter]]", "[[parametr]]"), "parametr"),
    ];
    for (k, (text, key)) in cases.iter().enumerate() {
        let design = write(d.path(), &format!("bad{k}.toml"), text);
        let out = d.path().join(format!("out{k}"));
        let e = fails(&magswarm(&[
            "sweep",
            "--design",
            s(&design),
            "--out",
            s(&out),
        ]));
        assert!(
            e.contains(key),
            "case {k}: the error must name `{key}`: {e}"
        );
        assert!(
            !out.exists(),
            "case {k}: a failed sweep wrote {}",
            out.display()
        );
    }
    let design = write(d.path(), "cheap.toml", CHEAP);
    let out = d.path().join("flags");
    for (flags, want) in [
        (vec!["--shard", "3/3"], "--shard"),
        (vec!["--shard", "x"], "--shard"),
        (vec!["--samples", "0"], "--samples"),
        (vec!["--batch", "0"], "--batch"),
    ] {
        let mut a = vec!["sweep", "--design", s(&design), "--out", s(&out)];
        a.extend(flags);
        let e = fails(&magswarm(&a));
        assert!(e.contains(want), "{e}");
        assert!(!out.exists());
    }
    // An output that is a file, or a folder of other things, is not taken over.
    let file = write(d.path(), "a_file", "x");
    let e = fails(&magswarm(&[
        "sweep",
        "--design",
        s(&design),
        "--out",
        s(&file),
    ]));
    assert!(e.contains("not a sweep folder"), "{e}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "x");
    let other = d.path().join("other");
    std::fs::create_dir(&other).unwrap();
    write(&other, "notes.txt", "mine");
    let e = fails(&magswarm(&[
        "sweep",
        "--design",
        s(&design),
        "--out",
        s(&other),
    ]));
    assert!(e.contains("not a sweep folder"), "{e}");
    assert_eq!(std::fs::read_dir(&other).unwrap().count(), 1);
    let e = fails(&magswarm(&[
        "sweep",
        "merge",
        s(d.path()),
        "--out",
        s(&out),
    ]));
    assert!(e.contains("neither a sweep folder"), "{e}");
    // A base scene without a workspace cannot be swept.
    let bare = write(
        d.path(),
        "bare.toml",
        magswarm::scene::DEFAULT_SCENE_TOML
            .split("# --- Swarm")
            .next()
            .unwrap(),
    );
    let e = fails(&magswarm(&[
        "sweep",
        "--scene",
        s(&bare),
        "--design",
        s(&design),
        "--out",
        s(&out),
    ]));
    assert!(e.contains("[workspace]"), "{e}");
    assert!(!out.exists());
}

/// CHEAP with an objective whose optimum is known in closed form: s1_x = 0.0181 exactly (a
/// parameter is a column an objective may name), whatever the physics does.
fn toy() -> String {
    let params = CHEAP.split("[objective]").next().unwrap();
    format!("{params}[objective]\nsense = \"minimize\"\nterms = [{{ metric = \"s1_x\", target = 0.0181, weight = 1.0 }}]\n")
}

#[test]
#[expect(clippy::too_many_lines, reason = "still to split")]
fn optimize_finds_a_known_optimum_resumes_and_extends_its_search() {
    let d = tempfile::tempdir().unwrap();
    let design = write(d.path(), "toy.toml", &toy());
    let out = d.path().join("opt");
    let run = |iters: &str| {
        magswarm(&[
            "optimize",
            "--design",
            s(&design),
            "--particles",
            "8",
            "--iterations",
            iters,
            "--seed",
            "3",
            "--format",
            "png,svg",
            "--out",
            s(&out),
        ])
    };
    let e = ok(&run("10"));
    assert!(e.contains("88 evaluations (0 from an earlier run)"), "{e}");
    let hist = table(&out.join("history.csv"));
    assert_eq!(hist.len(), 88);
    // The best so far never gets worse, and it ends near the known optimum.
    let best: Vec<f64> = hist.iter().map(|r| num(r, "best_objective")).collect();
    assert!(best.windows(2).all(|w| w[1] <= w[0]), "{best:?}");
    let b: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("best.json")).unwrap()).unwrap();
    let x = b["values"]["s1_x"].as_f64().unwrap();
    assert!((x - 0.0181).abs() < 2e-5, "PSO ended at s1_x = {x}");
    assert_eq!(b["objective"].as_f64().unwrap(), *best.last().unwrap());
    // best.toml is the best design's scene: its magnet 1 sits at -s1_x.
    let sc = magswarm::Scene::from_path(&out.join("best.toml")).unwrap();
    assert_eq!(sc.actuator.magnets[0].position.x, x);
    assert_eq!(sc.actuator.magnets[1].position.x, -x);
    assert!(out.join("convergence.png").is_file());
    common::assert_svg_says(
        &out.join("convergence.svg"),
        &["objective", "8 per generation", "best so far", "a design"],
    );
    // A rerun takes every evaluation from disk; a longer search replays them and goes on.
    let e = ok(&run("10"));
    assert!(e.contains("88 evaluations (88 from an earlier run)"), "{e}");
    let before = std::fs::read(out.join("history.csv")).unwrap();
    let e = ok(&run("12"));
    assert!(
        e.contains("104 evaluations (88 from an earlier run)"),
        "{e}"
    );
    let after = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert!(after.starts_with(std::str::from_utf8(&before).unwrap()));
    // What the optimiser cannot search is refused, naming the key.
    let lists = write(
        d.path(),
        "lists.toml",
        &toy().replace("range = [0.016, 0.020]", "values = [0.016, 0.020]"),
    );
    let e = fails(&magswarm(&[
        "optimize",
        "--design",
        s(&lists),
        "--out",
        s(&d.path().join("x")),
    ]));
    assert!(e.contains("parameter[0].values"), "{e}");
    let none = write(
        d.path(),
        "none.toml",
        toy().split("[objective]").next().unwrap(),
    );
    let e = fails(&magswarm(&[
        "optimize",
        "--design",
        s(&none),
        "--out",
        s(&d.path().join("x")),
    ]));
    assert!(e.contains("objective.terms"), "{e}");
    assert!(!d.path().join("x").exists());
    // No design meets the constraints (every magnet lies outside a 1 cm envelope): the run
    // says so, writes no best design, and its manifest lists only the files it wrote.
    let boxed = write(
        d.path(),
        "boxed.toml",
        &toy().replace(
            "[objective]",
            "[constraints]\nenvelope = { min = [-0.005, -0.005, -0.005], max = [0.005, 0.005, 0.005] }\n[objective]",
        ),
    );
    let nothing = d.path().join("nothing");
    let e = ok(&magswarm(&[
        "optimize",
        "--design",
        s(&boxed),
        "--particles",
        "2",
        "--iterations",
        "1",
        "--out",
        s(&nothing),
    ]));
    assert!(e.contains("no evaluated design met the constraints"), "{e}");
    assert!(!nothing.join("best.toml").exists() && !nothing.join("best.json").exists());
    let m: Value =
        serde_json::from_str(&std::fs::read_to_string(nothing.join("manifest.json")).unwrap())
            .unwrap();
    assert!(m["best"].is_null(), "{m}");
    let listed: Vec<&str> = m["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    for f in &listed {
        assert!(
            nothing.join(f).exists(),
            "the manifest lists {f}, not written"
        );
    }
    assert!(!listed.contains(&"best.toml"), "{listed:?}");
}

/// On the GPU, designs' basins share batched runs; a design's row does not depend on the
/// batch it was in, so `--batch 3` and `--batch 1` write the same table (and the same as a
/// resumed sweep would). Skipped loudly without an adapter (required in CI).
#[test]
fn gpu_sweeps_write_the_same_rows_whatever_the_batch() {
    if common::gpu("gpu_sweeps_write_the_same_rows_whatever_the_batch").is_none() {
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let short = FOUR.replace("duration = 8.0", "duration = 3.0");
    let design = write(d.path(), "four.toml", &short);
    let mut tables = Vec::new();
    for batch in ["3", "1"] {
        let out = d.path().join(format!("batch{batch}"));
        let o = magswarm(&[
            "sweep",
            "--design",
            s(&design),
            "--method",
            "grid",
            "--backend",
            "gpu",
            "--batch",
            batch,
            "--out",
            s(&out),
        ]);
        ok(&o);
        let sweep: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap())
                .unwrap();
        assert!(
            sweep.to_string().contains("batched"),
            "the engine in sweep.json names the batched basins: {sweep}"
        );
        tables.push(std::fs::read(out.join("results.csv")).unwrap());
    }
    assert_eq!(tables[0], tables[1]);
    let rows = table(&d.path().join("batch1").join("results.csv"));
    assert_eq!(rows.len(), 4);
    assert!(rows
        .iter()
        .any(|r| r["status"] == "ok" && num(r, "basin_converged") > 0.0));
}

//! `magswarm sweep`: a sweep's rows equal what `basin` and `cpoint` report for each design's
//! scene; a sweep killed mid-run resumes without losing or redoing a finished design; shards
//! merged equal one process; bad inputs fail with the key or flag named and nothing written.
//! The Slurm array version of the shard check runs on real daemons in CI
//! (tools/slurm_sweep_check.sh).

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::common;
use crate::common::{cli, write};

/// The paper's starting actuator: every design here (FOUR, CHEAP, ...) sets keys of it, so
/// every `sweep` and `optimize` below runs on it unless it names its own `--scene` (the
/// embedded default is the optimised actuator).
fn paper_scene() -> String {
    common::repo_scene("paper_actuator.toml")
}

/// Runs `c`, naming the paper's actuator as the scene of a `sweep` or `optimize` that names
/// none (`sweep merge` reads no scene).
fn run(c: common::Cli) -> Output {
    let args: Vec<String> = c
        .args()
        .iter()
        .map(|a| a.to_string_lossy().into())
        .collect();
    let runs_designs = matches!(args.first().map(String::as_str), Some("sweep" | "optimize"))
        && args.get(1).map(String::as_str) != Some("merge");
    if runs_designs && !args.iter().any(|a| a == "--scene") {
        return c.scene(paper_scene()).run();
    }
    c.run()
}

/// [`run`] of a slice of arguments.
fn magswarm(args: &[&str]) -> Output {
    run(args.iter().fold(common::cli(""), |c, a| c.arg(a)))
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
use crate::common::CHEAP_DESIGN as CHEAP;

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
fn a_sweeps_rows_equal_basin_and_cpoint_on_each_designs_scene() {
    let d = tempfile::tempdir().unwrap();
    let design = write(d.path(), "four.toml", FOUR);
    let out = d.path().join("sweep");
    ok(&run(cli("sweep")
        .flag("--design", s(&design))
        .words("--method grid --backend cpu --save-scenes")
        .out(s(&out))));
    let rows = table(&out.join("results.csv"));
    assert_eq!(rows.len(), 4);
    let mut checked = 0;
    for row in &rows {
        let i: usize = row["design"].parse().unwrap();
        let scene = out.join("scenes").join(format!("{i:06}.toml"));
        let b = d.path().join(format!("basin{i}"));
        ok(&run(cli("basin")
            .scene(s(&scene))
            .words("--resolution 8x6 --duration 8 --tolerance 1e-4 --backend cpu")
            .out(s(&b))));
        let sum: Value =
            serde_json::from_str(&std::fs::read_to_string(b.join("summary.json")).unwrap())
                .unwrap();
        let cp = d.path().join(format!("cp{i}.json"));
        let o = run(cli("cpoint")
            .scene(s(&scene))
            .words("--json --u-range=-0.015,0.015 --v-range=0.049,0.069"));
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
        let cpb = row_equals_basin(row, &sum);
        row_matches_cpoint(i, row, &points[0], &cpb);
        row_matches_the_scene_s_field(i, row, &scene);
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

/// A sweep row's basin columns equal the basin command's summary to the bit; returns the
/// convergence point there.
fn row_equals_basin(row: &BTreeMap<String, String>, sum: &Value) -> Vec<f64> {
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
    let cpb = common::f64s(&sum["convergence_point_m"]);
    assert_eq!(
        [num(row, "cp_x_m"), num(row, "cp_y_m"), num(row, "cp_z_m")],
        cpb[..]
    );
    cpb
}

/// cpoint's maximum `p` is the row's convergence point `cpb` (and its |B| and Hessian).
fn row_matches_cpoint(i: usize, row: &BTreeMap<String, String>, p: &Value, cpb: &[f64]) {
    // cpoint refines from its own scan grid: the same maximum to well under a nanometre
    // (the refinement stops on a gradient residual far below that), and its |B|.
    let pos = common::f64s(&p["position_m"]);
    let dist =
        ((pos[0] - cpb[0]).powi(2) + (pos[1] - cpb[1]).powi(2) + (pos[2] - cpb[2]).powi(2)).sqrt();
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
}

/// The row's forces and its gradient and Hessian of |B| at the workspace origin against the
/// field of the design's scene (`scene`, its path).
fn row_matches_the_scene_s_field(i: usize, row: &BTreeMap<String, String>, scene: &Path) {
    // The force at each offset, from the scene's field and the aligned-moment law written
    // out here (F = Vm Ms J^T B / |B|, eq. 18), in the workspace's u = x, v = z.
    let sc = magswarm::Scene::from_path(scene).unwrap();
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
}

mod errors;
mod optimize;
mod resume;

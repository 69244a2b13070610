//! optimize finds a known optimum, resumes and extends its search; GPU sweeps batch alike.

use super::*;
use crate::common::assert_says;

/// CHEAP with an objective whose optimum is known in closed form: s1_x = 0.0181 exactly (a
/// parameter is a column an objective may name), whatever the physics does.
fn toy() -> String {
    let params = CHEAP.split("[objective]").next().unwrap();
    format!("{params}[objective]\nsense = \"minimize\"\nterms = [{{ metric = \"s1_x\", target = 0.0181, weight = 1.0 }}]\n")
}

#[test]
fn optimize_finds_a_known_optimum_resumes_and_extends_its_search() {
    let d = tempfile::tempdir().unwrap();
    let design = write(d.path(), "toy.toml", &toy());
    let out = d.path().join("opt");
    let run = |iters: &str| {
        run(cli("optimize")
            .flag("--design", s(&design))
            .words("--particles 8")
            .flag("--iterations", iters)
            .words("--seed 3 --format png,svg")
            .out(s(&out)))
    };
    let e = ok(&run("10"));
    assert_says(&e, &["88 evaluations (0 from an earlier run)"]);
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
    assert_says(&e, &["88 evaluations (88 from an earlier run)"]);
    let before = std::fs::read(out.join("history.csv")).unwrap();
    let e = ok(&run("12"));
    assert_says(&e, &["104 evaluations (88 from an earlier run)"]);
    let after = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert!(after.starts_with(std::str::from_utf8(&before).unwrap()));
    unsearchable_designs_are_refused_and_no_best_is_no_file(d.path());
}

/// What the optimiser cannot search is refused, naming the key; a run where no design meets
/// the constraints writes no best design, and its manifest lists only the files it wrote.
fn unsearchable_designs_are_refused_and_no_best_is_no_file(dir: &Path) {
    let lists = write(
        dir,
        "lists.toml",
        &toy().replace("range = [0.016, 0.020]", "values = [0.016, 0.020]"),
    );
    let e = fails(&run(cli("optimize")
        .flag("--design", s(&lists))
        .out(s(&dir.join("x")))));
    assert_says(&e, &["parameter[0].values"]);
    let none = write(dir, "none.toml", toy().split("[objective]").next().unwrap());
    let e = fails(&run(cli("optimize")
        .flag("--design", s(&none))
        .out(s(&dir.join("x")))));
    assert_says(&e, &["objective.terms"]);
    assert!(!dir.join("x").exists());
    // No design meets the constraints (every magnet lies outside a 1 cm envelope): the run
    // says so, writes no best design, and its manifest lists only the files it wrote.
    let boxed = write(
        dir,
        "boxed.toml",
        &toy().replace(
            "[objective]",
            "[constraints]\nenvelope = { min = [-0.005, -0.005, -0.005], max = [0.005, 0.005, 0.005] }\n[objective]",
        ),
    );
    let nothing = dir.join("nothing");
    let e = ok(&run(cli("optimize")
        .flag("--design", s(&boxed))
        .words("--particles 2 --iterations 1")
        .out(s(&nothing))));
    assert_says(&e, &["no evaluated design met the constraints"]);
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
        let o = run(cli("sweep")
            .flag("--design", s(&design))
            .words("--method grid --backend gpu")
            .flag("--batch", batch)
            .out(s(&out)));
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

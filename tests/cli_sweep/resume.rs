//! A killed sweep resumes; shards merged equal one process.

use super::*;
use crate::common::assert_says;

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
    let args = |out: &Path| {
        cli("sweep")
            .scene(&paper)
            .flag("--design", &design)
            .words("--samples 12 --backend cpu")
            .out(out)
    };
    let reference = d.path().join("reference");
    ok(&args(&reference).run());

    let out = d.path().join("killed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_magswarm"))
        .args(args(&out).args())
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

    let err = ok(&args(&out).run());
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
    let err = ok(&args(&out).run());
    assert_says(&err, &["12 already done, 0 computed"]);
}

#[test]
fn shards_merged_equal_one_process_and_slurm_variables_pick_the_shard() {
    let d = tempfile::tempdir().unwrap();
    let design = write(d.path(), "cheap.toml", CHEAP);
    let one = d.path().join("one");
    ok(&sweep(&design, ("40", "5"), &[], &one));
    let sharded = d.path().join("sharded");
    for i in 0..2 {
        let shard = format!("{i}/3");
        ok(&sweep(&design, ("40", "5"), &["--shard", &shard], &sharded));
    }
    // The third task as a Slurm array task would see it (array 1-3, this is task 3).
    let paper = paper_scene();
    let o = cli("sweep")
        .scene(&paper)
        .flag("--design", &design)
        .words("--samples 40 --seed 5")
        .out(&sharded)
        .env("SLURM_ARRAY_TASK_ID", "3")
        .env("SLURM_ARRAY_TASK_MIN", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "3")
        .run();
    let err = ok(&o);
    assert_says(&err, &["shard 2/3"]);
    for i in 0..3 {
        let rows = table(&sharded.join(format!("shard-{i}-of-3")).join("results.csv"));
        assert!(rows
            .iter()
            .all(|r| r["design"].parse::<usize>().unwrap() % 3 == i));
        assert_eq!(rows.len(), if i == 0 { 14 } else { 13 });
    }
    // Merging with one shard left out names the missing designs and writes nothing.
    let partial = d.path().join("partial");
    let e = fails(&run(cli("sweep merge")
        .arg(s(&sharded.join("shard-0-of-3")))
        .arg(s(&sharded.join("shard-1-of-3")))
        .out(s(&partial))));
    assert_says(&e, &["13 of 40 designs are missing: 2, 5, 8"]);
    assert!(!partial.exists());
    let merged = d.path().join("merged");
    ok(&run(cli("sweep merge").arg(s(&sharded)).out(s(&merged))));
    assert_eq!(
        std::fs::read(merged.join("results.csv")).unwrap(),
        std::fs::read(one.join("results.csv")).unwrap()
    );
    // A sweep of other designs (another seed) is not merged with these.
    let other = d.path().join("other");
    ok(&sweep(&design, ("40", "6"), &["--shard", "0/3"], &other));
    let e = fails(&run(cli("sweep merge")
        .arg(s(&sharded))
        .arg(s(&other))
        .out(s(&d.path().join("mixed")))));
    assert_says(&e, &["not a shard of the same sweep", "seed"]);
    assert!(!d.path().join("mixed").exists());
    // Resuming into a folder of another sweep is refused, naming what differs.
    let e = fails(&sweep(&design, ("41", "5"), &[], &one));
    assert_says(&e, &["holds another sweep", "samples"]);
}

/// `magswarm sweep` of `design` with `(samples, seed)` and `extra` flags into `out`.
fn sweep(design: &Path, (samples, seed): (&str, &str), extra: &[&str], out: &Path) -> Output {
    let mut args = vec![
        "sweep",
        "--design",
        s(design),
        "--samples",
        samples,
        "--seed",
        seed,
    ];
    args.extend_from_slice(extra);
    args.extend(["--out", s(out)]);
    magswarm(&args)
}

//! One writer per sweep folder: two sweeps started together into one `--out` never both
//! succeed, the loser names the lock and its holder, and the winner's table is a clean run's;
//! a row of another sweep in a folder is refused on resume; a merge never writes into its
//! inputs; an interrupted sweep says what it kept.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crate::common::{assert_says, cli, repo_scene, stderr_of, CHEAP_DESIGN};

fn sweep_args(design: &Path, seed: u32, samples: u32, out: &Path) -> Vec<String> {
    [
        "sweep",
        "--scene",
        &repo_scene("paper_actuator.toml"),
        "--design",
        design.to_str().unwrap(),
        "--samples",
        &samples.to_string(),
        "--seed",
        &seed.to_string(),
        "--out",
        out.to_str().unwrap(),
    ]
    .map(String::from)
    .to_vec()
}

fn design(dir: &Path) -> PathBuf {
    let p = dir.join("cheap.toml");
    std::fs::write(&p, CHEAP_DESIGN).unwrap();
    p
}

#[test]
fn two_sweeps_into_one_folder_never_both_succeed() {
    let d = tempfile::tempdir().unwrap();
    let design = design(d.path());
    let clean: Vec<String> = (1..=2)
        .map(|seed| {
            let out = d.path().join(format!("clean{seed}"));
            let o = Command::new(env!("CARGO_BIN_EXE_magswarm"))
                .args(sweep_args(&design, seed, 8, &out))
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", stderr_of(&o));
            std::fs::read_to_string(out.join("results.csv")).unwrap()
        })
        .collect();
    assert_ne!(
        clean[0], clean[1],
        "the two seeds must give different tables"
    );
    for round in 0..20 {
        let out = d.path().join(format!("race{round}"));
        let children: Vec<_> = (1..=2)
            .map(|seed| {
                Command::new(env!("CARGO_BIN_EXE_magswarm"))
                    .args(sweep_args(&design, seed, 8, &out))
                    .stderr(Stdio::piped())
                    .stdout(Stdio::null())
                    .spawn()
                    .unwrap()
            })
            .collect();
        let outs: Vec<_> = children
            .into_iter()
            .map(|c| c.wait_with_output().unwrap())
            .collect();
        let won: Vec<usize> = (0..2).filter(|&k| outs[k].status.success()).collect();
        assert_eq!(won.len(), 1, "round {round}: {} succeeded", won.len());
        let (w, l) = (won[0], 1 - won[0]);
        let e = stderr_of(&outs[l]);
        // The loser either found the lock held (naming its holder) or came after the winner
        // had finished and found another sweep's folder.
        let pid = outs[w].status.code().map(|_| ());
        assert!(pid.is_some());
        assert!(
            (e.contains(".magswarm.lock") && e.contains("process ") && e.contains("on host"))
                || e.contains("holds another sweep"),
            "round {round}: {e}"
        );
        let table = std::fs::read_to_string(out.join("results.csv")).unwrap();
        assert_eq!(
            table, clean[w],
            "round {round}: the winner's table is not a clean run's"
        );
    }
}

/// A row copied in from another sweep (or written by a run that did not hold the lock) is
/// refused on resume instead of being taken as done.
#[test]
fn a_row_of_another_sweep_is_refused_on_resume() {
    let d = tempfile::tempdir().unwrap();
    let design = design(d.path());
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    for (seed, out) in [(1, &a), (2, &b)] {
        let o = Command::new(env!("CARGO_BIN_EXE_magswarm"))
            .args(sweep_args(&design, seed, 4, out))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr_of(&o));
    }
    // Seed 1's design 2 row replaced by seed 2's (the rows have the same design index).
    let row = "designs/000002.json";
    std::fs::copy(b.join(row), a.join(row)).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_magswarm"))
        .args(sweep_args(&design, 1, 4, &a))
        .output()
        .unwrap();
    let e = stderr_of(&o);
    assert!(!o.status.success(), "{e}");
    assert_says(&e, &["000002.json", "another sweep"]);
}

#[test]
fn a_merge_never_writes_into_its_inputs() {
    let d = tempfile::tempdir().unwrap();
    let design = design(d.path());
    let out = d.path().join("sharded");
    for i in 0..3 {
        let mut args = sweep_args(&design, 1, 6, &out);
        args.extend(["--shard".to_string(), format!("{i}/3")]);
        let o = Command::new(env!("CARGO_BIN_EXE_magswarm"))
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr_of(&o));
    }
    let shard = out.join("shard-0-of-3");
    let before = std::fs::read(shard.join("results.csv")).unwrap();
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let inside = out.join("merged");
    let dotted = format!("{}/..", s(&shard));
    for (target, word) in [
        (s(&out), "is the input folder"),
        (dotted, "is the input folder"),
        (s(&inside), "is inside the input folder"),
        (s(&shard), "is inside the input folder"),
        (s(d.path()), "contains the input folder"),
    ] {
        let o = cli("sweep merge")
            .arg(s(&out))
            .words("--allow-missing")
            .out(&target)
            .run();
        let e = stderr_of(&o);
        assert!(!o.status.success(), "--out {target}: {e}");
        assert!(
            e.contains("--out") && e.contains(word),
            "--out {target}: {e}"
        );
    }
    assert!(!inside.exists());
    assert_eq!(std::fs::read(shard.join("results.csv")).unwrap(), before);
    // A folder beside the inputs is fine, and sees every design.
    let merged = d.path().join("merged");
    let o = cli("sweep merge").arg(s(&out)).out(s(&merged)).ok();
    assert_says(&stderr_of(&o), &["6 of 6 designs"]);
}

/// SIGINT during a sweep: the finished designs stay for resume, and the message says so
/// (it used to say "nothing was written").
#[test]
fn an_interrupted_sweep_says_what_it_kept_for_resume() {
    let d = tempfile::tempdir().unwrap();
    let design = design(d.path());
    let out = d.path().join("s");
    let args = sweep_args(&design, 1, 4000, &out);
    let first_row = out.join("designs/000000.json");
    let (seen, o) = crate::common::signal_when_ready(
        &args,
        || first_row.exists(),
        std::time::Duration::from_secs(60),
        std::time::Duration::from_millis(50),
        "-INT",
    );
    assert!(seen, "no design finished: {}", stderr_of(&o));
    let e = stderr_of(&o);
    if o.status.success() {
        return; // finished before the signal (a very fast machine): nothing to check
    }
    assert_eq!(o.status.code(), Some(130), "{e}");
    assert!(!e.contains("nothing was written"), "{e}");
    assert_says(&e, &["kept for resume", "rerun the same"]);
    assert!(out.join("sweep.json").exists() && first_row.exists());
}

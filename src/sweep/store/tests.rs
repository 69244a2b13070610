//! Tests of `sweep::store`.

use super::*;

#[test]
fn shards_parse_and_refuse_bad_indices() {
    assert_eq!(Shard::parse("2/4").unwrap(), Shard { index: 2, count: 4 });
    for bad in ["4/4", "1", "a/4", "1/0", "-1/4"] {
        let e = Shard::parse(bad).unwrap_err().to_string();
        assert!(e.starts_with("--shard"), "{bad}: {e}");
    }
    let env = |id: &str, n: &str, min: Option<&str>| {
        let (id, n, min) = (id.to_string(), n.to_string(), min.map(str::to_string));
        move |k: &str| match k {
            "SLURM_ARRAY_TASK_ID" => Some(id.clone()),
            "SLURM_ARRAY_TASK_COUNT" => Some(n.clone()),
            "SLURM_ARRAY_TASK_MIN" => min.clone(),
            _ => None,
        }
    };
    assert_eq!(
        Shard::from_slurm(env("3", "4", Some("1"))).unwrap(),
        Some(Shard { index: 2, count: 4 })
    );
    assert!(Shard::from_slurm(env("4", "4", None)).is_err());
    assert_eq!(Shard::from_slurm(|_| None).unwrap(), None);
    // Every design lands in exactly one shard.
    let s: Vec<Shard> = (0..3).map(|i| Shard { index: i, count: 3 }).collect();
    for d in 0..30 {
        assert_eq!(s.iter().filter(|x| x.holds(d)).count(), 1);
    }
}

#[test]
fn rows_round_trip_through_json_and_csv_quotes_text() {
    let cols = vec!["a".to_string(), "b".to_string()];
    let row = Row {
        design: 7,
        status: Status::Overlap,
        values: vec![Some(0.1 + 0.2), None],
        objective: None,
        detail: "magnets 0 and 1 overlap, \"badly\"".into(),
    };
    let back = row_from_json(&row_json(&row, &cols, "0"), &cols).unwrap();
    assert_eq!(back, row);
    let text = csv_text(
        &["design", "status", "a", "b", "objective", "detail"].map(String::from),
        &[&row],
    );
    assert_eq!(
        text.lines().nth(1).unwrap(),
        "7,overlap,3.0000000000000004e-1,,,\"magnets 0 and 1 overlap, \"\"badly\"\"\""
    );
    assert_eq!(format_number(176.0), "176");
    assert_eq!("3.0000000000000004e-1".parse::<f64>().unwrap(), 0.1 + 0.2);
}

/// A folder is another program's only where a listing shows entries and neither `sweep.json`
/// nor the lock file: a sweep starting in it (its lock file alone) or finished (its
/// `sweep.json`) is a sweep's; a missing or empty folder is free; a file is not a folder.
#[test]
fn only_entries_that_no_sweep_made_make_a_folder_foreign() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("s");
    assert!(!foreign_folder(&root), "a missing folder");
    std::fs::create_dir(&root).unwrap();
    assert!(!foreign_folder(&root), "an empty folder");
    std::fs::write(root.join(LOCK_NAME), "").unwrap();
    assert!(!foreign_folder(&root), "a sweep that has just locked it");
    std::fs::write(root.join(".sweep.json.tmp"), "").unwrap();
    assert!(!foreign_folder(&root), "a sweep writing its identity");
    std::fs::remove_file(root.join(LOCK_NAME)).unwrap();
    assert!(foreign_folder(&root), "entries of no sweep");
    std::fs::write(root.join("sweep.json"), "{}").unwrap();
    assert!(!foreign_folder(&root), "a finished sweep");
    assert!(foreign_folder(&root.join("sweep.json")), "a file");
}

/// The same while a sweep's folder comes and goes in another thread (created, locked,
/// identified, unlocked, emptied, removed, as runs leave it): no check in between may call it
/// foreign. Looking for each name in turn, then for any entry, did (a second sweep started
/// beside the first was told its folder "is not a sweep folder").
#[test]
fn a_folder_being_filled_by_a_sweep_is_never_foreign() {
    let d = tempfile::tempdir().unwrap();
    let root = d.path().join("s");
    let done = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| {
            for _ in 0..3000 {
                std::fs::create_dir(&root).unwrap();
                std::fs::write(root.join(LOCK_NAME), "").unwrap();
                std::fs::write(root.join("sweep.json"), "{}").unwrap();
                std::fs::remove_file(root.join(LOCK_NAME)).unwrap();
                std::fs::remove_file(root.join("sweep.json")).unwrap();
                std::fs::remove_dir(&root).unwrap();
            }
            done.store(true, std::sync::atomic::Ordering::SeqCst);
        });
        let mut checks = 0u64;
        while !done.load(std::sync::atomic::Ordering::SeqCst) {
            assert!(!foreign_folder(&root), "foreign after {checks} checks");
            checks += 1;
        }
    });
}

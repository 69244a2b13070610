//! The pipeline cache on disk (src/engine/pipeline_cache.rs): written when a GPU run ends,
//! used by the next; a damaged or foreign file is ignored with a note and rewritten, never a
//! crash, and the map is the same bytes either way; `--no-pipeline-cache` neither reads nor
//! writes it.

use std::path::{Path, PathBuf};

use crate::common;

/// A small GPU field map with the cache under `cache`; its output, and the EXR's bytes.
fn map(cache: &Path, out: &Path, extra: &[&str]) -> (std::process::Output, Vec<u8>) {
    let mut args = vec![
        "field",
        "--backend",
        "gpu",
        "--resolution",
        "24x16",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = common::magswarm_with(&args, &[("MAGSWARM_CACHE_DIR", cache.to_str().unwrap())]);
    assert!(o.status.success(), "{}", common::stderr_of(&o));
    let exr = std::fs::read(out.join("field.exr")).unwrap();
    (o, exr)
}

/// The cache files under `cache`.
fn files(cache: &Path) -> Vec<PathBuf> {
    match std::fs::read_dir(cache) {
        Ok(d) => d.map(|e| e.unwrap().path()).collect(),
        Err(_) => Vec::new(),
    }
}

#[test]
fn a_damaged_or_foreign_pipeline_cache_is_ignored_with_a_note_and_rewritten() {
    let Some(ctx) = common::gpu("a_damaged_or_foreign_pipeline_cache_is_ignored") else {
        return;
    };
    if !ctx
        .device
        .features()
        .contains(wgpu::Features::PIPELINE_CACHE)
    {
        eprintln!(
            "*** SKIPPED: {} keeps no pipeline caches (not Vulkan) ***",
            ctx.summary
        );
        return;
    }
    drop(ctx);
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let (first, exr) = map(&cache, &dir.path().join("a"), &[]);
    assert!(!common::stderr_of(&first).contains("pipeline cache"));
    let written = files(&cache);
    assert_eq!(written.len(), 1, "one cache file: {written:?}");
    let file = &written[0];
    let good = std::fs::read(file).unwrap();
    assert!(good.len() > 16);
    // Read back: no note, the same map.
    let (second, exr2) = map(&cache, &dir.path().join("b"), &[]);
    assert!(!common::stderr_of(&second).contains("pipeline cache"));
    assert_eq!(exr, exr2);
    // Garbage, a flipped byte, a truncation, and intact data that is not wgpu's: each ignored
    // with a note, the map unchanged, the file rewritten whole.
    let mut flipped = good.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x55;
    let foreign = {
        // A well-formed file (our checksum over it) whose payload no driver made.
        let payload = vec![0xa5u8; 300];
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in &payload {
            h = (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
        let mut f = good[..8].to_vec();
        f.extend_from_slice(&h.to_le_bytes());
        f.extend_from_slice(&payload);
        f
    };
    let cases: [(&str, Vec<u8>, &str); 4] = [
        (
            "garbage",
            b"not a pipeline cache at all".repeat(40),
            "is damaged",
        ),
        ("flipped", flipped, "is damaged"),
        ("truncated", good[..good.len() / 3].to_vec(), "is damaged"),
        ("foreign", foreign, "was not made by this driver"),
    ];
    for (name, bytes, says) in cases {
        std::fs::write(file, &bytes).unwrap();
        let (o, e) = map(&cache, &dir.path().join(name), &[]);
        let err = common::stderr_of(&o);
        assert!(
            err.contains(says) && err.contains(file.to_str().unwrap()),
            "{name}: {err}"
        );
        assert_eq!(e, exr, "{name}: the same map");
        let now = std::fs::read(file).unwrap();
        assert_ne!(now, bytes, "{name}: rewritten");
        assert_eq!(files(&cache).len(), 1, "{name}: no temporary file left");
        // The rewritten file is good again: the next run says nothing.
        let (o, _) = map(&cache, &dir.path().join(format!("{name}-again")), &[]);
        assert!(!common::stderr_of(&o).contains("pipeline cache"), "{name}");
    }
    // --no-pipeline-cache: the garbage stays, and nothing is said.
    let garbage = b"left alone".to_vec();
    std::fs::write(file, &garbage).unwrap();
    let (o, e) = map(&cache, &dir.path().join("off"), &["--no-pipeline-cache"]);
    assert!(!common::stderr_of(&o).contains("pipeline cache"));
    assert_eq!(e, exr);
    assert_eq!(std::fs::read(file).unwrap(), garbage);
}

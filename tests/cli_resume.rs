//! `magswarm field --resume`: a map interrupted by SIGINT or killed outright (SIGKILL) continues
//! from its finished chunks and writes the same bytes as a run that was never interrupted; a
//! checkpoint of other parameters or a damaged chunk is never used. The references are fresh
//! uninterrupted runs without --resume (EXR and PNG compared byte for byte).

use crate::common;
use crate::common::assert_says;
use crate::common::magswarm;

use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::Duration;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A CPU map of 64 x 4096 in chunks of 16 rows: 256 chunks, about 2 s here.
fn map_args(out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = [
        "field",
        "--backend",
        "cpu",
        "--resolution",
        "64x4096",
        "--quantities",
        "b,jacobian",
        "--chunk-points",
        "1024",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    a.push(out.to_str().unwrap().to_string());
    // A flag of `extra` that is already there replaces its value.
    let mut k = 0;
    while k < extra.len() {
        match a.iter().position(|x| x == extra[k]) {
            Some(i) if k + 1 < extra.len() && !extra[k + 1].starts_with("--") => {
                a[i + 1] = extra[k + 1].to_string();
                k += 2;
            }
            _ => {
                a.push(extra[k].to_string());
                k += 1;
            }
        }
    }
    a
}

fn checkpoint_dir(out: &Path) -> PathBuf {
    out.join(".magswarm-resume-field")
}

fn chunks(out: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(checkpoint_dir(out))
        .map(|r| {
            r.flatten()
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "f32"))
                .collect()
        })
        .unwrap_or_default()
}

/// Starts the map with --resume and stops it with `signal` once `at_least` chunks are on disk;
/// returns the run's output.
fn interrupted(out: &Path, signal: &str, at_least: usize) -> Output {
    let (seen, o) = common::signal_when_ready(
        &map_args(out, &["--resume"]),
        || chunks(out).len() >= at_least,
        Duration::from_secs(120),
        Duration::ZERO,
        signal,
    );
    assert!(
        seen,
        "the run never stored {at_least} chunks: {}",
        stderr(&o)
    );
    o
}

fn same_files(a: &Path, b: &Path) {
    for f in ["field.exr", "bmag.png"] {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(x == y, "{f} of {a:?} and {b:?} differ");
    }
}

fn reused(o: &Output) -> usize {
    let e = stderr(o);
    let line = e
        .lines()
        .find(|l| l.contains("chunk(s) read back"))
        .unwrap_or_else(|| panic!("no `read back` line: {e}"));
    line.split_whitespace()
        .find_map(|w| w.parse().ok())
        .expect("a count")
}

#[test]
fn a_killed_or_interrupted_map_resumes_to_the_same_bytes() {
    let d = tempfile::tempdir().unwrap();
    let fresh = d.path().join("fresh");
    let o = magswarm(&map_args(&fresh, &[]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        !checkpoint_dir(&fresh).exists(),
        "a run without --resume keeps chunks"
    );

    // SIGKILL: nothing can be cleaned up; the finished chunks stay, the staging folder too.
    let killed = d.path().join("killed");
    let o = interrupted(&killed, "-KILL", 20);
    assert_eq!(o.status.code(), None, "not killed: {}", stderr(&o));
    let kept = chunks(&killed).len();
    assert!(
        (20..256).contains(&kept),
        "{kept} chunks kept of 256: the run finished before the kill"
    );
    let o = magswarm(&map_args(&killed, &["--resume"]));
    assert!(o.status.success(), "{}", stderr(&o));
    let n = reused(&o);
    assert!(n >= 20 && n <= kept, "{n} chunks reused, {kept} were kept");
    assert!(stderr(&o).contains("left by a run that was killed"));
    same_files(&fresh, &killed);
    assert!(
        !checkpoint_dir(&killed).exists(),
        "the checkpoint outlives the map"
    );
    let listing: Vec<String> = std::fs::read_dir(&killed)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(listing.len(), 3, "{listing:?}");
    let manifest = std::fs::read_to_string(killed.join("manifest.json")).unwrap();
    assert_says(&manifest, &["\"chunks_reused\""]);

    // SIGINT: the staging folder goes, the checkpoint stays, and the user is told how to go on.
    let stopped = d.path().join("stopped");
    let o = interrupted(&stopped, "-INT", 10);
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert_says(&stderr(&o), &["rerun the same command with --resume"]);
    let names: Vec<String> = std::fs::read_dir(&stopped)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, [".magswarm-resume-field"], "left: {names:?}");
    // A run without --resume says the checkpoint is there and leaves it alone.
    let elsewhere = magswarm(&map_args(&stopped, &["--quantities", "b"]));
    assert!(elsewhere.status.success(), "{}", stderr(&elsewhere));
    assert!(stderr(&elsewhere).contains("add --resume"));
    assert!(!chunks(&stopped).is_empty());
    let o = magswarm(&map_args(&stopped, &["--resume"]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(reused(&o) >= 10);
    same_files(&fresh, &stopped);
}

#[test]
fn a_checkpoint_of_other_parameters_or_a_damaged_chunk_is_not_used() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("map");
    let o = interrupted(&out, "-KILL", 30);
    assert_eq!(o.status.code(), None);
    // Damage: a chunk cut short, and one whose values were changed (same length: it would be
    // read back; that the bytes then differ shows the chunks are what the output is made of).
    let mut files = chunks(&out);
    files.sort();
    let cut = std::fs::read(&files[0]).unwrap();
    std::fs::write(&files[0], &cut[..cut.len() - 4]).unwrap();

    // Other parameters (here one magnet's polarization): every chunk is discarded.
    let scene = d.path().join("s.toml");
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper_actuator.toml"),
    )
    .unwrap();
    let changed = text.replacen("1.2", "1.1", 1);
    assert_ne!(changed, text, "the scene has no 1.2 to change");
    std::fs::write(&scene, changed).unwrap();
    let o = magswarm(&map_args(
        &out,
        &["--resume", "--scene", scene.to_str().unwrap()],
    ));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_says(&stderr(&o), &["discarded"]);
    assert!(!stderr(&o).contains("read back"), "{}", stderr(&o));
    let reference = d.path().join("reference");
    let r = magswarm(&map_args(&reference, &["--scene", scene.to_str().unwrap()]));
    assert!(r.status.success(), "{}", stderr(&r));
    same_files(&reference, &out);

    // The same parameters with one chunk cut short: that chunk is evaluated again.
    let fresh = d.path().join("fresh");
    assert!(magswarm(&map_args(&fresh, &[])).status.success());
    let again = d.path().join("again");
    let o = interrupted(&again, "-KILL", 30);
    assert_eq!(o.status.code(), None);
    let mut files = chunks(&again);
    files.sort();
    let kept = files.len();
    let bytes = std::fs::read(&files[0]).unwrap();
    std::fs::write(&files[0], &bytes[..bytes.len() - 4]).unwrap();
    let o = magswarm(&map_args(&again, &["--resume"]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(reused(&o) < kept, "a damaged chunk was read back");
    same_files(&fresh, &again);

    // A chunk of the right length with other values is read back: the output changes, so the
    // resumed bytes really come from the chunks (and the test above can fail).
    let tampered = d.path().join("tampered");
    let o = interrupted(&tampered, "-KILL", 30);
    assert_eq!(o.status.code(), None);
    let mut files = chunks(&tampered);
    files.sort();
    let mut bytes = std::fs::read(&files[0]).unwrap();
    for b in &mut bytes[24..64] {
        *b ^= 0x55;
    }
    std::fs::write(&files[0], &bytes).unwrap();
    let o = magswarm(&map_args(&tampered, &["--resume"]));
    assert!(o.status.success(), "{}", stderr(&o));
    let x = std::fs::read(fresh.join("field.exr")).unwrap();
    let y = std::fs::read(tampered.join("field.exr")).unwrap();
    assert!(x != y, "the stored chunks are not what the map is made of");
}

#[test]
fn a_gpu_map_resumes_to_the_same_bytes() {
    let Some(_ctx) = common::gpu("a_gpu_map_resumes_to_the_same_bytes") else {
        return;
    };
    let d = tempfile::tempdir().unwrap();
    let args = |out: &Path, resume: bool| {
        // 1024 chunks: the GPU is much faster than the CPU per chunk.
        let mut a = map_args(out, &["--quantities", "b,grad,force"]);
        a[2] = "gpu".into();
        a[4] = "64x16384".into();
        if resume {
            a.push("--resume".into());
        }
        a
    };
    let fresh = d.path().join("fresh");
    let o = magswarm(&args(&fresh, false));
    assert!(o.status.success(), "{}", stderr(&o));
    let out = d.path().join("resumed");
    let _ = common::signal_when_ready(
        &args(&out, true),
        || chunks(&out).len() >= 5,
        Duration::from_secs(120),
        Duration::ZERO,
        "-KILL",
    );
    let kept = chunks(&out).len();
    let o = magswarm(&args(&out, true));
    assert!(o.status.success(), "{}", stderr(&o));
    if kept > 0 && kept < 1024 {
        assert!(reused(&o) > 0, "{}", stderr(&o));
    } else {
        eprintln!("note: the GPU map finished ({kept} chunks) before the kill; resumed nothing");
    }
    same_files(&fresh, &out);
}

/// A box map whose chunks are two whole slices each (64 x 64 slices in chunks of 8192 points,
/// 128 chunks on the CPU): each slice is stored on its own. Killed and resumed, and resumed with
/// the second slice of a finished chunk missing (that chunk is evaluated again, both slices), it
/// writes the bytes of a run never interrupted, and counts as read back only the whole chunks.
#[test]
fn a_box_map_of_two_slices_per_chunk_resumes_to_the_same_bytes() {
    let d = tempfile::tempdir().unwrap();
    let box_args = |out: &Path, resume: bool| {
        let mut extra = vec![
            "--box=-0.02,0.02,-0.02,0.02,0.03,0.07",
            "--resolution",
            "64x64x256",
            "--chunk-points",
            "8192",
        ];
        if resume {
            extra.push("--resume");
        }
        map_args(out, &extra)
    };
    let fresh = d.path().join("fresh");
    let o = magswarm(&box_args(&fresh, false));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(common::read_manifest(&fresh)["chunk"]["slices"], 2);
    for missing_slice in [false, true] {
        let out = d.path().join(format!("killed{missing_slice}"));
        let (seen, o) = common::signal_when_ready(
            &box_args(&out, true),
            || chunks(&out).len() >= 40,
            Duration::from_secs(120),
            Duration::ZERO,
            "-KILL",
        );
        assert!(seen && o.status.code().is_none(), "{}", stderr(&o));
        let mut files = chunks(&out);
        files.sort();
        let kept = files.len();
        assert!((40..256).contains(&kept), "{kept} slices kept of 256");
        // One file per slice, named by its layer and its rows (all of them).
        let name = |f: &PathBuf| f.file_name().unwrap().to_string_lossy().into_owned();
        assert_eq!(name(&files[0]), "L00000-000000-000063.f32");
        assert_eq!(name(&files[1]), "L00001-000000-000063.f32");
        if missing_slice {
            std::fs::remove_file(&files[1]).unwrap();
        }
        let o = magswarm(&box_args(&out, true));
        assert!(o.status.success(), "{}", stderr(&o));
        let n = reused(&o);
        // Read back are whole chunks only: without slice 1, slice 0 is evaluated again too,
        // and not counted as read back.
        let most = if missing_slice { kept - 2 } else { kept };
        assert!(n >= 38 && n <= most, "{n} slices read back of {kept} kept");
        same_files(&fresh, &out);
    }
}

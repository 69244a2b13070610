//! Bad design files and flags name the key and write nothing.

use super::*;
use crate::common::assert_says;

#[test]
fn bad_design_files_and_flags_name_the_key_and_write_nothing() {
    let d = tempfile::tempdir().unwrap();
    let cases = bad_designs();
    for (k, (text, key)) in cases.iter().enumerate() {
        let design = write(d.path(), &format!("bad{k}.toml"), text);
        let out = d.path().join(format!("out{k}"));
        let e = fails(&run(cli("sweep").flag("--design", s(&design)).out(s(&out))));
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
        assert_says(&e, &[want]);
        assert!(!out.exists());
    }
    outputs_and_scenes_that_cannot_be_swept(d.path(), &design, &out);
}

/// Design files each broken in one key, and what the error must name.
fn bad_designs() -> Vec<(String, &'static str)> {
    vec![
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
    ]
}

/// An output that is a file, or a folder of other things, is not taken over; a merge of a
/// folder that holds no sweep and a base scene without a workspace are refused.
fn outputs_and_scenes_that_cannot_be_swept(dir: &Path, design: &Path, out: &Path) {
    let file = write(dir, "a_file", "x");
    let e = fails(&run(cli("sweep").flag("--design", s(design)).out(s(&file))));
    assert_says(&e, &["not a sweep folder"]);
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "x");
    let other = dir.join("other");
    std::fs::create_dir(&other).unwrap();
    write(&other, "notes.txt", "mine");
    let e = fails(&run(cli("sweep")
        .flag("--design", s(design))
        .out(s(&other))));
    assert_says(&e, &["not a sweep folder"]);
    assert_eq!(std::fs::read_dir(&other).unwrap().count(), 1);
    let e = fails(&run(cli("sweep merge").arg(s(dir)).out(s(out))));
    assert_says(&e, &["neither a sweep folder"]);
    // A base scene without a workspace cannot be swept.
    let bare = write(
        dir,
        "bare.toml",
        magswarm::scene::DEFAULT_SCENE_TOML
            .split("# --- Swarm")
            .next()
            .unwrap(),
    );
    let e = fails(&run(cli("sweep")
        .scene(s(&bare))
        .flag("--design", s(design))
        .out(s(out))));
    assert_says(&e, &["[workspace]"]);
    assert!(!out.exists());
}

//! `magswarm field` with several scenes (src/cli/field_batch.rs): one device for every map,
//! each scene's map into its own folder under `--out`, each the same bytes as a run of that
//! scene alone; folders of scenes; what is refused before any map is written.

use std::path::Path;

use crate::common;
use crate::common::repo_scene as scene;

fn field(args: &[&str]) -> std::process::Output {
    common::magswarm_with(
        &[&["field", "--resolution", "40x24"][..], args].concat(),
        &[],
    )
}

/// The map of `scene` made alone on `backend`, its EXR's bytes.
fn alone(dir: &Path, scene: &str, backend: &str) -> Vec<u8> {
    let out = dir.join(format!("alone-{backend}-{}", scene.replace('/', "_")));
    let o = field(&[
        "--scene",
        scene,
        "--backend",
        backend,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::stderr_of(&o));
    std::fs::read(out.join("field.exr")).unwrap()
}

#[test]
fn several_scenes_are_mapped_each_into_its_folder_as_alone() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (scene("paper_actuator.toml"), scene("fig2a_system1.toml"));
    let mut backends = vec!["cpu"];
    if common::gpu("several_scenes_are_mapped_each_into_its_folder_as_alone").is_some() {
        backends.push("gpu");
    }
    for backend in backends {
        let out = dir.path().join(format!("both-{backend}"));
        let o = field(&[
            "--scene",
            &a,
            "--scene",
            &b,
            "--backend",
            backend,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", common::stderr_of(&o));
        assert!(common::stderr_of(&o).contains("2 maps on one device"));
        for (name, path) in [("paper_actuator", &a), ("fig2a_system1", &b)] {
            let got = std::fs::read(out.join(name).join("field.exr")).unwrap();
            assert_eq!(got, alone(dir.path(), path, backend), "{backend}: {name}");
            let m = common::read_manifest(&out.join(name));
            assert!(
                m.to_string().contains(name),
                "{backend}: the manifest names {name}"
            );
        }
    }
    // A folder of scenes: its .toml files in name order, anything else left out.
    let scenes = dir.path().join("scenes");
    std::fs::create_dir(&scenes).unwrap();
    std::fs::copy(&a, scenes.join("one.toml")).unwrap();
    std::fs::copy(&b, scenes.join("two.toml")).unwrap();
    std::fs::write(scenes.join("notes.txt"), "not a scene").unwrap();
    let out = dir.path().join("folder");
    let o = field(&[
        "--scene",
        scenes.to_str().unwrap(),
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::stderr_of(&o));
    let mut made: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    made.sort();
    assert_eq!(made, ["one", "two"]);
    // (The EXR's header names its scene file, so the twin is the same file mapped alone.)
    let two = scenes.join("two.toml");
    let twin = alone(dir.path(), two.to_str().unwrap(), "cpu");
    assert_eq!(
        std::fs::read(out.join("two").join("field.exr")).unwrap(),
        twin
    );
}

#[test]
fn a_batch_that_cannot_be_made_whole_is_refused_before_any_map() {
    let dir = tempfile::tempdir().unwrap();
    let a = scene("paper_actuator.toml");
    let twin = dir.path().join("x").join("paper_actuator.toml");
    std::fs::create_dir_all(twin.parent().unwrap()).unwrap();
    std::fs::copy(&a, &twin).unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "[[actuator.magnet]]\ndimension = [0.01, -0.01, 0.01]\n",
    )
    .unwrap();
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let cases: [(&[&str], &str); 4] = [
        (
            &["--scene", &a, "--scene", twin.to_str().unwrap()],
            "would both be mapped into",
        ),
        (
            &["--scene", &a, "--scene", bad.to_str().unwrap()],
            "bad.toml: cannot load the scene",
        ),
        (
            &["--scene", empty.to_str().unwrap()],
            "holds no .toml scene",
        ),
        (
            &[
                "--scene",
                &a,
                "--scene",
                &scene("fig2a_system1.toml"),
                "--resume",
            ],
            "--resume continues one map",
        ),
    ];
    for (i, (args, says)) in cases.iter().enumerate() {
        let out = dir.path().join(format!("out{i}"));
        let o = field(
            &[
                args,
                &["--backend", "cpu", "--out", out.to_str().unwrap()][..],
            ]
            .concat(),
        );
        assert!(!o.status.success(), "case {i}");
        let err = common::stderr_of(&o);
        assert!(err.contains(says), "case {i}: {err}");
        assert!(!out.exists(), "case {i}: no output folder");
    }
}

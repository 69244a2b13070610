//! `magswarm steer` end to end: the files it writes, reproducibility, and bad input (a path
//! outside the workspace, a goal the planner cannot reach, a bad schedule, a frame that is not
//! a rotation, a calibration file that does not match): a clear error naming the key or line,
//! a non-zero exit and no output folder.

use crate::common;
use crate::common::{cli, magswarm};

use std::path::Path;

/// A scene file: the embedded default with one robot and `extra` appended.
fn scene_file(dir: &Path, name: &str, extra: &str) -> String {
    let base = common::one_robot_scene_toml();
    let p = dir.join(name);
    std::fs::write(&p, format!("{base}\n{extra}")).unwrap();
    p.to_str().unwrap().to_string()
}

const SHORT_PATH: &str = "[steering]
path = { shape = \"polyline\", vertices = [[0.0, 0.0], [0.0015, 0.0]], spacing = 5e-4 }
control = \"closed_loop\"
start_offset = [0.0005, 0.0]
";

#[test]
fn steer_writes_its_files_and_repeats_itself_exactly() {
    let d = tempfile::tempdir().unwrap();
    let s = scene_file(d.path(), "s.toml", SHORT_PATH);
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    for out in [&a, &b] {
        cli("steer")
            .scene(&s)
            .words("--robots 3 --format png,svg")
            .out(out)
            .ok();
    }
    common::assert_svg_says(
        &a.join("steer.svg"),
        &[
            "planned path",
            "robot",
            "convergence point",
            "error (µm)",
            "goal reached",
            "workspace frame",
        ],
    );
    for f in [
        "path.csv",
        "errors.csv",
        "summary.json",
        "steer.png",
        "manifest.json",
    ] {
        assert!(a.join(f).is_file(), "{f} missing");
    }
    // Open loop leaves each goal when its predicted time is over, unobserved: the error plot
    // says so instead of "reached".
    let open = scene_file(
        d.path(),
        "open.toml",
        &SHORT_PATH.replace("closed_loop", "open_loop"),
    );
    let c = d.path().join("c");
    cli("steer").scene(&open).words("--format svg").out(&c).ok();
    let texts = common::svg_texts(&c.join("steer.svg"));
    assert!(
        texts
            .iter()
            .any(|t| t == "goal left on schedule (not observed)"),
        "{texts:?}"
    );
    assert!(!texts.iter().any(|t| t.contains("reached")), "{texts:?}");
    // The robot stays in the planned path's view, so the force background computed beside the
    // run is the figure's.
    let manifest = common::read_manifest(&c);
    assert_eq!(
        manifest["figure_background"],
        "computed beside the run (the planned path's view)"
    );
    assert!(
        manifest["timings_s"]["figure_background_beside_the_run"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    for f in ["path.csv", "errors.csv", "steer.png"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs between two runs of the same scene and seed"
        );
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["worlds"], 3);
    assert_eq!(summary["goals"], 4);
    assert_eq!(summary["goals_reached"], 12);
    // Closed loop: each goal is left once the robot is seen within 200 um.
    assert!(summary["goal_error"]["max_um"].as_f64().unwrap() < 260.0);
    let path = std::fs::read_to_string(a.join("path.csv")).unwrap();
    assert!(path.starts_with(
        "robot,t,x,y,z,goal_x,goal_y,goal_z,act_x,act_y,act_z,cp_x,cp_y,cp_z,obs_x,obs_y,obs_z,\
         ref_x,ref_y,ref_z\n"
    ));
}

#[test]
fn a_replayed_schedule_moves_the_robot_with_the_actuator() {
    let d = tempfile::tempdir().unwrap();
    let s = scene_file(d.path(), "s.toml", "");
    let sched = d.path().join("sched.csv");
    std::fs::write(&sched, "t,dx,dy,dz\n0,0,0,0\n1,0.001,0,0\n").unwrap();
    let out = d.path().join("o");
    cli("steer")
        .scene(&s)
        .flag("--schedule", &sched)
        .words("--duration 15")
        .out(&out)
        .ok();
    let path = std::fs::read_to_string(out.join("path.csv")).unwrap();
    let last = common::last_csv_row(&path);
    // Robot x (column 2) follows the actuator's x (column 8) plus the convergence point's x.
    assert!((last[1] - 15.0).abs() < 1e-9);
    assert!(
        (last[2] - (last[8] + 0.0)).abs() < 5e-6,
        "robot x {} vs actuator x {}",
        last[2],
        last[8]
    );
    assert!((last[8] - 0.001).abs() < 1e-15);
}

/// Runs `steer` with a bad input and checks the error names `what`, the exit is non-zero and
/// no output folder was made.
fn refused(args: &[&str], out: &Path, what: &[&str]) {
    let mut all = args.to_vec();
    all.extend(["--out", out.to_str().unwrap()]);
    let o = magswarm(&all);
    let err = common::stderr_of(&o);
    assert!(!o.status.success(), "accepted: {args:?}");
    for w in what {
        assert!(err.contains(w), "`{w}` not in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.exists(), "an output folder was left: {err}");
}

#[test]
fn bad_steering_input_names_the_key_or_line_and_writes_nothing() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("never");
    std::fs::write(d.path().join("calibration.toml"), "[camera]\nwidth = 100\n").unwrap();
    let slow = SHORT_PATH
        .replace("closed_loop", "open_loop")
        .replace("[steering]\n", "[steering]\ngoal_timeout = 0.5\n");
    // Scenes refused: (file, text, what the message must say).
    let scenes: [(&str, &str, &[&str]); 4] = [
        // A path that leaves the workspace.
        (
            "outside.toml",
            "[steering]\n[steering.path]\nshape = \"rectangle\"\nsize = [0.04, 0.01]\n",
            &["steering.path", "outside the workspace"],
        ),
        // A goal the arm cannot bring the robot to in time.
        ("slow.toml", &slow, &["goal 0", "steering.goal_timeout"]),
        // A frame whose rotation is not orthonormal.
        (
            "rot.toml",
            "[frames]\neff_T_act = { position = [0, 0, 0], rotation = [[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] }\n",
            &["frames.eff_T_act.rotation", "is not a rotation"],
        ),
        // A calibration file that is not one.
        (
            "cal.toml",
            "[frames]\ncalibration = \"calibration.toml\"\n",
            &[
                "frames.calibration",
                "not a calibration written by `magswarm calibrate`",
            ],
        ),
    ];
    for (name, text, words) in scenes {
        let s = scene_file(d.path(), name, text);
        refused(&["steer", "--scene", &s], &out, words);
    }
    // Schedules: times that do not increase, and NaN.
    let s = scene_file(d.path(), "plain.toml", "");
    for (body, what) in [
        (
            "t,dx,dy,dz\n0,0,0,0\n1,0,0,0\n1,0.001,0,0\n",
            "line 4: t = 1 s does not increase",
        ),
        ("t,dx,dy,dz\n0,0,0,0\n1,NaN,0,0\n", "line 3: dx is NaN"),
    ] {
        let f = d.path().join("bad.csv");
        std::fs::write(&f, body).unwrap();
        refused(
            &["steer", "--scene", &s, "--schedule", f.to_str().unwrap()],
            &out,
            &[what],
        );
    }
    // An ensemble of no worlds.
    let s = scene_file(d.path(), "none.toml", SHORT_PATH);
    refused(
        &["steer", "--scene", &s, "--robots", "0", "--backend", "gpu"],
        &out,
        &["--robots", "got 0"],
    );
}

/// `--backend gpu`: the ensemble as one swarm on the device. Two runs give the same files, the
/// manifest and summary name the engine, and the worlds decide as on the f64 CPU path (the
/// same goals reached; errors within the 5 um of tests/steering.rs's TWIN_TOLERANCE).
#[test]
fn steer_on_the_gpu_repeats_itself_and_agrees_with_the_cpu() {
    if common::gpu("steer_on_the_gpu_repeats_itself_and_agrees_with_the_cpu").is_none() {
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let s = scene_file(d.path(), "s.toml", SHORT_PATH);
    let run = |name: &str, backend: &str| {
        let out = d.path().join(name);
        cli("steer")
            .scene(&s)
            .words("--robots 3")
            .flag("--backend", backend)
            .out(&out)
            .ok();
        out
    };
    let (a, b, c) = (run("a", "gpu"), run("b", "gpu"), run("c", "cpu"));
    for f in ["path.csv", "errors.csv", "steer.png"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs between two GPU runs of the same scene and seed"
        );
    }
    let json = |p: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    let (g, cpu) = (json(&a.join("summary.json")), json(&c.join("summary.json")));
    assert_eq!(g["backend"], "gpu");
    assert_eq!(g["precision"], "f32");
    assert_eq!(json(&a.join("manifest.json"))["backend"], "gpu");
    assert_eq!(g["goals_reached"], cpu["goals_reached"]);
    for k in ["mean_um", "max_um"] {
        let (x, y) = (
            g["goal_error"][k].as_f64().unwrap(),
            cpu["goal_error"][k].as_f64().unwrap(),
        );
        assert!(
            (x - y).abs() < 5.0,
            "goal error {k}: gpu {x} um, cpu {y} um"
        );
    }
}

#[test]
fn a_calibration_written_by_calibrate_is_read_as_the_microscopes_frame() {
    let d = tempfile::tempdir().unwrap();
    let cal = d.path().join("cal");
    cli("calibrate --synthetic --views 6").out(&cal).ok();
    let s = scene_file(
        d.path(),
        "s.toml",
        &format!(
            "[frames]\ncalibration = \"{}\"\n{SHORT_PATH}[steering.microscope]\nfov = 10.0\n",
            cal.join("calibration.toml").display()
        ),
    );
    let out = d.path().join("o");
    cli("steer").scene(&s).out(&out).ok();
}

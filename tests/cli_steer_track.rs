//! `magswarm steer` with the tracking law: bad settings are refused before the run, naming the
//! key and the value, and leave no output folder; a good one writes the reference beside the
//! robot in path.csv.

use crate::common::{assert_says, cli, magswarm};
use std::path::Path;

use crate::common;

/// A one-robot scene with `[steering]` holding `keys` and a short polyline; `robot` edits the
/// robot's lines (the default: none).
fn track_scene(dir: &Path, keys: &str, robot: Option<(&str, &str)>) -> String {
    let mut base = common::one_robot_scene_toml();
    if let Some((from, to)) = robot {
        assert!(base.contains(from));
        base = base.replace(from, to);
    }
    let p = dir.join("s.toml");
    std::fs::write(
        &p,
        format!(
            "{base}
[steering]
path = {{ shape = \"polyline\", vertices = [[0.0, 0.0], [0.0015, 0.0]], spacing = 5e-4 }}
control = \"closed_loop\"
{keys}
"
        ),
    )
    .unwrap();
    p.to_str().unwrap().to_string()
}

/// A bad setting: the `[steering]` keys, an edit of the robot's lines, what the message says.
type Case<'a> = (&'a str, Option<(&'a str, &'a str)>, &'a [&'a str]);

/// Each bad setting: exit 1, the key and the value (or what is missing) in the message, no
/// output folder.
#[test]
fn bad_tracking_settings_are_refused_naming_the_key() {
    let weak = Some(("ms = 1.0e6", "ms = 2.0e4"));
    let cases: [Case; 10] = [
        ("law = \"track\"", None, &["steering.speed", "missing"]),
        (
            "law = \"track\"\nspeed = 0.0",
            None,
            &["steering.speed", "is 0"],
        ),
        (
            "law = \"track\"\nspeed = -1e-4",
            None,
            &["steering.speed", "-0.0001"],
        ),
        (
            "law = \"track\"\nspeed = nan",
            None,
            &["steering.speed", "NaN"],
        ),
        (
            "law = \"track\"\nspeed = 6e-3",
            None,
            &["steering.speed", "0.006", "steering.motion.speed"],
        ),
        (
            "law = \"paper\"\nspeed = 4e-4",
            None,
            &["steering.speed", "law = \\\"track\\\""],
        ),
        (
            "law = \"track\"\nspeed = 4e-4\nkp = 2.0",
            None,
            &["steering.kp", "steering.track.kp"],
        ),
        (
            "law = \"track\"\nspeed = 4e-4",
            weak,
            &["steering.speed = 0.0004", "at most"],
        ),
        (
            "[steering.uncertainty]\nviscosity = -0.1",
            None,
            &["steering.uncertainty.viscosity", "-0.1"],
        ),
        (
            "[steering.uncertainty]\nsuccess_tolerance = 0.0",
            None,
            &["steering.uncertainty.success_tolerance", "is 0"],
        ),
    ];
    for (keys, robot, wanted) in cases {
        let d = tempfile::tempdir().unwrap();
        let scene = track_scene(d.path(), keys, robot);
        let out = d.path().join("o");
        let o = cli("steer").scene(&scene).out(&out).run();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{keys}: {err}");
        for w in wanted {
            let w = w.replace("\\\"", "\"");
            assert!(err.contains(&w), "{keys}: `{w}` not in: {err}");
        }
        assert!(!out.exists(), "{keys}: an output folder was left");
    }
}

/// A tracking run writes its reference point in path.csv beside the robot, and the summary
/// names the law.
#[test]
fn a_tracking_run_records_its_reference() {
    let d = tempfile::tempdir().unwrap();
    let scene = track_scene(d.path(), "law = \"track\"\nspeed = 4e-4", None);
    let out = d.path().join("o");
    steered(&scene, &[], &out);
    let path = std::fs::read_to_string(out.join("path.csv")).unwrap();
    let header: Vec<&str> = path.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (x, rx) = (col("x"), col("ref_x"));
    let last = common::last_csv_row(&path);
    assert!(
        (last[x] - last[rx]).abs() < 2e-5,
        "{} vs {}",
        last[x],
        last[rx]
    );
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert_says(&summary, &["closed_loop (track)"]);
}

/// A scene of two robots: a replay moves both (one row block each in path.csv); with a
/// `steering.start_offset` too, or steered instead of replayed, it is refused naming the keys.
#[test]
fn a_replay_of_two_robots_moves_both_and_mixed_starts_are_refused() {
    let two = Some((
        "positions = [[0.0, 0.0, 0.059]]",
        "positions = [[0.0, 0.0, 0.059], [0.0006, 0.0, 0.0586]]",
    ));
    let d = tempfile::tempdir().unwrap();
    let sched = d.path().join("sched.csv");
    std::fs::write(&sched, "t,dx,dy,dz\n0,0,0,0\n1,0.001,0,0\n").unwrap();
    let sched = sched.to_str().unwrap();
    let scene = track_scene(d.path(), "", two);
    let out = d.path().join("o");
    steered(&scene, &["--schedule", sched, "--duration", "2"], &out);
    let path = std::fs::read_to_string(out.join("path.csv")).unwrap();
    let robots: std::collections::BTreeSet<&str> = path
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(robots.into_iter().collect::<Vec<_>>(), ["0", "1"]);
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert_says(&summary, &["\"worlds\": 2"]);
    // Both kinds of start at once.
    let scene = track_scene(d.path(), "start_offset = [0.0005, 0.0]", two);
    let out2 = d.path().join("o2");
    let o = cli("steer")
        .scene(&scene)
        .flag("--schedule", sched)
        .out(&out2)
        .run();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_says(&err, &["steering.start_offset", "robots.positions"]);
    assert!(!out2.exists());
    // Steered, not replayed.
    let scene = track_scene(d.path(), "", two);
    let o = cli("steer").scene(&scene).out(&out2).run();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_says(&err, &["--schedule", "2 starts"]);
    assert!(!out2.exists());
}

/// `magswarm steer --scene scene ARGS --out out`, which must succeed.
fn steered(scene: &str, args: &[&str], out: &Path) {
    let mut all = vec!["steer", "--scene", scene];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let o = magswarm(&all);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn robot_path(out: &Path) -> Vec<[f64; 4]> {
    let path = std::fs::read_to_string(out.join("path.csv")).unwrap();
    path.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [v[1], v[2], v[3], v[4]]
        })
        .collect()
}

/// An open-loop tracking plan written with --plan-out and replayed with --schedule moves the
/// robot as the plan's own run did (within 1 um at every recorded frame), and the plan's own
/// run follows the path (the planner's model is the truth here).
#[test]
fn an_open_loop_plan_replays_as_its_own_run() {
    let d = tempfile::tempdir().unwrap();
    let scene = track_scene(d.path(), "law = \"track\"\nspeed = 4e-4", None);
    let text = std::fs::read_to_string(&scene)
        .unwrap()
        .replace("control = \"closed_loop\"", "control = \"open_loop\"");
    std::fs::write(&scene, text).unwrap();
    let (own, replayed) = (d.path().join("own"), d.path().join("replayed"));
    let plan = d.path().join("plan.csv");
    steered(&scene, &["--plan-out", plan.to_str().unwrap()], &own);
    assert_eq!(
        std::fs::read(&plan).unwrap(),
        std::fs::read(own.join("plan.csv")).unwrap()
    );
    steered(&scene, &["--schedule", plan.to_str().unwrap()], &replayed);
    let (a, b) = (robot_path(&own), robot_path(&replayed));
    assert_eq!(a.len(), b.len());
    let worst = a
        .iter()
        .zip(&b)
        .map(|(p, q)| {
            assert_eq!(p[0], q[0]);
            ((p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2) + (p[3] - q[3]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-6, "{worst} m");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(own.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["control"], "open_loop (track)");
    // The plan's own run records the planner's reference beside the robot.
    let path = std::fs::read_to_string(own.join("path.csv")).unwrap();
    let last = path.lines().last().unwrap().split(',').collect::<Vec<_>>();
    let rx: f64 = last[last.len() - 3].parse().unwrap();
    assert!(
        rx.is_finite(),
        "no reference in {}",
        path.lines().last().unwrap()
    );
    let mean = summary["path_error_world0"]["mean_um"].as_f64().unwrap();
    assert!(mean < 5.0, "path error {mean} um");
    // --plan-out on a scene without a tracking plan.
    let closed = track_scene(d.path(), "", None);
    let o = cli("steer")
        .scene(&closed)
        .words("--plan-out x.csv --out none")
        .run();
    assert!(String::from_utf8_lossy(&o.stderr).contains("--plan-out"));
    assert_eq!(o.status.code(), Some(1));
}

//! Runs bounded before they start: steering paths, steering runs, optimiser populations and
//! GPU ensembles too large for the machine or the device are refused at once with their
//! estimate, no output folder and little memory; a closed loop whose robot is lost ends at
//! the default `steering.max_time` with an exit status that says so; a robot may not start
//! in a perturbation magnet; messages say what happened (design keys, empty populations).

use std::path::Path;

use crate::common::{self, assert_says, cli, repo_scene as scene_path, stderr_of, write, Cli};

fn fig18() -> String {
    std::fs::read_to_string(scene_path("steer_fig18_closed_loop.toml")).unwrap()
}

/// The Fig. 18 scene with `from` replaced by `to` (asserting it was there).
fn fig18_with(from: &str, to: &str) -> String {
    let s = fig18();
    assert!(s.contains(from), "the Fig. 18 scene changed: no `{from}`");
    s.replace(from, to)
}

const VERTICES: &str = "vertices = [[-0.006, -0.003], [-0.002, 0.003], [0.0, -0.002], [0.003, 0.003], [0.006, -0.001], [0.002, -0.004]]";

/// A one-millimetre path of two goals, no start spread: a cheap closed loop.
fn short_path() -> String {
    fig18_with(VERTICES, "vertices = [[-0.001, 0.0], [0.0, 0.0]]")
        .replace("start_spread = 5e-4", "start_spread = 0.0")
        .replace("spacing = 5e-4", "spacing = 1e-3")
}

/// A refusal of a run that would not fit: fast, small, with the words of its estimate, and
/// no output folder.
fn assert_refused_before_work(line: Cli, out: &Path, words: &[&str]) {
    let args = line.args().to_vec();
    let m = line.measured();
    let e = stderr_of(&m.output);
    assert_eq!(m.output.status.code(), Some(1), "{args:?}: {e}");
    for w in words {
        assert!(e.contains(w), "{args:?}: `{w}` not in: {e}");
    }
    assert!(!out.exists(), "{args:?} left {}", out.display());
    assert!(
        m.peak_rss < 100 << 20,
        "{args:?}: peak RSS {} MB",
        m.peak_rss >> 20
    );
    // Refused before any work: the runs asked for would take hours or exhaust memory. The
    // bound is far above the few tens of milliseconds measured, so that a busy machine passes.
    assert!(m.seconds < 10.0, "{args:?}: {:.1} s", m.seconds);
}

#[test]
fn steering_paths_and_runs_are_bounded_before_they_start() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let o = out.to_str().unwrap();
    let spacing = write(
        d.path(),
        "spacing.toml",
        &fig18_with("spacing = 5e-4", "spacing = 1e-15"),
    );
    let spiral = write(
        d.path(),
        "spiral.toml",
        &fig18_with(
            &format!("shape = \"polyline\"\n{VERTICES}\nspacing = 5e-4"),
            "shape = \"spiral\"\nr0 = 0.001\npitch = 1e-12\nturns = 1e9\nspacing = 1.0",
        ),
    );
    let hold = write(
        d.path(),
        "hold.toml",
        &fig18_with("tolerance = 200e-6", "tolerance = 200e-6\nhold = 1e12"),
    );
    let schedule = write(
        d.path(),
        "schedule.csv",
        "t,dx,dy,dz\n0,0,0,0\n1e12,0.001,0,0\n",
    );
    let fig = scene_path("steer_fig18_closed_loop.toml");
    let (spacing, spiral, hold, schedule) = (
        spacing.to_str().unwrap(),
        spiral.to_str().unwrap(),
        hold.to_str().unwrap(),
        schedule.to_str().unwrap(),
    );
    assert_refused_before_work(
        cli("steer").scene(spacing).out(o),
        &out,
        &["steering.path.spacing", "goal points", "at most 10^6"],
    );
    assert_refused_before_work(
        cli("steer").scene(spiral).out(o),
        &out,
        &["steering.path.turns", "1000000000"],
    );
    assert_refused_before_work(
        cli("steer").scene(hold).out(o),
        &out,
        &["steering.hold", "steps", "at most 4294967295 steps"],
    );
    assert_refused_before_work(
        cli("steer").scene(&fig).flag("--schedule", schedule).out(o),
        &out,
        &["the --schedule's last time", "1e12 s", "steps"],
    );
    assert_refused_before_work(
        cli("steer")
            .scene(&fig)
            .flag("--schedule", schedule)
            .words("--duration 1e12")
            .out(o),
        &out,
        &["--duration sets", "steps"],
    );
    // 10^7 worlds: every world's goal events would not fit in this machine's memory.
    assert_refused_before_work(
        cli("steer").scene(&fig).words("--robots 10000000").out(o),
        &out,
        &["10000000 world(s)", "in memory", "--robots"],
    );
}

/// An ensemble that fits the host's memory but not the device's binding limit is refused
/// before its worlds exist (the check once came after 9.4 GB of host worlds).
#[test]
fn gpu_ensembles_beyond_the_device_s_limits_are_refused_before_any_world_exists() {
    let Some(ctx) = common::gpu("gpu_ensembles_beyond_the_device_s_limits") else {
        return;
    };
    // Twice the worlds whose field records fill the largest binding (32 bytes a world).
    let worlds = (2 * ctx.max_binding_bytes() / 32).to_string();
    drop(ctx);
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let scene = write(d.path(), "short.toml", &short_path());
    assert_refused_before_work(
        cli("steer")
            .scene(&scene)
            .flag("--robots", &worlds)
            .words("--backend gpu")
            .out(&out),
        &out,
        &["--robots", "binding limit", "robots at most"],
    );
}

#[test]
fn optimiser_populations_are_bounded_by_their_memory() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let design = scene_path("designs/actuator_search.toml");
    let paper = scene_path("paper_actuator.toml");
    assert_refused_before_work(
        cli("optimize")
            .scene(&paper)
            .flag("--design", &design)
            .words("--particles 100000000 --iterations 2")
            .out(&out),
        &out,
        &["300000000 design(s)", "in memory", "--particles"],
    );
}

/// The robot is lost at 0.5 s (the workspace jumps 1 m away, out of the microscopes' view):
/// without a `max_time` the run used to go on for ever. It now ends at the default, writes its
/// outputs with the last goal not reached, and exits with status 3.
#[test]
fn a_closed_loop_with_a_lost_robot_ends_at_the_default_max_time() {
    let d = tempfile::tempdir().unwrap();
    let text = short_path()
        + "\n[[steering.disturbance]]\nkind = \"workspace\"\nat = 0.5\ndisplacement = [1.0, 0.0, 0.0]\n";
    let scene = write(d.path(), "lost.toml", &text);
    let out = d.path().join("out");
    let o = cli("steer").scene(&scene).out(&out).run();
    let e = stderr_of(&o);
    assert_eq!(o.status.code(), Some(3), "{e}");
    assert_says(&e, &["stopped at steering.max_time"]);
    let loaded = magswarm::scene::Scene::load(Some(&scene)).unwrap();
    let spec = loaded.steering_spec().unwrap();
    assert!(spec.max_time_is_default && spec.max_time.is_finite());
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let end = summary["time_s"]["max"].as_f64().unwrap();
    assert!(
        (end - spec.max_time).abs() <= 2e-3,
        "ended at {end} s, default max_time {} s",
        spec.max_time
    );
    let errors = std::fs::read_to_string(out.join("errors.csv")).unwrap();
    let last = errors.lines().last().unwrap();
    assert!(
        last.ends_with(",0"),
        "the last goal counted as reached: {errors}"
    );
}

#[test]
fn a_robot_may_not_start_in_a_perturbation_magnet() {
    let d = tempfile::tempdir().unwrap();
    // The path starts at (u, v) = (-6, -3) mm: (x, z) = (-6, 56) mm in the actuator frame,
    // which is the base frame without [frames].
    let magnet = "\n[[steering.disturbance]]\nkind = \"magnet\"\ndimension = [0.002, 0.002, 0.002]\npolarization = [0.0, 0.0, 1.0]\nposition = [-0.006, 0.0, 0.056]\non = ON\noff = 5.0\n";
    let out = d.path().join("out");
    let run = |on: &str| {
        let scene = write(d.path(), "p.toml", &(fig18() + &magnet.replace("ON", on)));
        cli("steer").scene(&scene).out(&out).run()
    };
    let o = run("0.0");
    let e = stderr_of(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert_says(&e, &["start", "steering.disturbance[0]", "radius"]);
    assert!(!out.exists());
    // Brought later, the same magnet is a disturbance the robot meets, not a bad start: the
    // check passes (the run is not waited for: only that it got past the start is asserted).
    let scene = write(
        d.path(),
        "p.toml",
        &(fig18() + &magnet.replace("ON", "1.0")),
    );
    let loaded = magswarm::scene::Scene::load(Some(&scene)).unwrap();
    let spec = loaded.steering_spec().unwrap();
    let swarm = loaded.swarm.clone().unwrap();
    assert!(magswarm::steer::SteerSetup::new(&spec, &loaded.actuator, &swarm).is_ok());
}

#[test]
fn messages_name_design_keys_once_and_empty_populations_rightly() {
    let d = tempfile::tempdir().unwrap();
    let design = write(
        d.path(),
        "bad.toml",
        "[[parameter]]\nname = \"x\"\nrange = [1.0]\nbind = [{ key = \"actuator.magnet[0].position[0]\" }]\n[objective]\nterms = [{ metric = \"cp_z_m\" }]\n",
    );
    let out = d.path().join("out");
    let o = cli("sweep")
        .scene(scene_path("paper_actuator.toml"))
        .flag("--design", &design)
        .out(&out)
        .run();
    let e = stderr_of(&o);
    assert!(!o.status.success());
    assert_says(&e, &["design key `parameter[0].range"]);
    assert!(!e.contains("scene key"), "{e}");
    assert_eq!(
        e.matches("parameter[0].range").count(),
        1,
        "said twice: {e}"
    );
    // A population of no robots exists: the message says so instead of asking for one.
    let scene = write(
        d.path(),
        "empty.toml",
        &magswarm::scene::PAPER_SCENE_TOML.replace("count = 200", "count = 0"),
    );
    let o = cli("swarm").scene(&scene).out(&out).run();
    let e = stderr_of(&o);
    assert!(!o.status.success());
    assert!(
        e.contains("place no robot") && !e.contains("add a `[[robots]]`"),
        "{e}"
    );
}

/// `--steps-per-dispatch` of 0, beyond any device's limit, or beyond this device's (on
/// lavapipe its loop budget) is refused naming the flag, with no output folder.
#[test]
fn steps_per_dispatch_settings_beyond_the_limits_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let o = out.to_str().unwrap();
    for k in ["0", "65537"] {
        for cmd in ["swarm", "basin"] {
            let r = cli(cmd).flag("--steps-per-dispatch", k).out(o).run();
            let e = stderr_of(&r);
            assert!(!r.status.success(), "{cmd} {k}: {e}");
            assert_says(&e, &["--steps-per-dispatch is", "65536"]);
            assert!(!out.exists());
        }
    }
    if common::gpu("steps_per_dispatch_settings_beyond_the_limits_are_refused").is_none() {
        return;
    }
    let r = cli("swarm --backend gpu --steps-per-dispatch 65536")
        .out(o)
        .run();
    let e = stderr_of(&r);
    if r.status.success() {
        // A discrete GPU takes the largest setting: nothing to refuse.
        assert!(!e.contains("runs at most"), "{e}");
        return;
    }
    assert_says(
        &e,
        &["--steps-per-dispatch is 65536; this device runs at most"],
    );
    assert!(!out.exists());
}

//! Reliability of the binary on hostile input, one test per row of the reliability issue's
//! table: output targets that are not regular files, outputs equal to inputs, many magnets on
//! the GPU, negative numbers in flags, impossible sizes, interrupts, workspaces through
//! magnets, far points, overflowing scenes and misspelt adapter variables.

use crate::common;
use crate::common::assert_says;
use crate::common::cli;

use std::os::unix::fs::{symlink, FileTypeExt};
use std::path::Path;
use std::process::{Command, Output};

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn points_file(dir: &Path) -> String {
    let p = dir.join("p.csv");
    std::fs::write(&p, "x,y,z\n0,0,0.05\n0.01,0,0.06\n").unwrap();
    p.display().to_string()
}

/// The default scene with its magnets replaced by `magnets` TOML blocks.
fn scene_with_magnets(magnets: &str) -> String {
    let base = include_str!("../scenes/paper_actuator.toml");
    let start = base.find("# System 1, right").unwrap();
    let end = base.find("# --- Swarm").unwrap();
    format!("{}{}\n{}", &base[..start], magnets, &base[end..])
}

/// `n` 4 mm cubes on a grid in the plane z = -0.05 m (below the default workspace).
fn grid_magnets(n: usize) -> String {
    let side = (n as f64).sqrt().ceil() as usize;
    let mut s = String::new();
    for i in 0..n {
        let (a, b) = ((i % side) as f64, (i / side) as f64);
        s += &format!(
            "[[actuator.magnet]]\ndimension = [0.004, 0.004, 0.004]\npolarization = [0.0, 0.0, {}]\nposition = [{:?}, {:?}, -0.05]\n\n",
            if (i % 2) == 0 { 1.2 } else { -1.2 },
            (a - side as f64 / 2.0) * 0.006,
            (b - side as f64 / 2.0) * 0.006
        );
    }
    s
}

#[test]
fn devices_fifos_and_links_are_written_in_place_not_replaced() {
    let d = tempfile::tempdir().unwrap();
    let pts = points_file(d.path());
    // /dev/null (a character device; as root the old rename replaced it for the whole machine).
    cli("eval").points(&pts).words("--out /dev/null").ok();
    let md = std::fs::symlink_metadata("/dev/null").unwrap();
    assert!(md.file_type().is_char_device(), "/dev/null was replaced");
    // /dev/stdout through a pipe.
    let o = cli("eval").points(&pts).words("--out /dev/stdout").ok();
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("x,y,z,bx"));
    // A symlink: followed, and stays a link.
    let real = d.path().join("real.csv");
    let link = d.path().join("link.csv");
    symlink(&real, &link).unwrap();
    cli("eval").points(&pts).out(&link).ok();
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(std::fs::read_to_string(&real).unwrap().starts_with("x,y,z"));
    // A FIFO: its reader gets the bytes and it stays a FIFO.
    let fifo = d.path().join("pipe");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let reader = {
        let f = fifo.clone();
        std::thread::spawn(move || std::fs::read_to_string(f).unwrap())
    };
    cli("eval").points(&pts).out(&fifo).ok();
    assert!(reader.join().unwrap().starts_with("x,y,z"));
    assert!(std::fs::symlink_metadata(&fifo)
        .unwrap()
        .file_type()
        .is_fifo());
}

#[test]
fn an_output_that_is_an_input_is_refused_and_overwriting_says_so() {
    let d = tempfile::tempdir().unwrap();
    let pts = points_file(d.path());
    let before = std::fs::read_to_string(&pts).unwrap();
    let o = cli("eval").points(&pts).out(&pts).run();
    assert!(!o.status.success());
    assert_says(&stderr(&o), &["is the input"]);
    assert_eq!(std::fs::read_to_string(&pts).unwrap(), before);
    // The same file under another name (a hard link) too.
    let alias = d.path().join("alias.csv");
    std::fs::hard_link(&pts, &alias).unwrap();
    let o = cli("eval").points(&pts).out(&alias).run();
    assert!(!o.status.success());
    assert_eq!(std::fs::read_to_string(&pts).unwrap(), before);
    // An existing output is replaced, and the run says so.
    let out = d.path().join("o.csv");
    std::fs::write(&out, "old").unwrap();
    let o = cli("eval").points(&pts).out(&out).run();
    assert!(o.status.success());
    assert_says(&stderr(&o), &["replaced the existing file"]);
    // -q keeps the note back (notes of the commands go through the same logger as the
    // library's).
    let o = cli("-q eval").points(&pts).out(&out).run();
    assert!(o.status.success());
    assert!(!stderr(&o).contains("note:"), "{}", stderr(&o));
    // A folder as --out of eval is refused.
    let o = cli("eval")
        .points(&pts)
        .out(d.path().to_str().unwrap())
        .run();
    assert!(!o.status.success());
    assert_says(&stderr(&o), &["a folder"]);
}

#[test]
fn hundreds_of_magnets_run_on_the_gpu_without_panic() {
    if common::gpu("hundreds_of_magnets_run_on_the_gpu_without_panic").is_none() {
        return;
    }
    let d = tempfile::tempdir().unwrap();
    // 200 magnets at 512 x 512: the interpolation nodes of 1 Mi-point chunks needed 800 MiB,
    // over lavapipe's 128 MiB binding limit (a panic inside wgpu before).
    let scene = d.path().join("many.toml");
    std::fs::write(&scene, scene_with_magnets(&grid_magnets(200))).unwrap();
    let s = scene.to_str().unwrap();
    let out = d.path().join("map");
    cli("field")
        .scene(s)
        .words("--backend gpu --resolution 512x512")
        .out(&out)
        .ok();
    assert!(out.join("field.exr").exists());
    // The GPU swarm with 1000 magnets (a panic before).
    let scene = d.path().join("thousand.toml");
    let text = scene_with_magnets(&grid_magnets(1000)).replace("count = 200", "count = 20");
    std::fs::write(&scene, text).unwrap();
    let out = d.path().join("swarm");
    cli("swarm")
        .scene(&scene)
        .words("--backend gpu --duration 0.01")
        .out(&out)
        .ok();
    assert!(out.join("final.csv").exists());
}

#[test]
fn negative_numbers_are_accepted_in_every_range_flag() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("box");
    cli("field --backend cpu --box -0.02,0.02,-0.01,0.01,0.03,0.05 --resolution 4x4x2")
        .out(&out)
        .ok();
    let out = d.path().join("plane");
    cli("field --backend cpu --u-range -0.03,0.03 --v-range -0.01,0.02 --origin -0.01,0,0 --u-axis 1,0,0 --v-axis 0,0,-1 --resolution 4x4").out(&out).ok();
    cli("cpoint --backend cpu --u-range -0.03,0.03 --offset -0.0").ok();
    // Defaults are printed as they must be typed.
    let help = String::from_utf8_lossy(&cli("field --help").run().stdout).into_owned();
    assert_says(&help, &["[default: -0.03,0.03]"]);
}

#[test]
fn impossible_sizes_are_refused_before_any_work() {
    let d = tempfile::tempdir().unwrap();
    let o = cli("bench field --resolution 65536x65536 --backend cpu").run();
    assert!(!o.status.success());
    assert_says(&stderr(&o), &["in memory"]);
    let o = cli("bench swarm --robots 1000000000 --backend cpu").run();
    assert!(!o.status.success());
    assert_says(&stderr(&o), &["choose fewer --robots"]);
    // A swarm whose trajectories cannot fit any disk here: 2e7 frames of 200 robots.
    let out = d.path().join("s");
    let o = cli("swarm --backend cpu --duration 1e6").out(&out).run();
    assert!(!o.status.success());
    assert_says(&stderr(&o), &["free"]);
    assert!(!out.exists());
}

#[test]
fn sigint_and_sigterm_remove_the_partial_output_and_a_later_run_cleans_stale_folders() {
    let d = tempfile::tempdir().unwrap();
    for (sig, code) in [("-INT", 130), ("-TERM", 143)] {
        let out = d.path().join(format!("map{code}"));
        // Signalled once the staging folder exists (the run is under way) and 300 ms on.
        let staged = |p: &Path| {
            std::fs::read_dir(p).is_ok_and(|mut r| {
                r.any(|e| {
                    e.unwrap()
                        .file_name()
                        .to_string_lossy()
                        .starts_with(".magswarm-partial-")
                })
            })
        };
        let (seen, o) = common::signal_when_ready(
            &[
                "field",
                "--backend",
                "cpu",
                "--resolution",
                "2048x2048",
                "--quantities",
                "b,jacobian",
                "--out",
                out.to_str().unwrap(),
            ],
            || staged(&out),
            std::time::Duration::from_secs(60),
            std::time::Duration::from_millis(300),
            sig,
        );
        assert!(seen, "the run never started: {}", stderr(&o));
        assert_eq!(o.status.code(), Some(code), "{}", stderr(&o));
        assert_says(&stderr(&o), &["interrupted"]);
        assert!(
            !out.exists(),
            "the output folder the run made is left: {out:?}"
        );
    }
    // A leftover of a killed process (SIGKILL cannot be handled) is removed by the next run.
    let out = d.path().join("kept");
    let stale = out.join(".magswarm-partial-4194999");
    std::fs::create_dir_all(&stale).unwrap();
    std::fs::write(stale.join("field.exr"), "partial").unwrap();
    let o = cli("field --backend cpu --resolution 4x4").out(&out).ok();
    assert!(!stale.exists());
    assert_says(&stderr(&o), &["left by a run that was killed"]);
}

#[test]
fn a_workspace_through_a_magnet_is_a_warning_naming_it() {
    let d = tempfile::tempdir().unwrap();
    let scene = d.path().join("cut.toml");
    let text = include_str!("../scenes/paper_actuator.toml")
        .replace("origin = [0.0, 0.0, 0.059]", "origin = [0.0, 0.0, 0.004]")
        .replace("count = 200\n", "")
        .replace(
            "random = { u = [-0.0145, 0.0145], v = [-0.0095, 0.0095] }",
            "positions = [[0.0, 0.0, 0.013]]",
        );
    std::fs::write(&scene, text).unwrap();
    let out = d.path().join("s");
    let o = cli("swarm")
        .scene(&scene)
        .words("--backend cpu --duration 0.01")
        .out(&out)
        .run();
    let e = stderr(&o);
    assert_says(&e, &["the workspace intersects actuator.magnet[0]"]);
    // The default scene does not warn.
    let o = cli("swarm --backend cpu --duration 0.01")
        .out(d.path().join("ok").to_str().unwrap())
        .run();
    assert!(!stderr(&o).contains("intersects"), "{}", stderr(&o));
}

#[test]
fn eval_is_right_far_away_and_counts_overflow_apart_from_edges() {
    let d = tempfile::tempdir().unwrap();
    let pts = d.path().join("far.csv");
    std::fs::write(&pts, "x,y,z\n0,0,1000\n0,0,10000\n").unwrap();
    let out = d.path().join("o.csv");
    cli("eval").points(&pts).out(&out).ok();
    let act = magswarm::scene::Scene::default_scene().actuator;
    let text = std::fs::read_to_string(&out).unwrap();
    for (line, z) in text.lines().skip(1).zip([1e3, 1e4]) {
        let bx: f64 = line.split(',').nth(3).unwrap().parse().unwrap();
        let p = glam::DVec3::new(0.0, 0.0, z);
        let dip: f64 = act
            .magnets
            .iter()
            .map(|m| {
                magswarm::physics::dipole::dipole_field(m.moment(), p - m.position)
                    .b
                    .x
            })
            .sum();
        assert!(
            ((bx - dip) / dip).abs() < 1e-6,
            "z = {z}: {bx} vs dipoles {dip}"
        );
    }
    // A polarization that overflows is refused, naming the key.
    let scene = common::write(
        d.path(),
        "huge.toml",
        "[[actuator.magnet]]\ndimension = [0.01, 0.01, 0.01]\npolarization = [0.0, 0.0, 1e300]\n",
    );
    let o = cli("eval").scene(&scene).points(&pts).out(&out).run();
    assert!(!o.status.success());
    assert_says(&stderr(&o), &["actuator.magnet[0].polarization"]);
    // A point on an edge is counted as such, and not as an overflow.
    std::fs::write(&pts, "x,y,z\n0.01,0.01,0\n").unwrap();
    let cube = common::write(d.path(), "cube.toml", common::CUBE_SCENE);
    let o = cli("eval").scene(&cube).points(&pts).out(&out).run();
    assert!(o.status.success());
    assert!(stderr(&o).contains("1 point(s) lie exactly on a magnet edge"));
    assert!(!stderr(&o).contains("non-finite"));
}

#[test]
fn misspelt_adapter_variables_name_themselves() {
    let d = tempfile::tempdir().unwrap();
    let pts = points_file(d.path());
    let out = d.path().join("o.csv");
    // `eval` on `backend` with one variable set: its stderr, the run having failed.
    let fails_with = |backend: &str, var: &str, value: &str| {
        cli("eval")
            .points(&pts)
            .out(&out)
            .flag("--backend", backend)
            .env(var, value)
            .fails()
    };
    let e = fails_with("gpu", "WGPU_BACKEND", "bogus");
    assert_says(&e, &["WGPU_BACKEND=`bogus` is not understood"]);
    let e = fails_with("auto", "WGPU_POWER_PREF", "bogus");
    assert_says(&e, &["WGPU_POWER_PREF"]);
    // A filter that excludes every adapter says so, and lists what the machine has.
    if common::gpu("misspelt_adapter_variables_name_themselves").is_some() {
        let e = fails_with("gpu", "WGPU_BACKEND", "metal");
        assert_says(&e, &["without that filter this machine has"]);
    }
}

#[test]
fn info_prints_no_error_line_on_a_headless_machine() {
    let o = cli("info").run();
    assert!(o.status.success());
    let e = stderr(&o);
    assert!(
        !e.lines().any(|l| l.starts_with("error:")),
        "info printed an error line: {e}"
    );
}

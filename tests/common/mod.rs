//! Helpers shared by the integration tests: the magpylib fixture reader.

#![allow(dead_code)]

mod cli;
pub mod skips;
pub use cli::{cli, Cli};

use glam::{DMat3, DQuat, DVec3};
use magswarm::physics::{Actuator, CuboidMagnet};
use serde_json::Value;

/// Many cheap designs (no basin) for sweeps: `tests/fixtures/designs/spacing_tilt.toml`, which
/// tools/slurm_sweep_check.sh sweeps too.
pub const CHEAP_DESIGN: &str = include_str!("../fixtures/designs/spacing_tilt.toml");

/// A scene of one 2 cm cube polarised 1 T along z at the origin (edges at +-0.01 m).
pub const CUBE_SCENE: &str =
    "[[actuator.magnet]]\ndimension = [0.02, 0.02, 0.02]\npolarization = [0, 0, 1]\n";

/// The `[steering]` keys of a short closed loop (two goals 2.2 mm apart, 0.5 px of microscope
/// noise, starts spread over 0.3 mm), less its tolerance: the steering engines' twin tests.
pub const SHORT_CLOSED_LOOP: &str = "microscope = { noise_px = 0.5 }
path = { shape = \"polyline\", vertices = [[0.0, 0.0], [0.002, 0.001]], spacing = 5e-4 }
control = \"closed_loop\"
start_spread = 3e-4
hold = 0.2
";

/// The numbers of the last line of a CSV table (a run's final state in `path.csv`).
pub fn last_csv_row(table: &str) -> Vec<f64> {
    let line = table.lines().last().expect("an empty table");
    line.split(',')
        .map(|v| {
            v.parse()
                .unwrap_or_else(|_| panic!("not a number: {v} in {line}"))
        })
        .collect()
}

/// The path of a scene file in the repository's `scenes/` folder.
pub fn repo_scene(name: &str) -> String {
    format!("{}/scenes/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// One fixture point.
pub struct FixturePoint {
    pub kind: String,
    pub p: DVec3,
    pub b: DVec3,
    pub distance_sizes: f64,
    pub inside: bool,
    /// Rows i = B_i, columns k = d/dx_k, as a DMat3 with column k = dB/dx_k.
    pub jacobian_fd: Option<DMat3>,
}

/// One fixture case: a magnet set and its points.
pub struct FixtureCase {
    pub name: String,
    pub size: f64,
    pub actuator: Actuator,
    pub points: Vec<FixturePoint>,
}

/// A JSON array of numbers.
pub fn f64s(v: &Value) -> Vec<f64> {
    let a = v.as_array().unwrap_or_else(|| panic!("not an array: {v}"));
    a.iter().map(|x| x.as_f64().unwrap()).collect()
}

/// A JSON array of three numbers.
pub fn v3(v: &Value) -> DVec3 {
    let a = f64s(v);
    DVec3::new(a[0], a[1], a[2])
}

/// Loads `tests/fixtures/magpylib_cuboids.json` (made by `tools/make_fixtures.py`).
pub fn load_fixtures() -> Vec<FixtureCase> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/magpylib_cuboids.json"
    );
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    doc["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let magnets = c["magnets"]
                .as_array()
                .unwrap()
                .iter()
                .map(|m| {
                    let q = f64s(&m["quaternion"]);
                    CuboidMagnet {
                        dimension: v3(&m["dimension"]),
                        polarization: v3(&m["polarization"]),
                        position: v3(&m["position"]),
                        orientation: DQuat::from_xyzw(q[0], q[1], q[2], q[3]).normalize(),
                    }
                })
                .collect();
            let points = c["points"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| FixturePoint {
                    kind: p["kind"].as_str().unwrap().to_string(),
                    p: v3(&p["p"]),
                    b: v3(&p["b"]),
                    distance_sizes: p["distance_sizes"].as_f64().unwrap(),
                    inside: p["inside"].as_bool().unwrap(),
                    jacobian_fd: p.get("jacobian_fd").map(|j| {
                        let rows: Vec<DVec3> = j.as_array().unwrap().iter().map(v3).collect();
                        DMat3::from_cols(rows[0], rows[1], rows[2]).transpose()
                    }),
                })
                .collect();
            FixtureCase {
                name: c["name"].as_str().unwrap().to_string(),
                size: c["size"].as_f64().unwrap(),
                actuator: Actuator { magnets },
                points,
            }
        })
        .collect()
}

/// Frobenius norm.
pub fn fro(m: DMat3) -> f64 {
    (m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared()).sqrt()
}

/// The library's seeded generator with the draws the tests need.
pub struct Rng(magswarm::rng::SplitMix64);

impl Rng {
    /// A generator seeded from `MAGSWARM_TEST_SEED`, else from the clock; the seed is printed
    /// so that any failure can be rerun exactly.
    pub fn fresh(test: &str) -> Self {
        let seed = magswarm::rng::SplitMix64::fresh_seed();
        eprintln!("{test}: MAGSWARM_TEST_SEED={seed}");
        Self(magswarm::rng::SplitMix64::new(seed))
    }

    pub fn seeded(seed: u64) -> Self {
        Self(magswarm::rng::SplitMix64::new(seed))
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        self.0.unit()
    }

    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        self.0.normal()
    }

    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    pub fn unit_vector(&mut self) -> DVec3 {
        loop {
            let v = DVec3::new(self.normal(), self.normal(), self.normal());
            if let Some(u) = v.try_normalize() {
                return u;
            }
        }
    }

    /// A uniformly random rotation.
    pub fn rotation(&mut self) -> DQuat {
        let v = glam::DVec4::new(self.normal(), self.normal(), self.normal(), self.normal());
        let v = v.normalize();
        DQuat::from_xyzw(v.x, v.y, v.z, v.w)
    }

    /// A random magnet of about `size` metres at about `spread` from the origin.
    pub fn magnet(&mut self, size: f64, spread: f64) -> CuboidMagnet {
        let dimension = DVec3::new(
            self.uniform(0.5, 1.5),
            self.uniform(0.5, 1.5),
            self.uniform(0.5, 1.5),
        ) * size;
        CuboidMagnet {
            dimension,
            polarization: self.unit_vector() * self.uniform(0.2, 1.5),
            position: self.unit_vector() * self.uniform(0.0, spread),
            orientation: self.rotation(),
        }
    }

    /// A random point inside `m`, at most `reach` (below 1) of the way from its centre to its
    /// faces along each of its axes.
    pub fn inside(&mut self, m: &CuboidMagnet, reach: f64) -> DVec3 {
        let r = DVec3::new(
            self.uniform(-reach, reach),
            self.uniform(-reach, reach),
            self.uniform(-reach, reach),
        );
        m.position + m.orientation * (r * 0.5 * m.dimension)
    }
}

/// Richardson-extrapolated central differences of `f` at `p` with step `h`:
/// column k = d f / d x_k, error O(h^4).
pub fn richardson_jacobian(f: impl Fn(DVec3) -> DVec3, p: DVec3, h: f64) -> DMat3 {
    let col = |k: usize| {
        let mut e = DVec3::ZERO;
        e[k] = 1.0;
        let d = |s: f64| (f(p + e * s) - f(p - e * s)) / (2.0 * s);
        (4.0 * d(h / 2.0) - d(h)) / 3.0
    };
    DMat3::from_cols(col(0), col(1), col(2))
}

/// Richardson gradient of a scalar function.
pub fn richardson_gradient(f: impl Fn(DVec3) -> f64, p: DVec3, h: f64) -> DVec3 {
    // The first row of the Jacobian of (f, 0, 0): the same differences, term for term.
    richardson_jacobian(|q| DVec3::new(f(q), 0.0, 0.0), p, h).row(0)
}

/// Distance from `p` to the surface of `m` (positive outside and inside alike).
pub fn surface_distance(m: &CuboidMagnet, p: DVec3) -> f64 {
    let q = m.to_local(p).abs() - 0.5 * m.dimension;
    if q.max_element() < 0.0 {
        -q.max_element()
    } else {
        q.max(DVec3::ZERO).length()
    }
}

/// The GPU selected by the environment, or `None` with a loud note when there is none (and
/// the test counted in the skips printed after the harness's summary, [`skips`]).
/// With `MAGSWARM_REQUIRE_GPU=1` (set by .ci/run) a missing adapter fails the test instead.
pub fn gpu(test: &str) -> Option<magswarm::gpu::GpuContext> {
    let instance = magswarm::gpu::instance_from_env();
    match magswarm::gpu::GpuContext::from_env(&instance) {
        Ok(ctx) => {
            eprintln!("{test}: running on {}", ctx.summary);
            Some(ctx)
        }
        Err(e) => {
            if std::env::var("MAGSWARM_REQUIRE_GPU").as_deref() == Ok("1") {
                panic!("{test}: MAGSWARM_REQUIRE_GPU=1 but {e}");
            }
            eprintln!("\n*** {test}: SKIPPED, no GPU adapter: {e} ***\n");
            skips::record(test);
            None
        }
    }
}

/// A test's device, the kernels it tests compiled on it, and its fresh random stream.
pub type GpuKit<P> = (magswarm::gpu::GpuContext, P, Rng);

/// [`gpu`] and the kernels `make` compiles on it; None (the test skipped) without a GPU.
fn gpu_with<P, E: std::fmt::Debug>(
    test: &str,
    make: impl FnOnce(&magswarm::gpu::GpuContext) -> Result<P, E>,
) -> Option<(magswarm::gpu::GpuContext, P)> {
    let ctx = gpu(test)?;
    let kernels = make(&ctx).unwrap();
    Some((ctx, kernels))
}

/// [`gpu_with`] and the test's fresh random stream.
fn gpu_kit<P, E: std::fmt::Debug>(
    test: &str,
    make: impl FnOnce(&magswarm::gpu::GpuContext) -> Result<P, E>,
) -> Option<GpuKit<P>> {
    gpu_with(test, make).map(|(ctx, kernels)| (ctx, kernels, Rng::fresh(test)))
}

/// The set-up of every swarm kernel test: [`gpu_kit`] with the swarm's kernels.
pub fn gpu_swarm(test: &str) -> Option<GpuKit<magswarm::gpu::swarm::SwarmPipeline>> {
    gpu_kit(test, magswarm::gpu::swarm::SwarmPipeline::new)
}

/// The set-up of the field kernel tests: [`gpu_kit`] with the field's kernels.
pub fn gpu_field(test: &str) -> Option<GpuKit<magswarm::gpu::field::FieldPipeline>> {
    gpu_kit(test, magswarm::gpu::field::FieldPipeline::new)
}

/// The device and the swarm kernels compiled on it (no random stream), or `None` (said
/// loudly, as [`gpu`] says it) without an adapter.
pub fn swarm_device(
    test: &str,
) -> Option<(
    magswarm::gpu::GpuContext,
    magswarm::gpu::swarm::SwarmPipeline,
)> {
    gpu_with(test, magswarm::gpu::swarm::SwarmPipeline::new)
}

/// What stderr said.
pub fn stderr_of(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Starts magswarm with `args`, polls `ready` until it holds (at most `timeout`), waits
/// `settle`, sends `signal` (`-INT`, `-TERM`, `-KILL`) and returns whether `ready` was seen
/// and what the process printed and how it ended. A run that finishes first is signalled
/// anyway (the signal then finds no process and is ignored).
pub fn signal_when_ready<S: AsRef<std::ffi::OsStr>>(
    args: &[S],
    ready: impl Fn() -> bool,
    timeout: std::time::Duration,
    settle: std::time::Duration,
    signal: &str,
) -> (bool, std::process::Output) {
    use std::process::{Command, Stdio};
    let child = Command::new(env!("CARGO_BIN_EXE_magswarm"))
        .args(args)
        .stderr(Stdio::piped())
        .spawn()
        .expect("start magswarm");
    let t0 = std::time::Instant::now();
    let mut seen = ready();
    while !seen && t0.elapsed() < timeout {
        std::thread::sleep(std::time::Duration::from_millis(5));
        seen = ready();
    }
    std::thread::sleep(settle);
    let _ = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status();
    (seen, child.wait_with_output().expect("wait for magswarm"))
}

/// The paper's actuator with the workspace 4 mm above the magnets' centres, so that it cuts
/// them, and robots on a 12 x 6 grid of the plane where each is more than 0.5 mm (twice the
/// 250 um robot's radius) from every magnet, which the magnets pull in.
pub fn magnets_cut_scene_toml() -> String {
    let base = magswarm::scene::Scene::paper_scene();
    let mut at = Vec::new();
    for i in 0..12 {
        for j in 0..6 {
            let p = DVec3::new(-0.0143 + 0.0026 * i as f64, 0.0, 0.0045 + 0.0017 * j as f64);
            if base.actuator.magnets.iter().all(|m| m.distance(p) > 5e-4) {
                at.push(format!("[{:?}, 0.0, {:?}]", p.x, p.z));
            }
        }
    }
    magswarm::scene::PAPER_SCENE_TOML
        .replace("origin = [0.0, 0.0, 0.059]", "origin = [0.0, 0.0, 0.004]")
        .replace("count = 200\n", "")
        .replace(
            "random = { u = [-0.0145, 0.0145], v = [-0.0095, 0.0095] }",
            &format!("positions = [{}]", at.join(", ")),
        )
}

/// The paper scene's text (its actuator, fluid and workspace) with its 200 random robots
/// replaced by one robot (at the workspace origin), as the steering tests start from.
pub fn one_robot_scene_toml() -> String {
    let base = magswarm::scene::PAPER_SCENE_TOML.replace(
        "count = 200\nrandom = { u = [-0.0145, 0.0145], v = [-0.0095, 0.0095] }   # plane coordinates, m",
        "positions = [[0.0, 0.0, 0.059]]",
    );
    assert!(
        !base.contains("count = 200"),
        "the paper scene's robots changed"
    );
    base
}

/// The `<text>` contents of an SVG figure file (panics unless it parses as XML with an
/// `<svg>` root and embeds a font with every character of its text): what the figure says,
/// as text.
pub fn svg_texts(path: &std::path::Path) -> Vec<String> {
    let svg = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let texts = svg_text_nodes(&svg);
    assert_svg_font_covers(&path.display().to_string(), &svg, &texts);
    texts
}

/// The `<text>` contents of an SVG document (panics unless it is XML with an `<svg>` root).
pub fn svg_text_nodes(svg: &str) -> Vec<String> {
    let doc = roxmltree::Document::parse(svg).unwrap_or_else(|e| panic!("not XML: {e}"));
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or("").trim().to_string())
        .collect()
}

/// Asserts that an SVG embeds its font (`@font-face` with a base64 TrueType `data:` URL) and
/// that the embedded font, parsed by ab_glyph, has a glyph for every character of `texts` but
/// spaces, with the advance of the full embedded font's glyph.
pub fn assert_svg_font_covers(name: &str, svg: &str, texts: &[String]) {
    use ab_glyph::{Font, FontRef};
    let start = svg
        .find("data:font/ttf;base64,")
        .unwrap_or_else(|| panic!("{name}: the SVG embeds no font"))
        + "data:font/ttf;base64,".len();
    let end = start + svg[start..].find('"').expect("end of the data URL");
    let bytes = base64_decode(&svg[start..end]);
    let sub = FontRef::try_from_slice(&bytes).unwrap_or_else(|e| panic!("{name}: font: {e}"));
    let full = FontRef::try_from_slice(magswarm::plot::font::DEJAVU_SANS).unwrap();
    for c in texts
        .iter()
        .flat_map(|t| t.chars())
        .filter(|c| !c.is_whitespace())
    {
        let g = sub.glyph_id(c);
        assert_ne!(g.0, 0, "{name}: {c:?} is not in the embedded font");
        assert_eq!(
            sub.h_advance_unscaled(g),
            full.h_advance_unscaled(full.glyph_id(c)),
            "{name}: {c:?}"
        );
    }
}

fn base64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    } as u32;
    let mut out = Vec::new();
    for chunk in s.as_bytes().chunks(4) {
        let data: Vec<u32> = chunk
            .iter()
            .filter(|&&c| c != b'=')
            .map(|&c| val(c))
            .collect();
        let n = data.iter().fold(0u32, |a, &v| a << 6 | v) << (6 * (4 - data.len()));
        out.extend_from_slice(&n.to_be_bytes()[1..data.len()]);
    }
    out
}

/// Asserts that an SVG figure says each of `needles` (substrings of its texts).
pub fn assert_svg_says(path: &std::path::Path, needles: &[&str]) {
    let texts = svg_texts(path);
    for n in needles {
        assert!(
            texts.iter().any(|t| t.contains(n)),
            "{} does not say {n:?}: {texts:?}",
            path.display()
        );
    }
}

/// Asserts that `text` (an error message, a report) contains each of `words`; the failure
/// prints the words missing and the whole text.
#[track_caller]
pub fn assert_says(text: &str, words: &[&str]) {
    let missing: Vec<&&str> = words.iter().filter(|w| !text.contains(**w)).collect();
    assert!(missing.is_empty(), "missing {missing:?} in:\n{text}");
}

/// Writes `text` to `dir/name` and returns its path.
pub fn write(dir: &std::path::Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// The `manifest.json` of the output folder `dir`, parsed.
pub fn read_manifest(dir: &std::path::Path) -> serde_json::Value {
    let path = dir.join("manifest.json");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Runs the magswarm binary with `args`, its output captured.
pub fn magswarm<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_magswarm"))
        .args(args)
        .output()
        .expect("run magswarm")
}

/// Runs the magswarm binary with `args` (and `env`), its output captured.
pub fn magswarm_with(args: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_magswarm"));
    c.args(args).envs(env.iter().copied());
    c.output().expect("run magswarm")
}

/// How a measured run of the binary ended: its output, its peak resident memory (the
/// kernel's ru_maxrss of that one process, from wait4) and its wall time.
pub struct Measured {
    /// Exit status and captured streams.
    pub output: std::process::Output,
    /// Peak resident memory, bytes.
    pub peak_rss: u64,
    /// Wall time, s.
    pub seconds: f64,
}

/// Runs the magswarm binary with `args` and measures its peak resident memory and wall time
/// (wait4 on that child alone: the test binary's other children do not count).
// The child is reaped by wait4 (which returns its own rusage), not by Child::wait.
#[allow(clippy::zombie_processes)]
pub fn magswarm_measured<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Measured {
    use std::io::Read;
    use std::os::unix::process::ExitStatusExt;
    use std::process::{Command, Stdio};
    let t0 = std::time::Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_magswarm"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start magswarm");
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut o = Vec::new();
        let _ = out.read_to_end(&mut o);
        o
    });
    let mut stderr = Vec::new();
    let _ = err.read_to_end(&mut stderr);
    let stdout = reader.join().unwrap();
    let mut status = 0;
    // SAFETY: zeroed rusage is a valid out-parameter; the pid is our own child, not yet reaped.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = unsafe { libc::wait4(child.id() as i32, &mut status, 0, &mut usage) };
    assert_eq!(pid, child.id() as i32, "wait4");
    Measured {
        output: std::process::Output {
            status: std::process::ExitStatus::from_raw(status),
            stdout,
            stderr,
        },
        peak_rss: usage.ru_maxrss as u64 * 1024,
        seconds: t0.elapsed().as_secs_f64(),
    }
}

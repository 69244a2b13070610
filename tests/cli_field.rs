//! `magswarm field` end to end: the EXR holds exactly the computed samples (read back with the
//! exr crate), the PNG is deterministic, and bad requests fail with clear errors and no files.

use crate::common;

use std::path::Path;
use std::process::Command;

use exr::prelude::*;
use magswarm::analysis::Plane;
use magswarm::grid::{bench_plane, PlaneGrid};
use magswarm::scene::Scene;

fn magswarm(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_magswarm"))
        .args(args)
        .output()
        .expect("run magswarm")
}

fn channel<'a>(layer: &'a Layer<AnyChannels<FlatSamples>>, name: &str) -> &'a [f32] {
    let c = layer
        .channel_data
        .list
        .iter()
        .find(|c| c.name == *name)
        .unwrap_or_else(|| panic!("no channel {name}"));
    match &c.sample_data {
        FlatSamples::F32(v) => v,
        _ => panic!("{name} is not f32"),
    }
}

#[test]
fn exr_holds_the_cpu_samples_and_png_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("map");
    let args = [
        "field",
        "--backend",
        "cpu",
        "--resolution",
        "40x30",
        "--quantities",
        "b,jacobian,grad,force",
        "--format",
        "png,svg",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = magswarm(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let png1 = std::fs::read(out.join("bmag.png")).unwrap();
    // The default scene's point (5.90 cm up) is in the view, and marked.
    common::assert_svg_says(
        &out.join("bmag.svg"),
        &[
            "x (cm)",
            "z (cm)",
            "|B| (mT)",
            "direction of B in the plane",
            "convergence point (max of |B| in the plane), 0.2",
        ],
    );
    let manifest = common::read_manifest(&out);
    assert_eq!(manifest["backend"], "cpu");
    assert_eq!(manifest["precision"], "f64");
    assert!(manifest["timings_s"]["total"].as_f64().unwrap() > 0.0);
    let image = read_all_flat_layers_from_file(out.join("field.exr")).unwrap();
    let layer = &image.layer_data[0];
    assert_eq!(layer.size, Vec2(40, 30));
    let attrs = &layer.attributes.other;
    let text = |k: &str| match attrs.get(&Text::from(k)) {
        Some(AttributeValue::Text(t)) => t.to_string(),
        other => panic!("attribute {k}: {other:?}"),
    };
    assert!(text("units").contains("Bmag: T") && text("units").contains("F.x: N"));
    assert!(text("u_range_m").starts_with("-3e-2"));
    // The grid of `magswarm field` without --plane, --u-range, --v-range.
    let grid = bench_plane(40, 30);
    let a = Scene::default_scene().actuator;
    let (bx, jxy, bmag) = (
        channel(layer, "B.x"),
        channel(layer, "J.xy"),
        channel(layer, "Bmag"),
    );
    for y in 0..30 {
        for x in 0..40 {
            let f = a.field(grid.point(x, 29 - y));
            let k = y * 40 + x;
            assert_eq!(bx[k], f.b.x as f32, "B.x at pixel ({x}, {y})");
            assert_eq!(jxy[k], f.jacobian_rows()[0][1] as f32);
            assert_eq!(bmag[k], f.magnitude() as f32);
        }
    }
    // Same inputs, same PNG bytes.
    let o = magswarm(&args);
    assert!(o.status.success());
    assert_eq!(std::fs::read(out.join("bmag.png")).unwrap(), png1);
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 4, "stray files: {names:?}");
}

fn fails_with(args: &[&str], fragment: &str, out: &Path) {
    let o = magswarm(args);
    assert!(!o.status.success(), "{args:?} should fail");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(fragment),
        "{args:?}: message lacks `{fragment}`: {err}"
    );
    let files: Vec<_> = std::fs::read_dir(out)
        .map(|d| d.map(|e| e.unwrap().path()).collect())
        .unwrap_or_default();
    assert!(files.is_empty(), "partial files left: {files:?}");
}

#[test]
fn bad_requests_fail_clearly_and_leave_no_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = out.to_str().unwrap();
    fails_with(
        &["field", "--resolution", "0x10", "--out", o],
        "--resolution",
        &out,
    );
    fails_with(
        &["field", "--resolution=-4x10", "--out", o],
        "--resolution",
        &out,
    );
    fails_with(
        &["field", "--u-range", "0.02,-0.02", "--out", o],
        "--u-range",
        &out,
    );
    fails_with(
        &["field", "--v-range", "0.05,0.05", "--out", o],
        "--v-range",
        &out,
    );
    fails_with(
        &[
            "field", "--origin", "0,0,0", "--u-axis", "1,0,0", "--v-axis", "2,0,0", "--out", o,
        ],
        "not parallel",
        &out,
    );
    fails_with(
        &["field", "--quantities", "b,flux", "--out", o],
        "flux",
        &out,
    );
    let blocked = dir.path().join("file");
    std::fs::write(&blocked, "x").unwrap();
    let o2 = magswarm(&[
        "field",
        "--backend",
        "cpu",
        "--resolution",
        "4x4",
        "--out",
        blocked.join("sub").to_str().unwrap(),
    ]);
    assert!(!o2.status.success());
    assert!(String::from_utf8_lossy(&o2.stderr).contains("cannot create the output folder"));
}

#[test]
fn no_adapter_with_backend_gpu_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = Command::new(env!("CARGO_BIN_EXE_magswarm"))
        .args([
            "field",
            "--backend",
            "gpu",
            "--resolution",
            "4x4",
            "--out",
            out.to_str().unwrap(),
        ])
        .env("WGPU_ADAPTER_NAME", "no-such-adapter-anywhere")
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("matches no adapter"));
    assert!(!out.exists() || std::fs::read_dir(&out).unwrap().count() == 0);
}

#[test]
fn demo_writes_the_paper_figures_deterministically() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let run = || {
        let o = magswarm(&[
            "demo",
            "--backend",
            "cpu",
            "--format",
            "png,svg",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run();
    let names = [
        "fig2a_system1.png",
        "fig2b_system2.png",
        "fig2c_actuator.png",
        "fig2d_convergence_zoom.png",
        "fig3_system_vectors.png",
        "fig4_force.png",
    ];
    for n in names {
        let texts = common::svg_texts(&out.join(n.replace(".png", ".svg"))).len();
        assert!(texts > 10, "{n}: {texts} text elements");
    }
    let first: Vec<Vec<u8>> = names
        .iter()
        .map(|n| std::fs::read(out.join(n)).unwrap())
        .collect();
    for (n, bytes) in names.iter().zip(&first) {
        let img = image::load_from_memory(bytes).unwrap_or_else(|e| panic!("{n}: {e}"));
        assert!(
            img.width() > 400 && img.height() > 300,
            "{n} is {}x{}",
            img.width(),
            img.height()
        );
    }
    let manifest = common::read_manifest(&out);
    let cp = manifest["convergence_point_m"].as_array().unwrap();
    assert!((cp[2].as_f64().unwrap() - 0.05902).abs() < 5e-5);
    run();
    for (n, bytes) in names.iter().zip(&first) {
        assert_eq!(
            &std::fs::read(out.join(n)).unwrap(),
            bytes,
            "{n} changed between identical runs"
        );
    }
}

#[test]
fn demo_scenes_on_disk_are_the_embedded_ones() {
    for (file, _) in [
        ("fig2a_system1.toml", 2),
        ("fig2b_system2.toml", 2),
        ("paper_actuator.toml", 4),
    ] {
        let path = format!("{}/scenes/{file}", env!("CARGO_MANIFEST_DIR"));
        let s = Scene::from_path(Path::new(&path)).unwrap();
        assert!(s.warnings.is_empty());
    }
    // Systems 1 and 2 together are the full actuator.
    let dir = env!("CARGO_MANIFEST_DIR");
    let a = Scene::from_path(Path::new(&format!("{dir}/scenes/fig2a_system1.toml")))
        .unwrap()
        .actuator;
    let b = Scene::from_path(Path::new(&format!("{dir}/scenes/fig2b_system2.toml")))
        .unwrap()
        .actuator;
    // The paper's actuator (demo's Fig. 2(c)), not the optimised default.
    let full = Scene::paper_scene().actuator;
    let mut both = a.magnets.clone();
    both.extend(b.magnets);
    assert_eq!(both, full.magnets);
}

#[test]
fn box_maps_have_one_exr_layer_per_z_slice() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("box");
    let o = magswarm(&[
        "field",
        "--backend",
        "cpu",
        "--box=-0.02,0.02,-0.01,0.01,0.03,0.07",
        "--resolution",
        "8x6x4",
        "--quantities",
        "b",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let image = read_all_flat_layers_from_file(out.join("field.exr")).unwrap();
    assert_eq!(image.layer_data.len(), 4);
    let a = Scene::default_scene().actuator;
    for (k, layer) in image.layer_data.iter().enumerate() {
        assert_eq!(layer.size, Vec2(8, 6));
        let z = 0.03 + (k as f64 + 0.5) * 0.01;
        let grid = PlaneGrid {
            plane: Plane {
                origin: glam::DVec3::new(0.0, 0.0, z),
                u: glam::DVec3::X,
                v: glam::DVec3::Y,
            },
            u_range: [-0.02, 0.02],
            v_range: [-0.01, 0.01],
            nu: 8,
            nv: 6,
        };
        let bz = channel(layer, "B.z");
        for y in 0..6 {
            for x in 0..8 {
                assert_eq!(
                    bz[y * 8 + x],
                    a.b(grid.point(x, 5 - y)).z as f32,
                    "slice {k} pixel ({x}, {y})"
                );
            }
        }
    }
    let bad = magswarm(&["field", "--box=0,1,0,1", "--out", out.to_str().unwrap()]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--box must be six numbers"));
}

/// Box maps evaluate several whole slices in one chunk where they fit (`fieldmap::BoxRows`). A
/// box whose slices are whole groups of 64 points and whole bands of 32 rows (64 x 32) gives
/// the same files in one chunk of 6 slices as in chunks of one slice (`--chunk-points 2048`),
/// and the manifest says which. A box whose slices are not (50 x 30: groups of points straddle
/// two slices, and the plan evaluates those as it does any scattered points) matches the f64
/// CPU map within the float32 tolerances near magnets, summed over the magnets (B 2e-4 and J
/// 1e-3 of each magnet's |B| and |J|), in chunks of 5 slices and of one. A slice read from
/// another's place in the chunk would be off by the field's change over a centimetre.
#[test]
fn gpu_box_maps_in_chunks_of_whole_slices() {
    use magswarm::grid::BoxGrid;
    if common::gpu("cli_field_gpu_box_slices").is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, res: &str, backend: &str, chunk: Option<&str>| {
        let out = dir.path().join(name);
        let mut args = vec![
            "field",
            "--backend",
            backend,
            "--box=-0.02,0.02,-0.015,0.015,0.03,0.07",
            "--resolution",
            res,
            "--quantities",
            "b,jacobian",
            "--out",
            out.to_str().unwrap(),
        ];
        if let Some(c) = chunk {
            args.extend(["--chunk-points", c]);
        }
        let o = magswarm(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let slices = common::read_manifest(&out)["chunk"]["slices"]
            .as_u64()
            .unwrap();
        let image = read_all_flat_layers_from_file(out.join("field.exr")).unwrap();
        (out, slices, image)
    };
    let (together, n, _) = run("together", "64x32x6", "gpu", None);
    assert_eq!(n, 6);
    let (apart, n, _) = run("apart", "64x32x6", "gpu", Some("2048"));
    assert_eq!(n, 1);
    for f in ["field.exr", "bmag.png"] {
        assert!(
            std::fs::read(together.join(f)).unwrap() == std::fs::read(apart.join(f)).unwrap(),
            "{f}: 6 slices per chunk and 1 differ"
        );
    }

    let (_, _, cpu) = run("cpu", "50x30x5", "cpu", None);
    let a = Scene::default_scene().actuator;
    let bx = BoxGrid::new([-0.02, 0.02], [-0.015, 0.015], [0.03, 0.07], [50, 30, 5]);
    let axes_b = ["x", "y", "z"];
    let axes_j = ["xx", "xy", "xz", "yx", "yy", "yz", "zx", "zy", "zz"];
    for (name, chunk, slices) in [("gpu5", None, 5), ("gpu1", Some("1500"), 1)] {
        let (_, n, g) = run(name, "50x30x5", "gpu", chunk);
        assert_eq!(n, slices);
        assert_eq!(g.layer_data.len(), 5);
        for (k, (lg, lc)) in g.layer_data.iter().zip(&cpu.layer_data).enumerate() {
            let diff = |prefix: &str, axes: &[&str], i: usize| {
                axes.iter()
                    .map(|ax| {
                        let n = format!("{prefix}.{ax}");
                        (channel(lg, &n)[i] as f64 - channel(lc, &n)[i] as f64).powi(2)
                    })
                    .sum::<f64>()
                    .sqrt()
            };
            for y in 0..30 {
                for x in 0..50 {
                    let p = bx.slice(k).point(x, 29 - y);
                    let (mut tol_b, mut tol_j) = (0.0, 0.0);
                    for m in &a.magnets {
                        let f = m.field(p);
                        tol_b += 2e-4 * f.b.length();
                        tol_j += 1e-3 * common::fro(f.jacobian);
                    }
                    let i = y * 50 + x;
                    let (db, dj) = (diff("B", &axes_b, i), diff("J", &axes_j, i));
                    assert!(
                        db <= tol_b && dj <= tol_j,
                        "slice {k} pixel ({x}, {y}), {name}: B off by {db:e} (allowed \
                         {tol_b:e}), J by {dj:e} (allowed {tol_j:e})"
                    );
                }
            }
        }
    }
}

/// Runs `magswarm field` with `args`, `--backend backend` and, where given, `--chunk-points
/// chunk`, into a folder of `dir` named for them, and reads back its EXR.
fn field_map(dir: &Path, backend: &str, chunk: Option<&str>, args: &[&str]) -> FlatImage {
    let out = dir.join(format!("{backend}{}", chunk.unwrap_or("")));
    let mut all = vec!["field", "--backend", backend];
    all.extend_from_slice(args);
    all.extend(["--out", out.to_str().unwrap()]);
    if let Some(c) = chunk {
        all.extend(["--chunk-points", c]);
    }
    let o = magswarm(&all);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The pipelines' compilation is a part of the evaluation, and only the GPU path has any.
    let manifest = common::read_manifest(&out);
    let t = &manifest["timings_s"];
    let compile = t["compile_pipelines"].as_f64().unwrap();
    assert!(compile <= t["evaluate_and_write_exr"].as_f64().unwrap());
    assert_eq!(
        compile > 0.0,
        backend == "gpu",
        "compile_pipelines {compile} s"
    );
    // And what that time compiled: the GPU path at least the near pipeline its checks compile.
    let compiled = manifest["pipelines_compiled"].as_u64().unwrap();
    assert_eq!(
        compiled >= 1,
        backend == "gpu",
        "pipelines_compiled {compiled}"
    );
    // The GPU's plan: single-run unless asked; the CPU path has none.
    let plan = match args.iter().position(|a| *a == "--plan") {
        Some(i) => args[i + 1],
        None => "single-run",
    };
    let want = if backend == "gpu" {
        serde_json::json!(plan)
    } else {
        serde_json::Value::Null
    };
    assert_eq!(manifest["plan"], want);
    read_all_flat_layers_from_file(out.join("field.exr")).unwrap()
}

/// The GPU path end to end (field kernel + derive kernel) against the f64 path: grad |B| and the
/// force within 2e-3 of their scale (|J|, Vm Ms |J|), the float32 Jacobian tolerance near magnets.
/// Also in chunks of 5 rows, the last of 4 (the evaluator reuses its buffers from chunk to
/// chunk: a value left over from a longer chunk would land on the wrong pixels).
#[test]
fn gpu_field_map_matches_cpu_map() {
    if common::gpu("cli_field_gpu").is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let read = |backend: &str, chunk: Option<&str>| {
        let args = [
            "--resolution",
            "32x24",
            "--quantities",
            "b,jacobian,grad,force",
        ];
        field_map(dir.path(), backend, chunk, &args)
    };
    let c = read("cpu", None);
    let lc = &c.layer_data[0];
    let jn: Vec<f64> = (0..32 * 24)
        .map(|k| {
            ["xx", "xy", "xz", "yx", "yy", "yz", "zx", "zy", "zz"]
                .iter()
                .map(|n| (channel(lc, &format!("J.{n}"))[k] as f64).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    let vm_ms = 4.0 / 3.0 * std::f64::consts::PI * 250e-6f64.powi(3) * 1.0e6;
    for chunk in [None, Some("160")] {
        let g = read("gpu", chunk);
        let lg = &g.layer_data[0];
        for (prefix, scale) in [("gradBmag", 1.0), ("F", vm_ms), ("J", 1.0)] {
            let axes: &[&str] = if prefix == "J" {
                &["xx", "xy", "xz", "yx", "yy", "yz", "zx", "zy", "zz"]
            } else {
                &["x", "y", "z"]
            };
            for (k, jk) in jn.iter().enumerate() {
                let d: f64 = axes
                    .iter()
                    .map(|a| {
                        let n = format!("{prefix}.{a}");
                        (channel(lg, &n)[k] as f64 - channel(lc, &n)[k] as f64).powi(2)
                    })
                    .sum::<f64>()
                    .sqrt();
                assert!(
                    d <= 2e-3 * scale * jk,
                    "{prefix} at sample {k} (chunks {chunk:?}): difference {d:e}, scale {:e}",
                    scale * jk
                );
            }
        }
    }
}

/// Tiles of rows end to end (docs/gpu.md, "Tiles of rows"): a map whose rows are whole groups
/// of 64 points stacked evenly (128 x 40 over 4 x 3 mm, 1.5-1.9 cm off the axis and 4.5 cm above
/// the default actuator: the plan interpolates every magnet over the tiles, and the field is
/// steep there, unlike near the convergence point, so a misplaced row shows; with the tile
/// expansion's rows one step off it fails) matches the f64 CPU map within the
/// accuracy tests' far tolerances summed over the magnets (B 1e-5 and J 1e-4 of each magnet's
/// own |B| and |J|), in one chunk and in chunks of 12 rows (tiles of 12 rows, and a last chunk
/// of 4 rows too short for one).
#[test]
fn gpu_tiled_field_map_matches_cpu_map() {
    use magswarm::gpu::field::plan_chunk;
    use magswarm::gpu::kernel::PlanList;
    if common::gpu("cli_field_gpu_tiles").is_none() {
        return;
    }
    let (nu, nv) = (128usize, 40usize);
    let grid = PlaneGrid {
        plane: Plane::xz(0.0),
        u_range: [0.015, 0.019],
        v_range: [0.045, 0.048],
        nu,
        nv,
    };
    // The points in the order the map evaluates them (row j = 0 first): the plan tiles them.
    let a = Scene::default_scene().actuator;
    let points: Vec<glam::DVec3> = (0..nv)
        .flat_map(|j| (0..nu).map(move |i| (i, j)))
        .map(|(i, j)| grid.point(i, j))
        .collect();
    let plan = plan_chunk(&a, &points);
    assert_eq!(
        plan.tiles.len(),
        2,
        "one band of 32 rows, two blocks of columns"
    );
    for per_magnet in &plan.lists {
        let tiled = per_magnet[PlanList::FarTile as usize].len()
            + per_magnet[PlanList::NearTile as usize].len();
        assert_eq!(tiled, 2, "every magnet interpolated over both tiles");
    }
    gpu_map_within_summed_far_tolerances(&grid, &[], "1536");
}

/// Long rows end to end (docs/gpu.md, "Long rows: 16 nodes"): a coarse map (the xy-plane 4 cm
/// above the default actuator, 256 x 40 over x in [-2, 2] cm and y in [0, 0.625] cm: rows of
/// 64 points over 1 cm, as in a slice of a 256^3 map of a 4 cm box), where the near magnets
/// need rows of 16 nodes and the far ones take the tiles (of 8 x 8 nodes and of 16 x 8), which
/// expand to rows of 16, matches the f64 CPU map within the summed far tolerances, whole and in
/// chunks of 12 rows, planned for throughput (`--plan throughput`).
#[test]
fn gpu_coarse_field_map_with_long_rows_matches_cpu_map() {
    use magswarm::gpu::field::plan_chunk;
    use magswarm::gpu::kernel::PlanList;
    if common::gpu("cli_field_gpu_long_rows").is_none() {
        return;
    }
    let grid = PlaneGrid {
        plane: Plane {
            origin: glam::DVec3::new(0.0, 0.0, 0.04),
            u: glam::DVec3::X,
            v: glam::DVec3::Y,
        },
        u_range: [-0.02, 0.02],
        v_range: [0.0, 0.00625],
        nu: 256,
        nv: 40,
    };
    let a = Scene::default_scene().actuator;
    let points: Vec<glam::DVec3> = (0..grid.nv)
        .flat_map(|j| (0..grid.nu).map(move |i| (i, j)))
        .map(|(i, j)| grid.point(i, j))
        .collect();
    let plan = plan_chunk(&a, &points);
    let long_rows = plan.row_nodes.iter().filter(|&&k| k == 16).count();
    let tiles_taken: usize = plan
        .lists
        .iter()
        .map(|l| l[PlanList::FarTile as usize].len() + l[PlanList::NearTile as usize].len())
        .sum();
    assert!(long_rows >= 40, "{:?}", plan.row_nodes);
    assert!(
        tiles_taken > 0 && plan.tile_nodes.contains(&16),
        "{:?}",
        plan.tile_nodes
    );
    // Tiles of 16 x 8 nodes too (their rows are long for the tile's near magnets).
    assert!(plan.tile_u.contains(&16), "{:?}", plan.tile_u);
    // The map as `bench field` plans it (a single run's plan takes rows of 8 here: the 10,240
    // points save fewer evaluations than the long rows' pipelines cost to compile).
    assert!(!magswarm::gpu::field::plan_chunk_paying(&a, &points).uses_long_rows());
    let args = ["--plane", "xy", "--offset", "0.04", "--plan", "throughput"];
    gpu_map_within_summed_far_tolerances(&grid, &args, "3072");
}

/// The GPU map of `grid` (of the default scene, the plane given by `plane_args`; `b,jacobian`)
/// against the f64 CPU map within the accuracy tests' far tolerances summed over the magnets
/// (B 1e-5 and J 1e-4 of each magnet's own |B| and |J|), whole and in chunks of
/// `chunk_points`.
fn gpu_map_within_summed_far_tolerances(grid: &PlaneGrid, plane_args: &[&str], chunk_points: &str) {
    let a = Scene::default_scene().actuator;
    let (nu, nv) = (grid.nu, grid.nv);
    let u_range = format!("--u-range={},{}", grid.u_range[0], grid.u_range[1]);
    let v_range = format!("--v-range={},{}", grid.v_range[0], grid.v_range[1]);
    let resolution = format!("{nu}x{nv}");
    let dir = tempfile::tempdir().unwrap();
    let read = |backend: &str, chunk: Option<&str>| {
        let mut args = vec![
            u_range.as_str(),
            v_range.as_str(),
            "--resolution",
            resolution.as_str(),
            "--quantities",
            "b,jacobian",
        ];
        args.extend_from_slice(plane_args);
        field_map(dir.path(), backend, chunk, &args)
    };
    let c = read("cpu", None);
    let lc = &c.layer_data[0];
    let axes_b = ["x", "y", "z"];
    let axes_j = ["xx", "xy", "xz", "yx", "yy", "yz", "zx", "zy", "zz"];
    let diff = |lg: &Layer<AnyChannels<FlatSamples>>, prefix: &str, axes: &[&str], k: usize| {
        axes.iter()
            .map(|ax| {
                let n = format!("{prefix}.{ax}");
                (channel(lg, &n)[k] as f64 - channel(lc, &n)[k] as f64).powi(2)
            })
            .sum::<f64>()
            .sqrt()
    };
    for chunk in [None, Some(chunk_points)] {
        let g = read("gpu", chunk);
        let lg = &g.layer_data[0];
        for y in 0..nv {
            for x in 0..nu {
                // EXR row y is grid row nv - 1 - y (v upwards, rows downwards).
                let p = grid.point(x, nv - 1 - y);
                let (mut tol_b, mut tol_j) = (0.0, 0.0);
                for m in &a.magnets {
                    let f = m.field(p);
                    tol_b += 1e-5 * f.b.length();
                    tol_j += 1e-4 * common::fro(f.jacobian);
                }
                let k = y * nu + x;
                let (db, dj) = (diff(lg, "B", &axes_b, k), diff(lg, "J", &axes_j, k));
                assert!(
                    db <= tol_b && dj <= tol_j,
                    "pixel ({x}, {y}), chunks {chunk:?}: B off by {db:e} (allowed {tol_b:e}), \
                     J by {dj:e} (allowed {tol_j:e})"
                );
            }
        }
    }
}

/// A B-only map (`--quantities b`, the default) runs the GPU's B-only kernel: its channels match
/// the f64 CPU map within the float32 B tolerance near magnets (2e-4), and the map does not
/// depend on the Jacobian being computed (the same B as in a `b,jacobian` map within 1e-5; the
/// kernels' B differ by at most 5e-7 measured, tests/gpu_field.rs). Both relative to the sum of
/// the magnets' |B| at the pixel, the scale of the float32 rounding, because the magnets' fields
/// cancel in the plane (to 1.3e-4 T here, against tens of mT each). `bench field --b-only` times
/// the same kernel and says so.
#[test]
fn gpu_b_only_map_matches_cpu_and_full_maps() {
    if common::gpu("cli_field_gpu_b_only").is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let read = |backend: &str, quantities: &str, chunk: &str| {
        let out = dir.path().join(format!("{backend}-{quantities}-{chunk}"));
        let o = magswarm(&[
            "field",
            "--backend",
            backend,
            "--resolution",
            "40x30",
            "--quantities",
            quantities,
            "--chunk-points",
            chunk,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        read_all_flat_layers_from_file(out.join("field.exr")).unwrap()
    };
    let (b_only, full, cpu) = (
        read("gpu", "b", "1200"),
        read("gpu", "b,jacobian", "1200"),
        read("cpu", "b", "1200"),
    );
    // In chunks of 4 rows and a last one of 2 (the B records are kept from chunk to chunk:
    // one left over would land on the wrong pixels).
    let chunked = read("gpu", "b", "160");
    let (lb, lf, lc, lk) = (
        &b_only.layer_data[0],
        &full.layer_data[0],
        &cpu.layer_data[0],
        &chunked.layer_data[0],
    );
    // The grid of `magswarm field` without --plane, --u-range, --v-range.
    let grid = bench_plane(40, 30);
    let magnets = Scene::default_scene().actuator.magnets;
    for k in 0..40 * 30 {
        // EXR rows run from the top (largest v) down.
        let p = grid.point(k % 40, 29 - k / 40);
        let scale: f64 = magnets.iter().map(|m| m.field(p).b.length()).sum();
        let diff = |a: &Layer<AnyChannels<FlatSamples>>, l: &Layer<AnyChannels<FlatSamples>>| {
            ["B.x", "B.y", "B.z"]
                .iter()
                .map(|n| (channel(a, n)[k] as f64 - channel(l, n)[k] as f64).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let (to_cpu, to_full) = (diff(lb, lc), diff(lb, lf));
        let chunked_to_cpu = diff(lk, lc);
        assert!(
            chunked_to_cpu <= 2e-4 * scale,
            "sample {k}: the B-only map in chunks of 4 rows is {chunked_to_cpu:e} from the CPU map"
        );
        assert!(
            to_cpu <= 2e-4 * scale && to_full <= 1e-5 * scale,
            "sample {k}: B-only map {to_cpu:e} from the CPU map, {to_full:e} from the full GPU \
             map, sum of the magnets' |B| {scale:e}"
        );
        let dm = (channel(lb, "Bmag")[k] as f64 - channel(lc, "Bmag")[k] as f64).abs();
        assert!(
            dm <= 2e-4 * scale,
            "sample {k}: Bmag differs by {dm:e}, scale {scale:e}"
        );
    }
    let o = magswarm(&[
        "bench",
        "field",
        "--backend",
        "gpu",
        "--b-only",
        "--resolution",
        "64x64",
        "--min-time",
        "0",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["quantities"], "b");
    assert!(v["points_per_second"].as_f64().unwrap() > 0.0);
}

/// `bench field --box`: the points of `field --box` with the same flags (the grid and count in
/// the JSON; that they are the map's points in its order is
/// `engine::bench::tests::a_box_is_timed_in_chunks_of_its_own_points`), on the CPU and, where
/// there is one, the GPU. A plane's resolution with `--box`, a box side of 0 or -3 samples, and
/// `--breakdown` with `--box` are refused naming the flags.
#[test]
fn bench_field_box_times_the_box_map_s_points() {
    let mut backends = vec!["cpu"];
    if common::gpu("cli_bench_field_box").is_some() {
        backends.push("gpu");
    }
    let bench = |extra: &[&str]| {
        let mut args = vec!["bench", "field", "--box=-0.02,0.02,-0.015,0.015,0.03,0.07"];
        args.extend_from_slice(extra);
        magswarm(&args)
    };
    for backend in backends {
        let o = bench(&[
            "--backend",
            backend,
            "--resolution",
            "40x30x5",
            "--min-time",
            "0",
            "--json",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["grid"], "box", "{v}");
        assert_eq!(v["points"], 6000, "{v}");
        assert_eq!(v["resolution"], serde_json::json!([40, 30, 5]), "{v}");
        assert_eq!(
            v["box_m"],
            serde_json::json!([-0.02, 0.02, -0.015, 0.015, 0.03, 0.07])
        );
        assert!(v["runs"].as_u64().unwrap() >= 1 && v["median_seconds"].as_f64().unwrap() > 0.0);
    }
    let o = bench(&[
        "--backend",
        "cpu",
        "--resolution",
        "40x30",
        "--min-time",
        "0",
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("NXxNYxNZ") && err.contains("40x30"), "{err}");
    for (res, says) in [("40x30x0", "NZ must be 1 to 65536"), ("40x-3x5", "NY `-3`")] {
        let o = bench(&["--backend", "cpu", "--resolution", res, "--min-time", "0"]);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says) && err.contains(res), "{err}");
    }
    let o = bench(&["--resolution", "40x30x5", "--min-time", "0", "--breakdown"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--breakdown") && err.contains("--box"),
        "{err}"
    );
}

/// `bench field --breakdown`: one more run timed stage by stage and kernel by kernel. The
/// kernels' seconds add up to the device's, the stages to the total, and the work items
/// account for the plan: every group of 64 points once per magnet in the field and node
/// kernels, and at most once in the one interpolation of the summed nodes (used on the paper
/// actuator's plane, whose rows far from a magnet are interpolated). The CPU backend, which has
/// no stages, is refused naming the flag.
#[test]
fn bench_field_breakdown_accounts_for_the_plan() {
    if common::gpu("cli_bench_field_breakdown").is_none() {
        return;
    }
    let scene = format!("{}/scenes/paper_actuator.toml", env!("CARGO_MANIFEST_DIR"));
    let o = magswarm(&[
        "bench",
        "field",
        "--backend",
        "gpu",
        "--scene",
        &scene,
        "--resolution",
        "256x64",
        "--min-time",
        "0",
        "--breakdown",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let b = &v["breakdown"];
    let secs = |k: &str| b[k].as_f64().unwrap();
    let kernels = b["kernels"].as_array().unwrap();
    let device: f64 = kernels.iter().map(|k| k["seconds"].as_f64().unwrap()).sum();
    assert!(
        (device - secs("device_seconds")).abs() <= 1e-9 * device.max(1.0),
        "{b}"
    );
    let stages: f64 = ["upload", "plan", "encode", "device", "readback"]
        .iter()
        .map(|s| secs(&format!("{s}_seconds")))
        .sum();
    assert!((stages - secs("total_seconds")).abs() <= 1e-9, "{b}");
    let groups = 256 * 64 / 64;
    let items = |interp: bool| -> u64 {
        kernels
            .iter()
            .filter(|k| {
                let name = k["kernel"].as_str().unwrap();
                name.starts_with("row interpolation") == interp
            })
            .map(|k| k["items"].as_u64().unwrap())
            .sum()
    };
    assert_eq!(items(false), 4 * groups, "{b}");
    let interpolated = items(true);
    assert!(interpolated > 0 && interpolated <= groups, "{b}");
    // Every kernel's pipeline was compiled by the bench's own pipeline object (its warm-up),
    // and the compile took time on its thread.
    for k in kernels {
        let c = k["compile_seconds"].as_f64();
        assert!(c.is_some_and(|c| c > 0.0), "{k}");
    }
    let o = magswarm(&[
        "bench",
        "field",
        "--backend",
        "cpu",
        "--resolution",
        "64x64",
        "--min-time",
        "0",
        "--breakdown",
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--breakdown") && err.contains("--backend gpu"),
        "{err}"
    );
}

/// `--exr-compression`: every choice (zip at its default level 0, magswarm's coder of repeated
/// channel lines, and at deflate's 1 and 9) writes a map whose channels read back equal to
/// those of the uncompressed one (all are lossless), the manifest names it (and the level of
/// zip and zips) and says where the time went, zip is smaller than none (level 0 by at least
/// what the three Jacobian channels of 13 that repeat others are worth, less a twentieth; that
/// level 0 matches such channels is checked by `output::exr_map`'s
/// `level_0_stores_repeated_channels_as_matches`), and level 9 no larger than level 1.
#[test]
fn every_exr_compression_reads_back_the_same_map() {
    let dir = tempfile::tempdir().unwrap();
    let run = |c: &str, level: Option<&str>| {
        let out = dir.path().join(format!("{c}{}", level.unwrap_or("")));
        let mut args = vec![
            "field",
            "--backend",
            "cpu",
            "--resolution",
            "64x48",
            "--quantities",
            "b,jacobian",
            "--exr-compression",
            c,
            "--out",
            out.to_str().unwrap(),
        ];
        if let Some(level) = level {
            args.extend(["--exr-zip-level", level]);
        }
        let o = magswarm(&args);
        assert!(
            o.status.success(),
            "{c}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let manifest = common::read_manifest(&out);
        assert_eq!(manifest["exr_compression"], c);
        let expect_level = match (c, level) {
            ("zip" | "zips", Some(l)) => serde_json::json!(l.parse::<u8>().unwrap()),
            ("zip" | "zips", None) => serde_json::json!(0),
            _ => serde_json::Value::Null,
        };
        assert_eq!(manifest["exr_zip_level"], expect_level, "{c}");
        for k in [
            "open_device",
            "compile_pipelines",
            "evaluate",
            "pack_channels",
            "waiting_for_compression_and_disk",
        ] {
            assert!(
                manifest["timings_s"][k].as_f64().unwrap() >= 0.0,
                "{c}: {k}"
            );
        }
        out.join("field.exr")
    };
    let plain = run("none", None);
    let reference = read_all_flat_layers_from_file(&plain).unwrap();
    let size = |p: &Path| std::fs::metadata(p).unwrap().len();
    let mut zip_sizes = Vec::new();
    for (c, level) in [
        ("rle", None),
        ("zips", None),
        ("zip", None),
        ("zip", Some("1")),
        ("zip", Some("9")),
        ("zips", Some("4")),
        ("piz", None),
    ] {
        let p = run(c, level);
        let image = read_all_flat_layers_from_file(&p).unwrap();
        for name in ["B.x", "B.z", "Bmag", "J.xx", "J.yz"] {
            let (a, b) = (
                channel(&image.layer_data[0], name),
                channel(&reference.layer_data[0], name),
            );
            assert!(
                a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()),
                "{c}: {name}"
            );
        }
        if c == "zip" {
            assert!(
                size(&p) < size(&plain),
                "zip {} vs none {}",
                size(&p),
                size(&plain)
            );
            zip_sizes.push(size(&p));
        }
    }
    assert!(
        zip_sizes[2] <= zip_sizes[1],
        "zip level 9 vs 1: {zip_sizes:?}"
    );
    let saved = 1.0 - zip_sizes[0] as f64 / size(&plain) as f64;
    assert!(
        saved >= 3.0 / 13.0 - 0.05,
        "zip level 0 saved {saved:.3} of none's {} bytes",
        size(&plain)
    );
}

/// A deflate level is refused where it cannot apply or is out of range, naming the flag,
/// and nothing is written.
#[test]
fn a_zip_level_without_zip_or_out_of_range_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    for (i, extra) in [
        &["--exr-compression", "piz", "--exr-zip-level", "9"][..],
        &["--exr-compression", "none", "--exr-zip-level", "1"][..],
        &["--exr-zip-level=-1"][..],
        &["--exr-zip-level", "10"][..],
    ]
    .iter()
    .enumerate()
    {
        let out = dir.path().join(format!("f{i}"));
        let mut args = vec![
            "field",
            "--backend",
            "cpu",
            "--resolution",
            "16x16",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(extra.iter());
        let o = magswarm(&args);
        assert!(!o.status.success(), "{extra:?} accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("--exr-zip-level"), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?} wrote {}", out.display());
    }
}

#[test]
fn a_bad_figure_format_names_the_flag_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f");
    let o = magswarm(&[
        "field",
        "--format",
        "png,jpg",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--format") && err.contains("\"jpg\""), "{err}");
    assert!(!out.exists());
}

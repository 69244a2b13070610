//! GPU maps against the f64 CPU map: derived quantities, tiles of rows, long rows, B alone.

use super::*;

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
    let grid = PlaneGrid::xz([0.015, 0.019], [0.045, 0.048], nu, nv);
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
                let (db, dj) = (
                    channel_distance(lg, lc, "B", &AXES_B, k),
                    channel_distance(lg, lc, "J", &AXES_J, k),
                );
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
/// kernels' B differ by at most 5e-7 measured, tests/gpu_field/). Both relative to the sum of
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
        cli("field")
            .flag("--backend", backend)
            .words("--resolution 40x30")
            .flag("--quantities", quantities)
            .flag("--chunk-points", chunk)
            .out(&out)
            .ok();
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
    let o = cli("bench field --backend gpu --b-only --resolution 64x64 --min-time 0 --json").ok();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["quantities"], "b");
    assert!(v["points_per_second"].as_f64().unwrap() > 0.0);
}

//! The GPU field on grid rows and tiles with interpolation, and the kernels a plan compiles.

use super::*;

/// The points of an `nu` x `nv` grid of side `width` (m) centred at `origin`, along `u` and
/// `v`, row by row: each row of 128 points is two groups of 64 evenly spaced points.
fn square_grid(
    origin: DVec3,
    u: DVec3,
    v: DVec3,
    width: f64,
    nu: usize,
    nv: usize,
) -> impl Iterator<Item = DVec3> {
    (0..nv).flat_map(move |j| {
        (0..nu).map(move |i| {
            origin
                + u * (width * (i as f64 / (nu - 1) as f64 - 0.5))
                + v * (width * (j as f64 / (nv - 1) as f64 - 0.5))
        })
    })
}

/// `n_mag` random magnets of edge about `size` within 3 sizes of the origin.
fn random_actuator(rng: &mut Rng, size: f64, n_mag: usize) -> Actuator {
    Actuator {
        magnets: (0..n_mag).map(|_| rng.magnet(size, 3.0 * size)).collect(),
    }
}

/// A square grid of `nu` x `nv` points, `width` wide, on a random plane through a random point
/// at `dist` from the origin, row by row; `None` where the plane cuts a magnet of `a` (rows
/// are then no longer whole).
fn random_grid(
    rng: &mut Rng,
    a: &Actuator,
    dist: f64,
    width: f64,
    nu: usize,
    nv: usize,
) -> Option<Vec<DVec3>> {
    let origin = rng.unit_vector() * dist;
    let u = rng.unit_vector();
    let v = u.any_orthonormal_vector();
    let pts: Vec<DVec3> = square_grid(origin, u, v, width, nu, nv)
        .filter(|p| !a.contains(*p))
        .collect();
    (pts.len() == nu * nv).then_some(pts)
}

/// Asserts that the GPU's field `got` (and the B-only kernel's `b_only`) at `pts` stays within
/// the sum over the magnets of each one's tolerance at its distance times its own |B| (|J|):
/// the bound of a sum of per-magnet errors, which holds however the magnets' fields cancel.
/// Returns the worst error as a fraction of its allowance.
fn assert_within_summed_tolerances(
    a: &Actuator,
    pts: &[DVec3],
    got: &[magswarm::physics::FieldSample],
    b_only: &[DVec3],
    what: &str,
) -> f64 {
    let mut worst: f64 = 0.0;
    for ((p, g), bo) in pts.iter().zip(got).zip(b_only) {
        let exact = a.field(*p);
        let (mut tol_b, mut tol_j) = (0.0, 0.0);
        for m in &a.magnets {
            let f = m.field(*p);
            let far = (*p - m.position).length() >= NEAR_SWITCH_SIZES * m.size();
            let (tb, tj) = if far { (1e-5, 1e-4) } else { (2e-4, 1e-3) };
            tol_b += tb * f.b.length();
            tol_j += tj * fro(f.jacobian);
        }
        let eb = (g.b - exact.b).length();
        let ebo = (*bo - exact.b).length();
        let ej = fro(g.jacobian - exact.jacobian);
        assert!(
            eb <= tol_b && ebo <= tol_b && ej <= tol_j,
            "{what} point {p:?} of {} magnets: B error {eb:e} (B-only kernel {ebo:e}), \
             allowed {tol_b:e}; J error {ej:e}, allowed {tol_j:e}",
            a.magnets.len()
        );
        worst = worst.max(eb / tol_b).max(ebo / tol_b).max(ej / tol_j);
    }
    worst
}

/// Rows interpolated for several magnets at once: each magnet adds its field at a row's
/// Chebyshev nodes into the row's node slots and one interpolation of the sums serves them all
/// (src/gpu/field.rs). On random actuators of 2 to 5 magnets (random overlapping sizes,
/// distances and poses) and random grid planes, with rows that several magnets interpolate,
/// the GPU's B and Jacobian (and the B-only kernel's B) must stay within the sum over magnets
/// of each magnet's own tolerance at its distance times its own |B| (|J|): the bound of a sum
/// of per-magnet errors, which holds however the magnets' fields cancel. Run in several chunks
/// and twice on the same buffers, which must give the same bits (the node sums are cleared).
#[test]
fn gpu_grid_rows_interpolated_for_several_magnets() {
    use magswarm::gpu::field::{plan_groups, to_sample, FieldRun, GpuFieldValue};

    let Some((ctx, pipeline, mut rng)) = crate::common::gpu_field("gpu_grid_rows_several_magnets")
    else {
        return;
    };
    let (mut shared_rows, mut rows) = (0usize, 0usize);
    let mut worst: f64 = 0.0;
    for _ in 0..16 {
        let size = rng.uniform(0.003, 0.02);
        let n_mag = 2 + (rng.unit() * 4.0) as usize;
        let a = random_actuator(&mut rng, size, n_mag);
        let dist = size * 3.0 * (20.0f64).powf(rng.unit());
        let width = size * rng.uniform(0.2, 3.0);
        // 8 rows: fewer than a tile needs, so the rows' own interpolation is what runs.
        let Some(pts) = random_grid(&mut rng, &a, dist, width, 128, 8) else {
            continue;
        };
        // Rows that two or more magnets interpolate (lists 3 and 4: far and near nodes).
        let lists = plan_groups(&a, &pts).lists;
        let mut per_row = vec![0usize; pts.len() / 64];
        for per_magnet in &lists {
            for it in per_magnet[3].iter().chain(&per_magnet[4]) {
                per_row[it[0] as usize] += 1;
            }
        }
        rows += per_row.len();
        shared_rows += per_row.iter().filter(|&&c| c >= 2).count();
        // Chunks of 512 points, run twice on the same buffers: the node sums start from zero
        // in every chunk and run.
        let run = FieldRun::new(&ctx, &pipeline, &a, 512).unwrap();
        let (mut first, mut again): (Vec<GpuFieldValue>, Vec<GpuFieldValue>) = (vec![], vec![]);
        run.run_all(&ctx, &pipeline, &a, &pts, &mut first).unwrap();
        run.run_all(&ctx, &pipeline, &a, &pts, &mut again).unwrap();
        assert!(
            bytemuck::cast_slice::<_, u32>(&first) == bytemuck::cast_slice::<_, u32>(&again),
            "a second run on the same buffers differs"
        );
        let got: Vec<_> = first.iter().map(to_sample).collect();
        let b_only = eval_b_gpu(&ctx, &pipeline, &a, &pts).unwrap();
        worst = worst.max(assert_within_summed_tolerances(
            &a, &pts, &got, &b_only, "grid",
        ));
    }
    println!(
        "grid rows of several magnets: {shared_rows} of {rows} rows interpolated for two or more \
         magnets; worst error {worst:.2} of the allowed"
    );
    assert!(
        shared_rows > rows / 4,
        "rows shared by interpolated magnets hardly tested"
    );
}

/// Field-map grids: rows of 64 evenly spaced points are the groups whose field the plan may
/// interpolate from Chebyshev nodes. On random magnets and random plane poses at 1.2 to 60
/// sizes, the GPU must meet the same tolerances, the plan must use interpolation, and (in
/// f64, independent of the GPU) the interpolant must match the direct evaluation within the
/// bound the plan relies on (INTERP_TARGET, 1e-6 of |B| and of |J|).
#[test]
fn gpu_field_on_grid_rows_with_interpolation() {
    let (groups, interpolated, _) = check_grid_rows("gpu_field_on_grid_rows", 0.2, 3.0, 1.2);
    assert!(interpolated > groups / 4, "interpolation hardly used");
}

/// Long rows (docs/gpu.md, "Long rows: 16 nodes"): rows of 64 points 3 to 8 magnet sizes long
/// at 3 to 60 sizes (coarse grids), too long for 8 Chebyshev nodes near the magnet, are
/// interpolated from 16. The same checks as for rows of 8 nodes (the f64 interpolant within
/// INTERP_TARGET of the direct field at the nodes' mode; the GPU within the accuracy tests'
/// tolerances), and the plan must choose 16 nodes for a good share of the rows. With the
/// shader's 16-node interpolation weights wrong (CHEB16_X or the slot stride) it fails.
#[test]
fn gpu_field_on_long_grid_rows_with_16_nodes() {
    let (groups, _, long) = check_grid_rows("gpu_field_on_long_grid_rows", 6.0, 16.0, 3.0);
    assert!(
        long > groups / 10,
        "16-node rows hardly used: {long} of {groups}"
    );
}

/// Random grids of 128 x 16 points, `width` (in magnet sizes, uniform in the range) wide, at
/// `min_dist` to 50 times that many sizes from one random magnet: the f64 interpolant of every
/// interpolated row (from its plan's node count) against the direct field at the nodes' mode,
/// within INTERP_TARGET; the GPU's B, Jacobian and B-only B against the f64 field within the
/// accuracy tests' tolerances. Returns the groups, the interpolated groups, and those
/// interpolated from 16 nodes.
fn check_grid_rows(label: &str, w0: f64, w1: f64, min_dist: f64) -> (usize, usize, usize) {
    use magswarm::gpu::field::plan_groups;
    use magswarm::physics::far_field::{field_by_mode, FieldMode};
    use magswarm::physics::interp::interp_field;

    let mut rng = Rng::fresh(label);
    let ctx = gpu(label);
    let pipeline = ctx.as_ref().map(|c| FieldPipeline::new(c).unwrap());
    let (mut interp_groups, mut long_groups, mut groups) = (0usize, 0usize, 0usize);
    let mut worst_twin: f64 = 0.0;
    let mut worst = [(0.0f64, 0.0f64); 2];
    for _ in 0..24 {
        let size = rng.uniform(0.003, 0.02);
        let m = rng.magnet(size, 0.05);
        let a = Actuator { magnets: vec![m] };
        let dist = size * min_dist * (50.0f64).powf(rng.unit());
        let origin = m.position + rng.unit_vector() * dist;
        let u = rng.unit_vector();
        let v = (rng.unit_vector() - u * u.dot(rng.unit_vector())).normalize_or_zero();
        let v = if v.length() < 0.5 {
            u.any_orthonormal_vector()
        } else {
            v
        };
        let (nu, nv) = (128usize, 16usize);
        let pts: Vec<DVec3> = square_grid(origin, u, v, size * rng.uniform(w0, w1), nu, nv)
            .filter(|p| !m.contains(*p))
            .collect();
        if pts.len() != nu * nv {
            continue; // the plane cuts the magnet: rows are no longer whole
        }
        let plan = plan_groups(&a, &pts);
        groups += pts.len() / 64;
        for kind in [3usize, 4] {
            for it in &plan.lists[0][kind] {
                interp_groups += 1;
                let g = it[0] as usize;
                let nodes = plan.row_nodes[g] as usize;
                long_groups += usize::from(nodes == 16);
                let (p0, p1) = (pts[64 * g], pts[64 * g + 63]);
                let node_mode = if kind == 3 {
                    FieldMode::Far([it[1], it[2], it[3]])
                } else {
                    FieldMode::Near
                };
                for i in [0usize, 17, 40, 63] {
                    let f = interp_field(&m, p0, p1, node_mode, nodes, i).expect("8 or 16 nodes");
                    let direct = field_by_mode(&m, pts[64 * g + i], node_mode);
                    let eb = (f.b - direct.b).length() / direct.b.length();
                    let ej = fro(f.jacobian - direct.jacobian) / fro(direct.jacobian);
                    worst_twin = worst_twin.max(eb).max(ej);
                }
            }
        }
        if let (Some(ctx), Some(pipeline)) = (&ctx, &pipeline) {
            let got = eval_points_gpu(ctx, pipeline, &a, &pts).unwrap();
            let b_only = eval_b_gpu(ctx, pipeline, &a, &pts).unwrap();
            for ((p, g), bo) in pts.iter().zip(&got).zip(&b_only) {
                let exact = a.field(*p);
                let d = (*p - m.position).length() / m.size();
                let far = d >= NEAR_SWITCH_SIZES;
                let (tb, tj) = if far { (1e-5, 1e-4) } else { (2e-4, 1e-3) };
                let eo = (*bo - exact.b).length() / exact.b.length();
                let e_kernels = (*bo - g.b).length() / exact.b.length();
                assert!(
                    eo <= tb && e_kernels <= 1e-5,
                    "B-only kernel at grid point {p:?}, {d:.3} sizes of {m:?}: error {eo:e} \
                     (tol {tb:e}), {e_kernels:e} of |B| from the full kernel's B"
                );
                let eb = (g.b - exact.b).length() / exact.b.length();
                let ej = fro(g.jacobian - exact.jacobian) / fro(exact.jacobian);
                assert!(
                    eb <= tb && ej <= tj,
                    "grid point {p:?} at {d:.3} sizes of {m:?}: B {eb:e} (tol {tb:e}), J {ej:e} (tol {tj:e})"
                );
                let w = &mut worst[far as usize];
                *w = (w.0.max(eb), w.1.max(ej));
            }
        }
    }
    println!(
        "{label}: {interp_groups} of {groups} groups interpolated ({long_groups} from 16 nodes); \
         f64 interpolant vs direct: max {worst_twin:.1e}; GPU vs f64 inside 2 sizes B {:.1e} J \
         {:.1e}, beyond B {:.1e} J {:.1e}",
        worst[0].0, worst[0].1, worst[1].0, worst[1].1
    );
    assert!(
        worst_twin <= magswarm::physics::interp::INTERP_TARGET,
        "interpolation error {worst_twin:e} over the bound"
    );
    (groups, interp_groups, long_groups)
}

/// Tiles of rows (docs/gpu.md, "Tiles of rows"): where grid rows are stacked at an even step,
/// magnets far enough are interpolated over tiles of up to 32 rows from 8 x 8 Chebyshev nodes
/// (tile nodes per magnet, summed; one expansion to the rows' nodes; one row interpolation).
/// On random actuators of 1 to 4 magnets and random grid planes of 48 rows (a tile of 32 rows
/// and one of 16), at 2 to 60 sizes, (1) in f64, independent of the GPU, the tensor-product
/// interpolant of every tile a magnet takes must match the direct evaluation within the bound
/// the plan relies on (INTERP_TARGET, 1e-6 of |B| and of |J|); (2) the GPU's B and Jacobian
/// (and the B-only kernel's B) must stay within the sum over magnets of each one's tolerance
/// at its distance times its own |B| (|J|), as for rows, in chunks of whole tiles and of
/// tiles cut by the chunk, twice on the same buffers with the same bits. A last, fixed coarse
/// grid has tiles whose rows need 16 nodes: tiles of 8 x 8 nodes whose interpolant is taken at
/// a row's 16 nodes (with the tile expansion's 16-node weights mirrored it fails) and tiles of
/// 16 x 8 (with their nodes along the rows mirrored it fails).
#[test]
fn gpu_field_on_grid_tiles_with_interpolation() {
    use magswarm::gpu::field::plan_chunk;
    use magswarm::physics::interp::INTERP_TARGET;

    let mut rng = Rng::fresh("gpu_field_on_grid_tiles");
    let ctx = gpu("gpu_field_on_grid_tiles");
    let pipeline = ctx.as_ref().map(|c| FieldPipeline::new(c).unwrap());
    let (mut tiled, mut candidates, mut long_tiles, mut wide_tiles) = (0, 0, 0, 0);
    let (mut worst_twin, mut worst): (f64, f64) = (0.0, 0.0);
    let nu = 128;
    for trial in 0..13 {
        let Some((a, pts)) = tile_trial(&mut rng, trial, nu) else {
            continue;
        };
        let plan = plan_chunk(&a, &pts);
        assert_eq!(
            plan.tiles.len(),
            4,
            "two tiles of 32 and 16 rows per column of groups"
        );
        let (t, c, l, w, e) = tile_twin_errors(&a, &pts, &plan);
        (tiled, candidates, long_tiles, wide_tiles) =
            (tiled + t, candidates + c, long_tiles + l, wide_tiles + w);
        worst_twin = worst_twin.max(e);
        let (Some(ctx), Some(pipeline)) = (&ctx, &pipeline) else {
            continue;
        };
        // Whole tiles in one chunk, or chunks of 40 rows that cut the second band short.
        let chunk = if trial % 2 == 0 { pts.len() } else { 40 * nu };
        worst = worst.max(gpu_tiles_within_tolerances(ctx, pipeline, &a, &pts, chunk));
    }
    println!(
        "grid tiles: {tiled} of {candidates} (tile, magnet) pairs interpolated over the tile \
         ({long_tiles} to rows of 16 nodes, {wide_tiles} of them from 16 x 8 nodes); f64 \
         interpolant vs direct: max {worst_twin:.1e}; GPU worst error {worst:.2} of the allowed"
    );
    assert!(tiled > candidates / 3, "tiles hardly used");
    assert!(
        long_tiles > wide_tiles,
        "no tile of 8 x 8 expanded to rows of 16 nodes"
    );
    assert!(wide_tiles > 0, "no tile of 16 x 8 nodes");
    assert!(
        worst_twin <= INTERP_TARGET,
        "tile interpolation error {worst_twin:e} over the bound"
    );
}

/// Trial `trial`'s actuator and grid of `nu` x 48 points: random magnets and a random grid for
/// the first twelve (None where it does not fit), then a coarse grid of the default actuator.
fn tile_trial(rng: &mut Rng, trial: usize, nu: usize) -> Option<(Actuator, Vec<DVec3>)> {
    Some(if trial < 12 {
        let size = rng.uniform(0.003, 0.02);
        let n_mag = 1 + (rng.unit() * 4.0) as usize;
        let a = random_actuator(rng, size, n_mag);
        let dist = size * 5.0 * (12.0f64).powf(rng.unit());
        let width = size * rng.uniform(0.3, 4.0);
        let pts = random_grid(rng, &a, dist, width, nu, 48)?;
        (a, pts)
    } else {
        // A coarse grid (docs/gpu.md, "Long rows: 16 nodes"): rows of 7.5 mm 2.4 cm
        // above the default actuator, where the near magnets need rows of 16 nodes: of
        // its four tiles two have 8 x 8 nodes and expand to rows of 16, two have 16 x 8.
        let a = Scene::default_scene().actuator;
        let pts: Vec<DVec3> = (0..48)
            .flat_map(|j| {
                (0..nu).map(move |i| {
                    let (x, y) = (-0.0075 + 0.015 * i as f64 / 127.0, 0.015 * j as f64 / 127.0);
                    DVec3::new(x, y, 0.024)
                })
            })
            .collect();
        (a, pts)
    })
}

/// The f64 interpolant over each tile a magnet interpolates over against the direct field, at
/// four points of its rows: the (tile, magnet) pairs interpolated and considered, those of rows
/// of 16 nodes and of 16 x 8 nodes, and the worst relative error.
fn tile_twin_errors(
    a: &Actuator,
    pts: &[DVec3],
    plan: &magswarm::gpu::field::ChunkPlan,
) -> (usize, usize, usize, usize, f64) {
    use magswarm::gpu::kernel::PlanList;
    use magswarm::physics::far_field::{field_by_mode, FieldMode};
    use magswarm::physics::interp::interp_tile_field;
    let (mut tiled, mut candidates, mut long_tiles, mut wide_tiles) = (0, 0, 0, 0);
    let mut worst_twin: f64 = 0.0;
    for (m, per_magnet) in a.magnets.iter().zip(&plan.lists) {
        candidates += plan.tiles.len();
        for (kind, node_mode_of) in [
            (PlanList::FarTile, None),
            (PlanList::NearTile, Some(FieldMode::Near)),
        ] {
            for it in &per_magnet[kind as usize] {
                tiled += 1;
                let [first, stride, rows, _] = plan.tiles[it[0] as usize].map(|x| x as usize);
                let corners = [
                    pts[64 * first],
                    pts[64 * first + 63],
                    pts[64 * (first + (rows - 1) * stride)],
                ];
                let node_mode = node_mode_of.unwrap_or(FieldMode::Far([it[1], it[2], it[3]]));
                let row_nodes = plan.tile_nodes[it[0] as usize] as usize;
                let u_nodes = plan.tile_u[it[0] as usize] as usize;
                long_tiles += usize::from(row_nodes == 16);
                wide_tiles += usize::from(u_nodes == 16);
                for (r, i) in [(0, 0), (rows / 3, 17), (rows - 1, 40), (rows / 2, 63)] {
                    let f =
                        interp_tile_field(m, corners, rows, node_mode, u_nodes, row_nodes, r, i)
                            .expect("8 or 16 nodes");
                    let direct = field_by_mode(m, pts[64 * (first + r * stride) + i], node_mode);
                    let eb = (f.b - direct.b).length() / direct.b.length();
                    let ej = fro(f.jacobian - direct.jacobian) / fro(direct.jacobian);
                    worst_twin = worst_twin.max(eb).max(ej);
                }
            }
        }
    }
    (tiled, candidates, long_tiles, wide_tiles, worst_twin)
}

/// The GPU's tiled field of `pts` (in chunks of `chunk` points) within the summed float32
/// tolerances, the same bits on a second run on the same buffers; returns the worst error as a
/// fraction of the allowed.
fn gpu_tiles_within_tolerances(
    ctx: &magswarm::gpu::device::GpuContext,
    pipeline: &FieldPipeline,
    a: &Actuator,
    pts: &[DVec3],
    chunk: usize,
) -> f64 {
    use magswarm::gpu::field::{to_sample, FieldRun, GpuBValue, GpuFieldValue};
    let run = FieldRun::new(ctx, pipeline, a, chunk).unwrap();
    let (mut first, mut again): (Vec<GpuFieldValue>, Vec<GpuFieldValue>) = (vec![], vec![]);
    run.run_all(ctx, pipeline, a, pts, &mut first).unwrap();
    run.run_all(ctx, pipeline, a, pts, &mut again).unwrap();
    assert!(
        bytemuck::cast_slice::<_, u32>(&first) == bytemuck::cast_slice::<_, u32>(&again),
        "a second run on the same buffers differs"
    );
    let mut b_only: Vec<GpuBValue> = Vec::new();
    run.run_all(ctx, pipeline, a, pts, &mut b_only).unwrap();
    let got: Vec<_> = first.iter().map(to_sample).collect();
    let b_only: Vec<DVec3> = b_only.iter().map(magswarm::gpu::field::b_of).collect();
    assert_within_summed_tolerances(a, pts, &got, &b_only, "tiled grid")
}

/// A field pipeline compiles exactly the kernels of its plans ([`ChunkPlan::kernels`], which
/// the single-run plan counts to decide on long rows; docs/gpu.md, "Long rows only where they
/// pay"), for either goal, and both plans are within the summed tolerances of the f64 field:
/// on the 256 x 256 bench plane, where the throughput plan takes long rows and the single-run
/// plan rows of 8 alone.
#[test]
fn gpu_field_compiles_the_kernels_of_its_plan() {
    use magswarm::gpu::field::{
        b_of, to_sample, FieldRun, GpuBValue, GpuFieldValue, Output, PlanGoal,
    };
    use magswarm::gpu::kernel::Kernel;
    let Some(ctx) = gpu("gpu_field_compiles_the_kernels_of_its_plan") else {
        return;
    };
    let a = Scene::default_scene().actuator;
    let pts = magswarm::grid::bench_plane(256, 256).points();
    let mut long_rows = Vec::new();
    for goal in [PlanGoal::Throughput, PlanGoal::SingleRun] {
        let pipeline = FieldPipeline::new(&ctx).unwrap().with_goal(goal);
        let plan = pipeline.plan(&a, &pts);
        long_rows.push(plan.uses_long_rows());
        let run = FieldRun::new(&ctx, &pipeline, &a, pts.len()).unwrap();
        let mut out: Vec<GpuFieldValue> = Vec::new();
        run.run_all(&ctx, &pipeline, &a, &pts, &mut out).unwrap();
        let mut want = plan.kernels();
        want.insert(Kernel::Near); // compiled by FieldPipeline::new to check the shader
        assert_eq!(
            pipeline.compiled_kernels(Output::BAndJacobian),
            want,
            "{goal:?}"
        );
        let mut b_only: Vec<GpuBValue> = Vec::new();
        run.run_all(&ctx, &pipeline, &a, &pts, &mut b_only).unwrap();
        assert_eq!(
            pipeline.compiled_kernels(Output::B),
            plan.kernels(),
            "{goal:?}"
        );
        // Each compiled pipeline's own compile time is kept (`bench field --breakdown`), and
        // none for a pipeline not compiled; the count covers both outputs.
        assert_eq!(
            pipeline.pipelines_compiled(),
            want.len() + plan.kernels().len(),
            "{goal:?}"
        );
        for k in &want {
            let t = pipeline.pipeline_compile_seconds(*k, Output::BAndJacobian);
            assert!(t.is_some_and(|t| t > 0.0), "{k:?}: {t:?}");
        }
        let unused = Kernel::Far([8, 8, 8]);
        assert!(!want.contains(&unused));
        assert_eq!(
            pipeline.pipeline_compile_seconds(unused, Output::BAndJacobian),
            None
        );
        let got: Vec<_> = out.iter().map(to_sample).collect();
        let b_only: Vec<DVec3> = b_only.iter().map(b_of).collect();
        let worst = assert_within_summed_tolerances(&a, &pts, &got, &b_only, "bench plane");
        println!(
            "{goal:?}: long rows {}, worst error {worst:.2} of the allowed",
            plan.uses_long_rows()
        );
    }
    assert_eq!(long_rows, [true, false]);
}

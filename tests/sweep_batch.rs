//! Batched basins (docs/sweeps.md, "Batched basins"): many designs in one GPU run. The batched
//! field kernel (`batch_field_main` in shaders/swarm.wgsl) against its f64 twin
//! (`magswarm::swarm::batch::batched_field`) on fresh random designs and robots; batched basins
//! equal to the same designs run alone (to the bit) and to the f64 CPU path within the stated
//! tolerance. GPU parts are skipped loudly without an adapter (required in CI).

use crate::common;

use glam::DVec3;

use magswarm::engine::{run_basins, Backend, BasinJob, BasinRun, SwarmEngines};
use magswarm::gpu::swarm::SwarmRun;
use magswarm::physics::{Actuator, FieldSample};
use magswarm::scene::Scene;
use magswarm::swarm::basin::BasinCells;
use magswarm::swarm::batch::{batched_field, BatchLayout};
use magswarm::swarm::run::SwarmSetup;

/// A random design of 1 to 5 magnets (edges 0.5-1.5 cm) 1.5-5 cm off the workspace plane and
/// up to 2 cm beside its origin: robots in the workspace are between about 0.2 and 5 magnet
/// sizes from them, so both the closed form (inside 2 sizes) and the dipole sums run.
fn random_design(rng: &mut common::Rng, scene: &Scene) -> Actuator {
    let plane = &scene.swarm.as_ref().unwrap().workspace.plane;
    let n = 1 + (rng.next_u64() % 5) as usize;
    let magnets = (0..n)
        .map(|_| {
            let mut m = rng.magnet(0.01, 0.0);
            let side = if rng.unit() < 0.5 { -1.0 } else { 1.0 };
            m.position = plane.origin
                + plane.normal() * side * rng.uniform(0.015, 0.05)
                + plane.u * rng.uniform(-0.02, 0.02)
                + plane.v * rng.uniform(-0.02, 0.02);
            m
        })
        .collect();
    Actuator { magnets }
}

#[test]
fn batched_field_on_the_gpu_matches_its_f64_twin() {
    let test = "batched_field_on_the_gpu_matches_its_f64_twin";
    let Some((ctx, pipe, mut rng)) = common::gpu_swarm(test) else {
        return;
    };
    let scene = Scene::default_scene();
    let mut spec = scene.swarm.clone().unwrap();
    spec.populations.truncate(1);
    // The batched kernel's direct field (batched tiles: tests/swarm_fused_tiles.rs).
    spec.simulation.field = magswarm::swarm::model::FieldEvaluation::Direct;
    let ws = spec.workspace.clone();
    let [hu, hv] = ws.boundary.half_extent();
    let designs: Vec<Actuator> = (0..5).map(|_| random_design(&mut rng, &scene)).collect();
    let setups: Vec<SwarmSetup> = designs
        .iter()
        .map(|a| {
            let robots = 1 + (rng.next_u64() % 150) as usize;
            let starts = (0..robots)
                .map(|_| {
                    let q = DVec3::new(rng.uniform(-hu, hu), rng.uniform(-hv, hv), 0.0);
                    ws.from_plane(q)
                })
                .collect();
            let pop = spec.populations[0].with_starts(starts);
            SwarmSetup::prepare(a, &spec, Some(std::slice::from_ref(&pop))).0
        })
        .collect();
    let pairs: Vec<(&Actuator, &SwarmSetup)> = designs.iter().zip(&setups).collect();
    let layout = BatchLayout::new(&pairs).unwrap();
    let run = SwarmRun::new_batch(&ctx, &pipe, &layout).unwrap();
    let got = run.current_field(&ctx, &pipe).unwrap();
    let want = batched_field(&layout, &layout.setup.initial);
    // Tolerance: the GPU field issue's float32 bounds per magnet, B 2e-4 and J 1e-3 of the
    // magnets' summed magnitudes (the looser, near-field bounds: points here mix near and
    // far magnets); the twin's own rule error is checked against the exact field below.
    let (mut wb, mut wj) = (0.0f64, 0.0f64);
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        let d = layout.design_of(i);
        let p = ws.from_plane(layout.setup.initial[i].q);
        let mags = &layout.actuator.magnets[d.first_magnet..d.first_magnet + d.magnets];
        let sb: f64 = mags.iter().map(|m| m.field(p).b.length()).sum();
        let sj: f64 = mags.iter().map(|m| common::fro(m.field(p).jacobian)).sum();
        wb = wb.max((g.b - w.b).length() / sb);
        wj = wj.max(common::fro(g.jacobian - w.jacobian) / sj);
        // The twin is each robot's own design's field (the Gauss-Legendre orders are chosen
        // for 1e-5 per magnet), not the field of every magnet in the run.
        let exact: FieldSample = mags
            .iter()
            .map(|m| m.field(p))
            .fold(FieldSample::ZERO, |a, b| a + b);
        let twin_err = (w.b - exact.b).length() / sb;
        assert!(twin_err < 5e-5, "robot {i}: twin vs exact {twin_err:e}");
    }
    eprintln!(
        "{test}: {} robots of {} designs: gpu vs f64 twin B {wb:.2e}, J {wj:.2e}",
        got.len(),
        designs.len()
    );
    assert!(wb < 2e-4 && wj < 1e-3, "B {wb:e}, J {wj:e}");
    // Each design's robots feel only their own magnets: the first robot of design 1 sees a
    // field unlike the whole run's.
    let i1 = layout.per_design;
    let p = ws.from_plane(layout.setup.initial[i1].q);
    let all = layout.actuator.field(p);
    assert!((all.b - got[i1].b).length() > 1e-3 * got[i1].b.length());
}

/// Four designs around the paper's actuator (system 1's spacing; the last has no convergence
/// point in the workspace, measured by the sweep tests' FOUR designs), a 6 x 4 basin for 6 s.
fn basin_designs() -> (Vec<Scene>, Vec<BasinCells>) {
    let base = Scene::paper_scene();
    let mut scenes = Vec::new();
    let mut cells = Vec::new();
    for (s1_x, s2_z) in [
        (0.0179, -0.003),
        (0.0179, -0.0025),
        (0.0183, -0.003),
        (0.0183, -0.0025),
    ] {
        let mut s = base.clone();
        s.actuator.magnets[0].position.x = s1_x;
        s.actuator.magnets[1].position.x = -s1_x;
        s.actuator.magnets[2].position.z = s2_z;
        s.actuator.magnets[3].position.z = s2_z;
        let spec = s.swarm.as_mut().unwrap();
        spec.simulation.duration = 6.0;
        spec.simulation.tolerance = 1e-4;
        let r = spec.populations[0].radius;
        cells.push(BasinCells::new(&spec.workspace, &s.actuator, r, 6, 4));
        scenes.push(s);
    }
    (scenes, cells)
}

fn jobs<'a>(scenes: &'a [Scene], cells: &'a [BasinCells]) -> Vec<BasinJob<'a>> {
    scenes
        .iter()
        .zip(cells)
        .map(|(s, c)| {
            let spec = s.swarm.as_ref().unwrap();
            BasinJob {
                actuator: &s.actuator,
                spec,
                proto: &spec.populations[0],
                cells: c,
            }
        })
        .collect()
}

fn bits(r: &BasinRun) -> Vec<u32> {
    r.outcome
        .data
        .iter()
        .flatten()
        .map(|v| v.to_bits())
        .collect()
}

#[test]
fn batched_basins_equal_lone_runs_and_the_f64_path() {
    let test = "batched_basins_equal_lone_runs_and_the_f64_path";
    if common::gpu(test).is_none() {
        return;
    }
    let (scenes, cells) = basin_designs();
    let all = jobs(&scenes, &cells);
    let (gpu, _) = SwarmEngines::new(Backend::Gpu).unwrap();
    assert!(gpu.batches());
    let t = std::time::Instant::now();
    let batched = run_basins(&gpu, &all, &mut |_, _| {}).unwrap();
    eprintln!("{test}: batched gpu run {:.1} s", t.elapsed().as_secs_f64());
    assert!(batched[0].field_evaluation.contains("4 designs batched"));
    // Alone (a batch of one) and in another batch: the same bits (a design with and one
    // without a convergence point alone; each GPU run costs seconds on lavapipe).
    for k in [1, 3] {
        let job = &all[k];
        let alone = run_basins(&gpu, std::slice::from_ref(job), &mut |_, _| {}).unwrap();
        assert_eq!(bits(&alone[0]), bits(&batched[k]), "design {k} alone");
    }
    let pair = run_basins(&gpu, &all[2..], &mut |_, _| {}).unwrap();
    assert_eq!(bits(&pair[0]), bits(&batched[2]));
    // The f64 CPU path: float32 trajectories part from f64 ones by ~1e-6 relative, so a cell
    // whose robot ends within that of the convergence radius may flip: at most one cell per
    // design; times of cells converged on both within 1 % + 2 steps (the convergence radius
    // is crossed a step earlier or later).
    let (cpu, _) = SwarmEngines::new(Backend::Cpu).unwrap();
    let t = std::time::Instant::now();
    let reference = run_basins(&cpu, &all, &mut |_, _| {}).unwrap();
    eprintln!("{test}: f64 cpu runs {:.1} s", t.elapsed().as_secs_f64());
    let dt = scenes[0].swarm.as_ref().unwrap().simulation.dt;
    for (k, (g, c)) in batched.iter().zip(&reference).enumerate() {
        eprintln!(
            "{test}: design {k}: {} of {} cells converged on the gpu (batched), {} on the cpu",
            g.outcome.converged, g.outcome.valid, c.outcome.converged
        );
        assert_eq!(g.cp.is_some(), c.cp.is_some());
        assert!(
            g.outcome.converged.abs_diff(c.outcome.converged) <= 1,
            "design {k}"
        );
        for (tg, tc) in g.outcome.t_converge.iter().zip(&c.outcome.t_converge) {
            if tg.is_finite() && tc.is_finite() {
                assert!(
                    (tg - tc).abs() <= 0.01 * tc + 2.0 * dt,
                    "design {k}: {tg} vs {tc}"
                );
            }
        }
    }
    assert!(reference[3].cp.is_none() && batched[3].outcome.converged == 0);
    assert!(batched[..3].iter().all(|r| r.cp.is_some()));
    assert!(batched[..2].iter().all(|r| r.outcome.converged > 0));
}

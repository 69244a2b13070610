//! The paper's starting actuator (scenes/paper_actuator.toml, the default scene until
//! 2026-12-17) against docs/conventions.md (numbers from magpylib 6.3): a local maximum of |B|
//! in the plane y = 0 at x = 0, z = 0.05902 m with |B| = 0.3238 mT, and positive curvature
//! across the plane (a saddle in 3D, section 3). And the default scene, the optimised actuator
//! (scenes/optimized_actuator.toml), against what the design issue asks of it: its point within
//! 1 mm of the paper's z = 5.93 cm, a maximum within the plane, and a basin that covers at least
//! 95 % of the 3 x 2 cm workspace within 10 s for the 250 um robot.

use glam::DVec3;
use magswarm::analysis::{find_convergence_points, Plane};
use magswarm::scene::Scene;

#[test]
fn convergence_point_of_the_paper_actuator() {
    let scene = Scene::paper_scene();
    let found = find_convergence_points(
        &scene.actuator,
        &Plane::xz(0.0),
        [-0.03, 0.03],
        [0.02, 0.10],
        61,
    );
    let cp = found
        .iter()
        .find(|c| (c.position - DVec3::new(0.0, 0.0, 0.059)).length() < 0.005)
        .unwrap_or_else(|| panic!("no maximum near z = 5.9 cm: {found:?}"));
    let p = cp.position;
    assert!(p.x.abs() < 5e-5, "x = {}", p.x);
    assert!(p.y == 0.0);
    assert!((p.z - 0.05902).abs() < 5e-5, "z = {}", p.z);
    assert!(
        (cp.b_magnitude - 0.3238e-3).abs() < 1e-3 * 0.3238e-3,
        "|B| = {}",
        cp.b_magnitude
    );
    assert!(
        cp.curvature_across > 0.0,
        "across-plane curvature {}",
        cp.curvature_across
    );
    // The curvatures magpylib gives (section 7), to the 3 digits printed there.
    let [lo, hi] = cp.hessian_eigenvalues;
    assert!(
        (lo - -0.409).abs() < 0.001 && (hi - -0.0745).abs() < 0.0001,
        "{lo} {hi}"
    );
    assert!((cp.curvature_across - 0.483).abs() < 0.001);
    assert!(cp.gradient_residual < 1e-9);
    println!(
        "paper actuator's convergence point: {p:?}, |B| = {:e} T, eigenvalues {lo} {hi}, across {}",
        cp.b_magnitude, cp.curvature_across
    );
}

/// In 3D the point is not a maximum: |B| rises off the plane (Earnshaw), checked directly.
#[test]
fn paper_convergence_point_is_a_saddle_in_3d() {
    let a = Scene::paper_scene().actuator;
    let c = DVec3::new(0.0, 0.0, 0.05902);
    let b0 = a.b(c).length();
    for d in [DVec3::X, DVec3::Z] {
        assert!(a.b(c + d * 1e-3).length() < b0 && a.b(c - d * 1e-3).length() < b0);
    }
    assert!(a.b(c + DVec3::Y * 1e-3).length() > b0 && a.b(c - DVec3::Y * 1e-3).length() > b0);
}

/// The default scene's actuator: four cuboids of the paper's size class (20 x 20 x 10 mm,
/// |J| = 1.3 T), its convergence point within 1 mm of the paper's 5.93 cm, a maximum within
/// the plane and a saddle in 3D.
#[test]
fn the_default_actuator_meets_the_design_issues_targets() {
    let scene = Scene::default_scene();
    let a = &scene.actuator;
    assert_eq!(a.magnets.len(), 4);
    for m in &a.magnets {
        let mut d = m.dimension.to_array();
        d.sort_by(f64::total_cmp);
        assert_eq!(d, [0.01, 0.02, 0.02]);
        assert!(
            (m.polarization.length() - 1.3).abs() < 1e-5,
            "{}",
            m.polarization.length()
        );
    }
    let spec = scene.swarm.as_ref().unwrap();
    let cp = magswarm::swarm::run::workspace_convergence_point(a, &spec.workspace)
        .expect("a convergence point in the workspace");
    let p = cp.position;
    assert!((p.z - 0.0593).abs() < 1e-3, "z = {}", p.z);
    assert!(p.x.abs() < 1e-6 && p.y == 0.0, "{p:?}");
    let [lo, hi] = cp.hessian_eigenvalues;
    assert!(lo < 0.0 && hi < 0.0, "in-plane eigenvalues {lo} {hi}");
    assert!(cp.curvature_across > 0.0);
    let b0 = a.b(p).length();
    for d in [DVec3::X, DVec3::Z] {
        assert!(a.b(p + d * 1e-3).length() < b0 && a.b(p - d * 1e-3).length() < b0);
    }
    println!(
        "default convergence point: {p:?}, |B| = {:e} T, eigenvalues {lo} {hi}, across {}",
        cp.b_magnitude, cp.curvature_across
    );
}

/// The default's basin covers at least 95 % of the workspace within 10 s (the design issue's
/// target; the paper's claim of whole-workspace convergence), on a 10 x 7 grid of 250 um
/// robots on the f64 CPU path (the 64 x 64 grid of docs/commands.md takes minutes).
#[test]
fn the_default_basin_covers_the_workspace_within_10_s() {
    use magswarm::engine::{run_basin, Backend, SwarmEngines};
    let scene = Scene::default_scene();
    let mut spec = scene.swarm.clone().unwrap();
    spec.simulation.duration = 10.0;
    let proto = &spec.populations[0];
    assert_eq!(proto.radius, 250e-6);
    let cells = magswarm::swarm::basin::BasinCells::new(
        &spec.workspace,
        &scene.actuator,
        proto.radius,
        10,
        7,
    );
    let (cpu, _) = SwarmEngines::new(Backend::Cpu).unwrap();
    let run = run_basin(&cpu, &scene.actuator, &spec, proto, &cells, &mut |_, _| {}).unwrap();
    let f = run.outcome.converged as f64 / run.outcome.valid as f64;
    println!(
        "default basin, 10 x 7 cells, 10 s: {} of {} ({:.1} %)",
        run.outcome.converged,
        run.outcome.valid,
        100.0 * f
    );
    assert!(f >= 0.95, "{f}");
}

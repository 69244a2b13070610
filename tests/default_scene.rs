//! The default actuator against docs/conventions.md (numbers from magpylib 6.3): a local
//! maximum of |B| in the plane y = 0 at x = 0, z = 0.05902 m with |B| = 0.3238 mT, and
//! positive curvature across the plane (a saddle in 3D, section 3).

use glam::DVec3;
use magswarm::analysis::{find_convergence_points, Plane};
use magswarm::scene::Scene;

#[test]
fn convergence_point_of_the_default_actuator() {
    let scene = Scene::default_scene();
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
        "default convergence point: {p:?}, |B| = {:e} T, eigenvalues {lo} {hi}, across {}",
        cp.b_magnitude, cp.curvature_across
    );
}

/// In 3D the point is not a maximum: |B| rises off the plane (Earnshaw), checked directly.
#[test]
fn default_convergence_point_is_a_saddle_in_3d() {
    let a = Scene::default_scene().actuator;
    let c = DVec3::new(0.0, 0.0, 0.05902);
    let b0 = a.b(c).length();
    for d in [DVec3::X, DVec3::Z] {
        assert!(a.b(c + d * 1e-3).length() < b0 && a.b(c - d * 1e-3).length() < b0);
    }
    assert!(a.b(c + DVec3::Y * 1e-3).length() > b0 && a.b(c - DVec3::Y * 1e-3).length() > b0);
}

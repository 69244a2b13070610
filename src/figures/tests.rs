//! Tests of the figures' geometry and overlays.

use super::*;
use crate::analysis::Plane;
use crate::fieldmap::display_index;
use crate::grid::PlaneGrid;
use crate::physics::magnet::CuboidMagnet;
use crate::physics::{force, Actuator, MagnetizationModel};
use crate::rng::SplitMix64;
use glam::{DQuat, DVec3};

/// The interpolated force of a steering figure is the f64 force within 1e-5 of the
/// largest |F| at every sample (the check inside asks that at 256 samples); a field with a
/// kink in the view, and a view with a magnet, are evaluated exactly at every sample.
#[test]
fn smooth_fields_are_interpolated_within_their_check_and_others_evaluated() {
    let scene = crate::scene::Scene::default_scene();
    let actuator = &scene.actuator;
    let cp = convergence_point(actuator).expect("the default actuator's point");
    let c = cp.position;
    let grid = PlaneGrid::xz(
        [c.x - 0.006, c.x + 0.006],
        [c.z - 0.004, c.z + 0.008],
        120,
        130,
    );
    let model = MagnetizationModel::SaturatedAligned { ms: 4.8e5 };
    let f = |p: DVec3| {
        let f = force(&model, 1e-11, &actuator.field(p));
        f - DVec3::Y * f.y
    };
    let none = vec![false; grid.len()];
    let smooth = smooth_field_on_grid(&grid, f, &none);
    let exact: Vec<DVec3> = grid.points().into_iter().map(f).collect();
    let top = exact.iter().map(|v| v.length()).fold(0.0, f64::max);
    let worst = smooth
        .iter()
        .zip(&exact)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, f64::max);
    println!(
        "interpolated force: worst error {:.2e} of the largest |F|",
        worst / top
    );
    assert!(worst <= 1e-5 * top, "{worst:e} of {top:e}");
    assert!(
        smooth != exact,
        "the field was not interpolated (the test would mean nothing)"
    );
    // A kink (|x| through the middle of the view): the check sees it, all evaluated.
    let kink = |p: DVec3| DVec3::new((p.x - c.x).abs(), 1.0, 0.0);
    let got = smooth_field_on_grid(&grid, kink, &none);
    let want: Vec<DVec3> = grid.points().into_iter().map(kink).collect();
    assert_eq!(got, want);
    // A magnet in the view: evaluated everywhere, NaN inside.
    let mut inside = none.clone();
    inside[grid.len() / 2] = true;
    let got = smooth_field_on_grid(&grid, f, &inside);
    assert!(got[grid.len() / 2].is_nan());
    assert_eq!(got[..grid.len() / 2], exact[..grid.len() / 2]);
}

/// The bounding-sphere shortcut of [`inside_magnets`] changes nothing: on random magnets
/// (random sizes, centres and orientations) and random planes, many through the magnets,
/// it marks exactly the display samples that `Actuator::contains` marks.
#[test]
fn magnet_mask_is_the_full_containment_test() {
    let mut rng = SplitMix64::fresh("magnet mask");
    let mut r = move |lo: f64, hi: f64| lo + (hi - lo) * rng.unit();
    let mut marked = 0usize;
    for _ in 0..40 {
        let magnets = (0..1 + (r(0.0, 6.0) as usize))
            .map(|_| CuboidMagnet {
                dimension: DVec3::new(r(0.002, 0.03), r(0.002, 0.03), r(0.002, 0.03)),
                polarization: DVec3::new(0.0, 0.0, 1.2),
                position: DVec3::new(r(-0.03, 0.03), r(-0.01, 0.01), r(-0.03, 0.03)),
                orientation: DQuat::from_euler(
                    glam::EulerRot::XYZ,
                    r(-3.2, 3.2),
                    r(-3.2, 3.2),
                    r(-3.2, 3.2),
                ),
            })
            .collect();
        let actuator = Actuator { magnets };
        let plane = Plane::new(
            DVec3::new(r(-0.01, 0.01), r(-0.01, 0.01), r(-0.01, 0.01)),
            DVec3::new(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0)),
            DVec3::new(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0)),
        )
        .expect("random axes are not parallel");
        let (nu, nv) = (r(20.0, 90.0) as usize, r(20.0, 90.0) as usize);
        let grid = PlaneGrid {
            plane,
            u_range: [r(-0.06, -0.01), r(0.01, 0.06)],
            v_range: [r(-0.06, -0.01), r(0.01, 0.06)],
            nu,
            nv,
        };
        let display = (r(10.0, nu as f64) as usize, r(10.0, nv as f64) as usize);
        let fast = inside_magnets(&actuator, &grid, display);
        let full: Vec<bool> = (0..display.1)
            .flat_map(|j| (0..display.0).map(move |i| (i, j)))
            .map(|(i, j)| {
                actuator.contains(grid.point(
                    display_index(i, display.0, grid.nu),
                    display_index(j, display.1, grid.nv),
                ))
            })
            .collect();
        assert_eq!(fast, full);
        marked += full.iter().filter(|&&m| m).count();
    }
    // A plane on a magnet's face: every sample of the face is on the surface, `contains`.
    let cube = Actuator {
        magnets: vec![CuboidMagnet {
            dimension: DVec3::splat(0.01),
            polarization: DVec3::new(0.0, 0.0, 1.2),
            position: DVec3::ZERO,
            orientation: DQuat::IDENTITY,
        }],
    };
    let face = PlaneGrid {
        plane: Plane::new(DVec3::new(0.0, 0.0, 0.005), DVec3::X, DVec3::Y).unwrap(),
        u_range: [-0.005, 0.005],
        v_range: [-0.005, 0.005],
        nu: 16,
        nv: 16,
    };
    assert!(inside_magnets(&cube, &face, (16, 16)).iter().all(|&m| m));
    // The test means something only if the planes cut magnets.
    assert!(marked > 100, "only {marked} samples inside magnets");
}

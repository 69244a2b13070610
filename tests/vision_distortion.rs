//! The distortion models (docs/vision.md "Distortion models"): OpenCV's rational model against
//! closed forms, the inverse on a wide lens, the fold check, and a wide-angle camera calibrated
//! back with each model from noise-free views that reach the image's corners.

use glam::{DAffine3, DQuat, DVec2, DVec3};
use magswarm::vision::calibrate::calibrate_sensor;
use magswarm::vision::camera::{Distortion, DistortionTerms, Intrinsics, Sensor};
use magswarm::vision::report::map_error_px;
use magswarm::vision::rig::{PlanarGrid, SensorId};

/// A numerator equal to the denominator is no radial distortion at all; a common factor
/// (1 + a r^2) in both is the Brown model it multiplies: (1 + k1 r^2)(1 + a r^2) =
/// 1 + (k1 + a) r^2 + k1 a r^4. Both are identities of the rational model, not of its code.
#[test]
fn the_rational_model_reduces_as_its_algebra_says() {
    let same = Distortion {
        k1: 0.3,
        k2: -0.1,
        k3: 0.02,
        k4: 0.3,
        k5: -0.1,
        k6: 0.02,
        ..Distortion::default()
    };
    let (k1, a) = (-0.2, 0.7);
    let factored = Distortion {
        k1: k1 + a,
        k2: k1 * a,
        k4: a,
        ..Distortion::default()
    };
    let brown = Distortion {
        k1,
        ..Distortion::default()
    };
    for (x, y) in [(0.1, -0.2), (0.5, 0.4), (-0.9, 0.6), (0.0, 1.1)] {
        let p = DVec2::new(x, y);
        assert!((same.apply(p) - p).length() < 1e-15, "{:?}", same.apply(p));
        let d = (factored.apply(p) - brown.apply(p)).length();
        // Rounding of the two quotients: a few ulps of values below 2.
        assert!(d < 1e-15, "({x}, {y}): {d}");
    }
}

/// A wide lens's inverse: the fixed-point iteration alone does not converge there (the radial
/// factor's slope is far from 1), Newton's method does.
#[test]
fn a_wide_lens_is_undistorted_to_machine_precision() {
    let d = Distortion {
        k1: -0.32,
        k2: 0.11,
        p1: 4e-4,
        p2: -3e-4,
        k3: -0.015,
        ..Distortion::default()
    };
    let r = Distortion {
        k1: 1.8,
        k2: 0.6,
        k3: 0.01,
        k4: 2.1,
        k5: 1.0,
        k6: 0.08,
        ..Distortion::default()
    };
    for model in [d, r] {
        for i in 0..=20 {
            for j in 0..=16 {
                let p = DVec2::new(-1.0 + 0.1 * i as f64, -0.8 + 0.1 * j as f64);
                let back = model.remove(model.apply(p));
                assert!((back - p).length() < 1e-12, "{p}: {back}");
            }
        }
    }
}

fn wide_camera(dist: Distortion, model: DistortionTerms) -> Sensor {
    Sensor {
        k: Intrinsics {
            fx: 640.0,
            fy: 641.0,
            cx: 644.0,
            cy: 509.0,
        },
        dist,
        model,
        width: 1280,
        height: 1024,
    }
}

/// Barrel distortion r (1 + k1 r^2) is largest at r = 1/sqrt(-3 k1): the fold the check
/// reports, to its scan's step of 1e-3.
#[test]
fn a_fold_inside_the_image_is_found_where_its_closed_form_puts_it() {
    let k1 = -0.5;
    let s = wide_camera(
        Distortion {
            k1,
            ..Distortion::default()
        },
        DistortionTerms::CAMERA,
    );
    let fold = s.distortion_fold().expect("folds inside the image");
    assert!((fold - 1.0 / (-3.0 * k1).sqrt()).abs() <= 1e-3, "{fold}");
    // k1 = -0.05 peaks at r = 2.58, distorted radius 1.72, beyond the image's corner (1.28).
    let mild = wide_camera(
        Distortion {
            k1: -0.05,
            ..Distortion::default()
        },
        DistortionTerms::CAMERA,
    );
    assert_eq!(mild.distortion_fold(), None);
}

/// Views of a 13 x 9 board (30 mm), one aimed at each of 13 points of the image (its centre,
/// the middles of its sides and points near its corners), facing the camera but turned 0.3 rad
/// off, and moved away along its ray until every point is in the image; so the views reach
/// the image's corners, where the models differ most.
fn wide_views(s: &Sensor, grid: &PlanarGrid) -> Vec<Option<Vec<DVec2>>> {
    let (w, h) = (s.width as f64, s.height as f64);
    let mut targets = vec![DVec2::new(0.5 * w, 0.5 * h)];
    for (fx, fy) in [(0.5, 0.12), (0.5, 0.88), (0.1, 0.5), (0.9, 0.5)] {
        targets.push(DVec2::new(fx * w, fy * h));
    }
    for (fx, fy) in [(0.12, 0.12), (0.88, 0.12), (0.12, 0.88), (0.88, 0.88)] {
        targets.push(DVec2::new(fx * w, fy * h));
        targets.push(DVec2::new(
            (0.5 + 0.8 * (fx - 0.5)) * w,
            (0.5 + 0.8 * (fy - 0.5)) * h,
        ));
    }
    targets
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let ray = s.normalised(*t).extend(1.0).normalize();
            let face = DQuat::from_rotation_arc(DVec3::Z, ray);
            let turn = DQuat::from_rotation_x(0.3 * (i as f64).cos())
                * DQuat::from_rotation_y(0.3 * (i as f64).sin())
                * DQuat::from_rotation_z(0.4 * i as f64);
            let mut dist = 0.12;
            for _ in 0..60 {
                let t = DAffine3::from_rotation_translation(face * turn, ray * dist)
                    * DAffine3::from_translation(-grid.centre());
                let pts: Option<Vec<DVec2>> = grid
                    .points()
                    .iter()
                    .map(|p| s.project_from(&t, *p).filter(|px| s.in_image(*px)))
                    .collect();
                if pts.is_some() {
                    return pts;
                }
                dist *= 1.08;
            }
            None
        })
        .collect()
}

/// The board of the wide-lens tests: 13 x 9 points, 30 mm apart.
fn board() -> PlanarGrid {
    PlanarGrid {
        cols: 13,
        rows: 9,
        pitch: 0.03,
    }
}

/// The camera's map error, px, after calibrating `views` of `board()` estimating `names`.
fn map_error_fitting(truth: &Sensor, views: &[Option<Vec<DVec2>>], names: &[&str]) -> f64 {
    let like = wide_camera(
        Distortion::default(),
        DistortionTerms::from_names(names.iter().copied()).unwrap(),
    );
    let cal = calibrate_sensor(SensorId::Camera, &board(), views, &like).unwrap();
    map_error_px(truth, &cal.sensor)
}

/// A wide-angle camera whose truth is a rational model, calibrated from the same noise-free
/// views with each model: the rational model recovers its map over the whole image to within
/// 1e-4 px (the solver's tolerance, not noise); the five-term and the default four-term
/// models cannot follow it and are off by more than a pixel somewhere.
#[test]
fn a_rational_wide_lens_needs_the_rational_model() {
    // A barrel lens: the radial factor 0.82 at r = 1, the image's corner at r = 2.0 (63 deg).
    let truth_dist = Distortion {
        k1: 0.5,
        k2: 0.08,
        p1: 3e-4,
        p2: -2e-4,
        k3: 0.001,
        k4: 0.78,
        k5: 0.15,
        k6: 0.004,
    };
    let truth = wide_camera(truth_dist, DistortionTerms::ALL);
    assert_eq!(truth.distortion_fold(), None);
    let views = wide_views(&truth, &board());
    let seen = views.iter().filter(|v| v.is_some()).count();
    assert!(seen >= 8, "only {seen} views in the image");
    let reach = views
        .iter()
        .flatten()
        .flatten()
        .map(|p| (*p - DVec2::new(640.0, 512.0)).length())
        .fold(0.0, f64::max);
    println!("{seen} views reach {reach:.0} px from the centre");
    assert!(reach > 700.0, "the views reach {reach} px from the centre");
    let fit = |names: &[&str]| map_error_fitting(&truth, &views, names);
    let exact = fit(&DistortionTerms::NAMES);
    let five = fit(&["k1", "k2", "p1", "p2", "k3"]);
    let four = fit(&["k1", "k2", "p1", "p2"]);
    println!("map error: rational {exact:.2e} px, five terms {five:.3} px, four {four:.3} px");
    assert!(exact < 1e-4, "rational model: {exact} px");
    assert!(five > 1.0 && four > 1.0, "five {five} px, four {four} px");
}

/// A wide lens whose truth is Brown's model with k3: the five-term model recovers it from the
/// same noise-free views to within 1e-4 px, the default four-term model does not (k3 r^6 is
/// largest at the image's corners, which the views reach). The closed-form start ignores the
/// distortion, strong here, and a trial step of the solver sent points behind the camera
/// (NaN residuals, which ended the solve there before the solver treated them as a failed
/// step): the fit must survive it.
#[test]
fn a_wide_lens_with_k3_needs_k3() {
    let truth = wide_camera(
        Distortion {
            k1: -0.2,
            k2: 0.03,
            p1: -2e-4,
            p2: 1e-4,
            k3: -0.0015,
            ..Distortion::default()
        },
        DistortionTerms::from_names(["k1", "k2", "p1", "p2", "k3"]).unwrap(),
    );
    assert_eq!(truth.distortion_fold(), None);
    let views = wide_views(&truth, &board());
    assert!(views.iter().all(|v| v.is_some()));
    let fit = |names: &[&str]| map_error_fitting(&truth, &views, names);
    let five = fit(&["k1", "k2", "p1", "p2", "k3"]);
    let four = fit(&["k1", "k2", "p1", "p2"]);
    println!("map error: five terms {five:.2e} px, four {four:.3} px");
    assert!(five < 1e-4, "five terms: {five} px");
    assert!(four > 1.0, "four terms: {four} px");
}

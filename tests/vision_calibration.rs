//! Calibration of the hybrid vision rig (section 3, Table 1) on synthetic data with known
//! truth: exact recovery without noise, and with 0.3 px Gaussian noise a bundle adjustment
//! that cuts the microscopes' mean reprojection error by at least 90 % and recovers cam_T_mic.

use crate::common::assert_says;
use glam::{DAffine3, DQuat, DVec2};
use magswarm::vision::calibrate::{calibrate, CalibrationError};
use magswarm::vision::camera::Distortion;
use magswarm::vision::rig::{SensorId, SyntheticRig};

fn rotation_angle_deg(a: &DAffine3, b: &DAffine3) -> f64 {
    let qa = DQuat::from_mat3(&a.matrix3);
    let qb = DQuat::from_mat3(&b.matrix3);
    qa.angle_between(qb).to_degrees()
}

#[test]
fn distortion_round_trips() {
    let d = Distortion {
        k1: -0.12,
        k2: 0.05,
        p1: 1e-4,
        p2: -2e-4,
        k3: 0.01,
        ..Distortion::default()
    };
    for (x, y) in [(0.1, -0.2), (0.3, 0.25), (-0.35, 0.05)] {
        let p = DVec2::new(x, y);
        assert!((d.remove(d.apply(p)) - p).length() < 1e-12);
    }
}

#[test]
fn noise_free_rig_is_recovered_to_near_machine_precision() {
    let syn = SyntheticRig::paper(20, 7);
    let obs = syn.observe(0.0, 1);
    assert!(
        SensorId::ALL
            .iter()
            .all(|id| obs.of(*id).iter().all(|v| v.is_some())),
        "every view should see its pattern"
    );
    let cal = calibrate(&syn.truth, &obs).unwrap();
    let (t, a) = (&syn.truth, &cal.adjusted);
    for id in SensorId::ALL {
        let (st, sa) = (t.sensor(id), a.sensor(id));
        for (x, y) in [
            (st.k.fx, sa.k.fx),
            (st.k.fy, sa.k.fy),
            (st.k.cx, sa.k.cx),
            (st.k.cy, sa.k.cy),
        ] {
            assert!((x - y).abs() <= 1e-6 * x, "{id:?}: {y} vs truth {x}");
        }
        assert!(
            (st.dist.k1 - sa.dist.k1).abs() < 1e-6,
            "{id:?} k1 {} vs {}",
            sa.dist.k1,
            st.dist.k1
        );
    }
    for (tt, aa) in [(t.cam_t_mic1, a.cam_t_mic1), (t.cam_t_mic2, a.cam_t_mic2)] {
        assert!(rotation_angle_deg(&tt, &aa) < 1e-6);
        assert!(
            (tt.translation - aa.translation).length() < 1e-9,
            "{:?} vs {:?}",
            aa.translation,
            tt.translation
        );
    }
    assert!(cal.rms_px < 1e-6, "rms {}", cal.rms_px);
}

#[test]
fn bundle_adjustment_cuts_microscope_error_by_90_percent() {
    let syn = SyntheticRig::paper(20, 11);
    let obs = syn.observe(0.3, 5);
    let cal = calibrate(&syn.truth, &obs).unwrap();
    for (b, a, name) in [
        (cal.before.0, cal.after.0, "mic1"),
        (cal.before.1, cal.after.1, "mic2"),
    ] {
        println!(
            "{name}: mean {:.3} -> {:.3} px, std {:.3} -> {:.3} px, {:.2} -> {:.2} um",
            b.mean_px,
            a.mean_px,
            b.std_px,
            a.std_px,
            b.mean_m * 1e6,
            a.mean_m * 1e6
        );
        assert!(
            a.mean_px <= 0.1 * b.mean_px,
            "{name}: {} -> {} px",
            b.mean_px,
            a.mean_px
        );
    }
    let (t, a) = (&syn.truth, &cal.adjusted);
    for (tt, aa, name) in [
        (t.cam_t_mic1, a.cam_t_mic1, "mic1"),
        (t.cam_t_mic2, a.cam_t_mic2, "mic2"),
    ] {
        let ang = rotation_angle_deg(&tt, &aa);
        let dt = (tt.translation - aa.translation).length();
        let d = aa.translation - tt.translation;
        println!("{name}: cam_T_mic rotation error {ang:.4} deg, translation error {:.1} um ({:.1}, {:.1}, {:.1})", dt * 1e6, d.x * 1e6, d.y * 1e6, d.z * 1e6);

        // The rig transform is tied to the camera's own calibration: with 0.3 px noise the
        // camera's distortion and focal length carry errors of a few 1e-2 and 1e-3 (the big grid
        // covers the image's centre), which bias cam_T_M in every view alike, mostly in depth.
        // Measured (seed 11, and `magswarm calibrate --synthetic` seed 1): 0.05-0.2 degrees,
        // 0.6-1.3 mm.
        assert!(ang < 0.5 && dt < 2e-3, "{name}: {ang} deg, {dt} m");
    }
}

#[test]
fn missing_views_are_skipped_and_too_few_are_an_error() {
    let syn = SyntheticRig::paper(6, 3);
    let mut obs = syn.observe(0.1, 2);
    obs.mic1[2] = None; // pattern not found in that view
    assert!(calibrate(&syn.truth, &obs).is_ok());
    for v in 0..4 {
        obs.mic2[v] = None;
    }
    match calibrate(&syn.truth, &obs) {
        Err(CalibrationError::TooFewViews {
            sensor: "mic2",
            found: 2,
        }) => {}
        other => panic!("{other:?}"),
    }
}

#[test]
fn cut_off_views_are_skipped_and_a_wrong_pattern_is_an_error() {
    let syn = SyntheticRig::paper(6, 3);
    let mut obs = syn.observe(0.1, 2);
    if let Some(v) = obs.camera[1].as_mut() {
        v.pop();
    }
    let cal = calibrate(&syn.truth, &obs).unwrap();
    assert_eq!(
        cal.sensors[0].skipped,
        vec![(1, "53 of 54 points (pattern cut off)".to_string())]
    );
    // A description with the wrong number of columns matches no view.
    let mut wrong = syn.truth.clone();
    wrong.big.cols = 8;
    let err = calibrate(&wrong, &obs).unwrap_err();
    assert!(
        matches!(
            err,
            CalibrationError::PatternMismatch {
                sensor: "camera",
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("check rows and cols"), "{err}");
}

/// The laser check of section 5.1.2: with the true calibration every target is hit exactly
/// (the method itself adds no error); with the calibrated rig the error is that of the chain.
#[test]
fn laser_check_hits_with_the_truth_and_measures_the_calibration() {
    use magswarm::vision::laser::laser_check;
    let syn = SyntheticRig::paper(20, 11);
    let exact = laser_check(&syn.truth, &syn.views[0], &syn.truth, &syn.views[0]);
    assert_eq!(exact.len(), 8);
    for t in &exact {
        assert!(
            t.translation_error_m < 1e-12 && t.rotation_error_m < 1e-12,
            "{t:?}"
        );
    }
    let obs = syn.observe(0.3, 5);
    let cal = calibrate(&syn.truth, &obs).unwrap();
    let est = laser_check(
        &syn.truth,
        &syn.views[0],
        &cal.adjusted,
        &cal.views_adjusted[0].unwrap(),
    );
    let mean = est.iter().map(|t| t.translation_error_m).sum::<f64>() / est.len() as f64;
    println!("laser check, translation: mean {:.1} um", mean * 1e6);
    // The targets' relative positions come from the microscope: micrometres, not the
    // millimetres of cam_T_mic's absolute error.
    assert!(mean < 50e-6, "{mean}");
}

/// The synthetic rig file under scenes/ describes the built-in paper rig: same truth, same views.
#[test]
fn paper_rig_file_matches_the_built_in_rig() {
    use magswarm::vision::files::parse_synthetic;
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/vision_paper_rig.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let file = parse_synthetic(&text, path).unwrap();
    let built = SyntheticRig::paper(20, 1);
    assert_eq!(file.truth.camera, built.truth.camera);
    assert_eq!(file.truth.mic1, built.truth.mic1);
    assert_eq!(file.views.len(), 20);
    for (a, b) in file.views.iter().zip(&built.views) {
        // angle_between goes through acos, good to ~1e-8 rad near zero.
        assert!(
            (a.translation - b.translation).length() < 1e-12 && rotation_angle_deg(a, b) < 1e-5,
            "{:?} {}",
            a.translation - b.translation,
            rotation_angle_deg(a, b)
        );
    }
    // Bad values name their key.
    let bad = text.replace("count = 20", "count = 2");
    let err = parse_synthetic(&bad, "x.toml").unwrap_err().to_string();
    assert_says(&err, &["views.count", "from 3 to 1000"]);
    let bad = text.replace("fx = 1500.0", "fx = -1500.0");
    let err = parse_synthetic(&bad, "x.toml").unwrap_err().to_string();
    assert_says(&err, &["camera.fx"]);
}

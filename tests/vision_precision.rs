//! The bundle adjustment's reported 1-sigma against the spread of the parameters over 50
//! calibrations of freshly noised renders of the same views (one noise-free image per view,
//! 50 draws of the rig's noise on it, corners detected by the model refiner).

use magswarm::vision::calibrate::calibrate;
use magswarm::vision::detect::{detect_corners, CornerMethod};
use magswarm::vision::render::{add_noise, render_clean, RenderOptions};
use magswarm::vision::rig::{Observations, SensorId, SyntheticRig};
use rayon::prelude::*;

const TRIALS: usize = 50;

/// The estimated parameters of a calibration (sensor parameters that are free, then the two
/// cam_T_mic poses' rotation vectors and positions) and their reported 1-sigma.
fn parameters(cal: &magswarm::vision::calibrate::Calibration) -> (Vec<f64>, Vec<Option<f64>>) {
    let mut v = Vec::new();
    let mut s = Vec::new();
    for id in SensorId::ALL {
        let sensor = cal.adjusted.sensor(id);
        let d = sensor.dist;
        v.extend([
            sensor.k.fx,
            sensor.k.fy,
            sensor.k.cx,
            sensor.k.cy,
            d.k1,
            d.k2,
            d.p1,
            d.p2,
            d.k3,
            d.k4,
            d.k5,
            d.k6,
        ]);
        s.extend(cal.sensor_sigma(id).params);
    }
    for (t, id) in [
        (&cal.adjusted.cam_t_mic1, SensorId::Mic1),
        (&cal.adjusted.cam_t_mic2, SensorId::Mic2),
    ] {
        // The bundle adjustment's own parametrisation: rotation vector, then position.
        v.extend(magswarm::vision::pose::to_pose6(t));
        s.extend(cal.pose_sigma(id).unwrap());
    }
    (v, s)
}

#[test]
fn reported_sigmas_match_the_spread_of_fifty_noisy_calibrations() {
    let syn = SyntheticRig::paper(5, 21);
    let rig = &syn.truth;
    let opts = RenderOptions::default();
    let clean: Vec<(SensorId, usize, Vec<f64>)> = SensorId::ALL
        .iter()
        .flat_map(|&id| (0..syn.views.len()).map(move |v| (id, v)))
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|(id, v)| {
            let t = rig.sensor_t_grid(id, &syn.views[v]);
            (
                id,
                v,
                render_clean(rig.sensor(id), &t, rig.grid(id), opts.blur_px),
            )
        })
        .collect();
    let runs: Vec<(Vec<f64>, Vec<Option<f64>>)> = (0..TRIALS)
        .into_par_iter()
        .map(|trial| {
            let mut obs = Observations {
                views: syn.views.len(),
                ..Default::default()
            };
            for (id, v, img) in &clean {
                let s = rig.sensor(*id);
                let o = RenderOptions {
                    seed: 1000 * trial as u64 + 3 * *v as u64 + *id as u64,
                    ..opts
                };
                let noisy = add_noise(img, s.width, s.height, &o);
                let d = detect_corners(&noisy, rig.grid(*id), CornerMethod::Model)
                    .expect("pattern found");
                obs.covariance[*id as usize]
                    .push(d.fits.iter().map(|f| f.map(|f| f.covariance)).collect());
                obs.of_mut(*id).push(Some(d.points));
            }
            parameters(&calibrate(rig, &obs).expect("calibrates"))
        })
        .collect();
    let n = runs[0].0.len();
    let mut checked = 0;
    for p in 0..n {
        if runs[0].1[p].is_none() {
            continue; // held fixed
        }
        let vals: Vec<f64> = runs.iter().map(|r| r.0[p]).collect();
        let mean = vals.iter().sum::<f64>() / TRIALS as f64;
        let spread =
            (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (TRIALS - 1) as f64).sqrt();
        let reported = runs.iter().map(|r| r.1[p].unwrap()).sum::<f64>() / TRIALS as f64;
        let ratio = reported / spread;
        println!("parameter {p}: reported {reported:.3e}, spread {spread:.3e}, ratio {ratio:.2}");
        // The goal: within a factor 1.5. The sample standard deviation of 50 draws is itself
        // uncertain by 1/sqrt(98) = 10 %, so a ratio outside [1/1.5, 1.5] is a real error.
        assert!(
            (1.0 / 1.5..=1.5).contains(&ratio),
            "parameter {p}: reported {reported:e}, spread {spread:e}"
        );
        checked += 1;
    }
    assert_eq!(
        checked,
        8 + 3 + 3 + 12,
        "the free parameters: camera 8, mics 3 each, two poses"
    );
}

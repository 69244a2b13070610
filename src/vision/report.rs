//! The calibration report: the Table 1 analogue (microscope reprojection errors before and
//! after bundle adjustment, section 5.1.1), and with a synthetic truth the error of every
//! estimated parameter and the laser check of Table 2 (section 5.1.2). Written as Markdown for
//! a reader and as JSON for a script; docs/vision.md describes the model behind the numbers.

use glam::{DAffine3, DQuat};
use serde_json::{json, Map, Value};

use super::calibrate::{Calibration, ErrorStats};
use super::camera::Sensor;
use super::laser::laser_check;
use super::rig::{Observations, Rig, SensorId, SyntheticRig};

/// What the report is made of.
pub struct ReportInput<'a> {
    /// The calibration result.
    pub calibration: &'a Calibration,
    /// The observations it was computed from.
    pub observations: &'a Observations,
    /// The pattern geometry (the rig given to the calibration).
    pub pattern: &'a Rig,
    /// The synthetic truth, when there is one.
    pub truth: Option<&'a SyntheticRig>,
    /// A sentence on where the observations came from (empty for measured data).
    pub provenance: String,
    /// Notes on skipped images or views, one paragraph each.
    pub notes: &'a [String],
    /// Wall time of the calibration, s.
    pub calibration_seconds: f64,
}

/// The report as Markdown and as JSON.
pub struct Report {
    /// `report.md`.
    pub markdown: String,
    /// `report.json`.
    pub json: Value,
}

/// The rotation angle between two frames, degrees.
pub fn angle_deg(a: &DAffine3, b: &DAffine3) -> f64 {
    let qa = DQuat::from_mat3(&a.matrix3);
    let qb = DQuat::from_mat3(&b.matrix3);
    qa.angle_between(qb).to_degrees()
}

fn stats_json(s: &ErrorStats) -> Value {
    json!({
        "mean_px": s.mean_px, "std_px": s.std_px,
        "mean_um_small_grid": s.mean_m * 1e6, "std_um_small_grid": s.std_m * 1e6, "points": s.points,
    })
}

/// How many of `views` each sensor used, and how many every sensor used: a view dropped
/// for one sensor (an unreadable image, a pattern cut off) is still counted in `views`.
pub fn views_used(views: usize, cal: &Calibration) -> String {
    let per: Vec<String> = SensorId::ALL
        .iter()
        .zip(&cal.sensors)
        .map(|(id, s)| format!("{} {}", id.name(), views - s.skipped.len().min(views)))
        .collect();
    let all = (0..views)
        .filter(|v| {
            cal.sensors
                .iter()
                .all(|s| s.skipped.iter().all(|k| k.0 != *v))
        })
        .count();
    format!("used by {}; by every sensor {all}", per.join(", "))
}

/// Builds the report.
pub fn report(input: &ReportInput<'_>) -> Report {
    let cal = input.calibration;
    let obs = input.observations;
    let mut md = String::from("# Hybrid vision calibration report\n\n");
    md += &format!(
        "Views: {} ({}); points per microscope view: {}; camera pattern points: {}.{}\n\n",
        obs.views,
        views_used(obs.views, cal),
        input.pattern.small.len(),
        input.pattern.big.len(),
        input.provenance
    );
    md += "| | mean before BA (px) | mean after (px) | std before (px) | std after (px) | mean before (um) | mean after (um) | std before (um) | std after (um) |\n|---|---|---|---|---|---|---|---|---|\n";
    for (name, b, a) in [
        ("microscope 1", cal.before.0, cal.after.0),
        ("microscope 2", cal.before.1, cal.after.1),
    ] {
        md += &format!(
            "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {:.2} | {:.2} | {:.2} |\n",
            b.mean_px,
            a.mean_px,
            b.std_px,
            a.std_px,
            b.mean_m * 1e6,
            a.mean_m * 1e6,
            b.std_m * 1e6,
            a.std_m * 1e6
        );
    }
    md += "\n(um: the error of each observed point back-projected onto the small grid's plane, in that grid's frame.)\n";
    for n in input.notes {
        md += &format!("\n{n}\n");
    }
    for (id, s) in SensorId::ALL.iter().zip(&cal.sensors) {
        if !s.skipped.is_empty() {
            md += &format!(
                "\n{} skipped views: {}\n",
                id.name(),
                s.skipped
                    .iter()
                    .map(|(v, r)| format!("{v} ({r})"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    let truth_json = match input.truth {
        Some(syn) => against_truth(syn, cal, &mut md),
        None => Value::Null,
    };
    let (precision_md, precision_json) = super::report_precision::precision_section(cal);
    md += &precision_md;
    md += &format!(
        "\nCalibration time: {:.2} s (3 planar calibrations and the bundle adjustment).\n",
        input.calibration_seconds
    );
    let json = json!({
        "views": obs.views,
        "before_ba": {"mic1": stats_json(&cal.before.0), "mic2": stats_json(&cal.before.1)},
        "after_ba": {"mic1": stats_json(&cal.after.0), "mic2": stats_json(&cal.after.1)},
        "rms_px_after_ba": cal.rms_px,
        "errors_vs_truth": truth_json,
        "precision": precision_json,
        "calibration_seconds": input.calibration_seconds,
    });
    Report { markdown: md, json }
}

/// The largest distance, px, between where `est` and `truth` put the rays of `truth`'s pixels
/// on a 33 x 33 lattice over the image (its edges included).
pub fn map_error_px(truth: &Sensor, est: &Sensor) -> f64 {
    let n = 32;
    let mut worst: f64 = 0.0;
    for i in 0..=n {
        for j in 0..=n {
            let px = glam::DVec2::new(
                truth.width as f64 * i as f64 / n as f64,
                truth.height as f64 * j as f64 / n as f64,
            );
            let ray = truth.normalised(px);
            let q = est.project(ray.extend(1.0)).unwrap_or(glam::DVec2::NAN);
            let d = (q - px).length();
            worst = if d.is_nan() {
                f64::INFINITY
            } else {
                worst.max(d)
            };
        }
    }
    worst
}

/// The errors of every estimated parameter against the synthetic truth, and the laser check
/// of Table 2 in the first view; appended to `md`, returned as JSON.
fn against_truth(syn: &SyntheticRig, cal: &Calibration, md: &mut String) -> Value {
    let t = &syn.truth;
    let a = &cal.adjusted;
    *md += "\n## Errors against the truth (synthetic)\n\nmap: the largest distance over the image between where the calibrated and the true sensor put the same ray (intrinsics and distortion together; the coefficients of a rational model are too correlated to judge one by one).\n\n| sensor | fx (rel) | fy (rel) | cx (px) | cy (px) | k1 | k2 | map (px) |\n|---|---|---|---|---|---|---|---|\n";
    let mut sensors = Map::new();
    for id in SensorId::ALL {
        let (st, sa) = (t.sensor(id), a.sensor(id));
        let row = [
            sa.k.fx / st.k.fx - 1.0,
            sa.k.fy / st.k.fy - 1.0,
            sa.k.cx - st.k.cx,
            sa.k.cy - st.k.cy,
            sa.dist.k1 - st.dist.k1,
            sa.dist.k2 - st.dist.k2,
            map_error_px(st, sa),
        ];
        *md += &format!(
            "| {} | {:.2e} | {:.2e} | {:.3} | {:.3} | {:.2e} | {:.2e} | {:.4} |\n",
            id.name(),
            row[0],
            row[1],
            row[2],
            row[3],
            row[4],
            row[5],
            row[6]
        );
        sensors.insert(
            id.name().into(),
            json!({"fx_rel": row[0], "fy_rel": row[1], "cx_px": row[2], "cy_px": row[3], "k1": row[4], "k2": row[5], "map_max_px": row[6]}),
        );
    }
    *md += "\n| frame | rotation error (deg) | translation error (um) |\n|---|---|---|\n";
    let mut frames = Map::new();
    for (name, tt, aa) in [
        ("cam_T_mic1", t.cam_t_mic1, a.cam_t_mic1),
        ("cam_T_mic2", t.cam_t_mic2, a.cam_t_mic2),
    ] {
        let (ang, dt) = (
            angle_deg(&tt, &aa),
            (tt.translation - aa.translation).length(),
        );
        *md += &format!("| {name} | {ang:.4} | {:.1} |\n", dt * 1e6);
        frames.insert(
            name.into(),
            json!({"rotation_deg": ang, "translation_um": dt * 1e6}),
        );
    }
    let mut laser = Vec::new();
    if let Some(est_view) = cal.views_adjusted.first().copied().flatten() {
        let check = laser_check(t, &syn.views[0], a, &est_view);
        *md += "\n## Laser check (section 5.1.2, Table 2; view 0, robot motion exact)\n\n| point | translation (px) | translation (um) | rotation (px) | rotation (um) |\n|---|---|---|---|---|\n";
        for c in &check {
            *md += &format!(
                "| {} | {:.3} | {:.2} | {:.3} | {:.2} |\n",
                c.point,
                c.translation_error_px,
                c.translation_error_m * 1e6,
                c.rotation_error_px,
                c.rotation_error_m * 1e6
            );
            laser.push(json!({"point": c.point, "translation_px": c.translation_error_px, "translation_um": c.translation_error_m * 1e6, "rotation_px": c.rotation_error_px, "rotation_um": c.rotation_error_m * 1e6}));
        }
        let n = check.len().max(1) as f64;
        *md += &format!(
            "\nMean targeting error: translation {:.2} um, rotation {:.2} um (the paper: 322.04 um with a real robot).\n",
            check.iter().map(|c| c.translation_error_m).sum::<f64>() / n * 1e6,
            check.iter().map(|c| c.rotation_error_m).sum::<f64>() / n * 1e6
        );
    }
    json!({"sensors": sensors, "frames": frames, "laser_check": laser})
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::calibrate::calibrate;

    /// A noise-free synthetic rig: the report's numbers are the calibration's, and the
    /// errors against the truth are tiny.
    #[test]
    fn report_of_a_noise_free_rig() {
        let syn = SyntheticRig::paper(6, 3);
        let obs = syn.observe(0.0, 3);
        let cal = calibrate(&syn.truth, &obs).expect("calibrates");
        let r = report(&ReportInput {
            calibration: &cal,
            observations: &obs,
            pattern: &syn.truth,
            truth: Some(&syn),
            provenance: String::new(),
            notes: &["a note".into()],
            calibration_seconds: 0.5,
        });
        assert!(r.markdown.contains("| microscope 1 |"));
        assert!(r.markdown.contains("\na note\n"));
        assert!(r.markdown.contains("## Laser check"));
        assert_eq!(r.json["views"], 6);
        assert_eq!(r.json["rms_px_after_ba"], cal.rms_px);
        let rot = r.json["errors_vs_truth"]["frames"]["cam_T_mic1"]["rotation_deg"]
            .as_f64()
            .unwrap();
        assert!(rot < 1e-3, "{rot} deg");
        let a = angle_deg(&DAffine3::IDENTITY, &DAffine3::from_rotation_z(0.5));
        assert!((a - 0.5f64.to_degrees()).abs() < 1e-9, "{a}");
    }
}

//! The precision of a calibration: the 1-sigma of every estimated parameter from the bundle
//! adjustment's covariance, and the points its robust loss down-weighted, for the report and
//! for `calibration.toml`.

use std::fmt::Write;

use serde_json::{json, Value};

use super::calibrate::Calibration;
use super::rig::SensorId;

const NAMES: [&str; 12] = [
    "fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6",
];

/// Outliers listed in the report (all are in the JSON).
const LISTED: usize = 20;

fn cell(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map_or("fixed".into(), |v| format!("{:.*e}", digits, v * scale))
}

/// The table's columns: the intrinsics and the distortion terms some sensor estimates (fx to
/// k3 always, as before the rational terms; the JSON has all).
fn shown_columns(cal: &Calibration) -> Vec<usize> {
    (0..NAMES.len())
        .filter(|&i| {
            i < 9
                || SensorId::ALL
                    .iter()
                    .any(|id| cal.sensor_sigma(*id).params[i].is_some())
        })
        .collect()
}

/// The report's precision section as Markdown, and as JSON.
pub fn precision_section(cal: &Calibration) -> (String, Value) {
    let mut md = String::from("\n## Precision (1-sigma from the bundle adjustment)\n\n");
    let _ = writeln!(
        md,
        "{} Weighted residual variance per degree of freedom: {:.3}{}.\n",
        if cal.weighted {
            "Each point weighted by its corner's covariance (the model-fitting refiner's)."
        } else {
            "Points unweighted (no corner covariances: given point lists or the gradient refiner)."
        },
        cal.chi2_dof,
        if cal.weighted {
            " (1 where the corner covariances are right; the sigmas below are scaled by it)"
        } else {
            ""
        }
    );
    let shown = shown_columns(cal);
    let head: Vec<String> = shown
        .iter()
        .map(|&i| match i {
            0..4 => format!("{} (px)", NAMES[i]),
            _ => NAMES[i].to_string(),
        })
        .collect();
    let _ = writeln!(
        md,
        "| sensor | {} |\n|---|{}",
        head.join(" | "),
        "---|".repeat(shown.len())
    );
    let mut sensors = serde_json::Map::new();
    for id in SensorId::ALL {
        let s = cal.sensor_sigma(id);
        let cells: Vec<String> = shown.iter().map(|&i| cell(s.params[i], 1.0, 2)).collect();
        let _ = writeln!(md, "| {} | {} |", id.name(), cells.join(" | "));
        let obj: serde_json::Map<String, Value> = NAMES
            .iter()
            .zip(s.params)
            .map(|(n, v)| (n.to_string(), json!(v)))
            .collect();
        sensors.insert(id.name().into(), Value::Object(obj));
    }
    md += "\n| frame | rotation vector rx, ry, rz (deg) | position x, y, z (um) |\n|---|---|---|\n";
    let mut frames = serde_json::Map::new();
    for (id, name) in [
        (SensorId::Mic1, "cam_T_mic1"),
        (SensorId::Mic2, "cam_T_mic2"),
    ] {
        let p = cal.pose_sigma(id).unwrap_or([None; 6]);
        let rot: Vec<String> = p[..3]
            .iter()
            .map(|v| cell(*v, 180.0 / std::f64::consts::PI, 2))
            .collect();
        let pos: Vec<String> = p[3..].iter().map(|v| cell(*v, 1e6, 2)).collect();
        let _ = writeln!(md, "| {name} | {} | {} |", rot.join(", "), pos.join(", "));
        frames.insert(
            name.into(),
            json!({"rotation_vector_rad": &p[..3], "position_m": &p[3..]}),
        );
    }
    let _ = writeln!(
        md,
        "\nRobust loss (Huber, {} robust sigmas): {} point(s) down-weighted{}",
        super::bundle::HUBER_K,
        cal.outliers.len(),
        if cal.outliers.is_empty() { "." } else { ":" }
    );
    for o in cal.outliers.iter().take(LISTED) {
        let _ = writeln!(
            md,
            "- {} view {} point {}: {:.1} sigma",
            o.sensor.name(),
            o.view,
            o.point,
            o.sigmas
        );
    }
    if cal.outliers.len() > LISTED {
        let _ = writeln!(
            md,
            "- ... {} more in report.json",
            cal.outliers.len() - LISTED
        );
    }
    let outliers: Vec<Value> = cal
        .outliers
        .iter()
        .map(|o| json!({"sensor": o.sensor.name(), "view": o.view, "point": o.point, "sigmas": o.sigmas}))
        .collect();
    let json = json!({
        "weighted": cal.weighted, "chi2_dof": cal.chi2_dof,
        "sensors": sensors, "frames": frames, "outliers": outliers,
    });
    (md, json)
}

/// The `[uncertainty]` tables of `calibration.toml`: each estimated parameter's 1-sigma, in
/// the units of its value (absent: held fixed). Readers of a calibration ignore them.
pub fn uncertainty_toml(cal: &Calibration) -> String {
    let mut s = String::from(
        "# 1-sigma of every estimated parameter, from the bundle adjustment's covariance (a\n# parameter held fixed has none).\n",
    );
    for id in SensorId::ALL {
        let _ = writeln!(s, "[uncertainty.{}]", id.name());
        for (n, v) in NAMES.iter().zip(cal.sensor_sigma(id).params) {
            if let Some(v) = v {
                let _ = writeln!(s, "{n} = {v:?}");
            }
        }
        s.push('\n');
    }
    for (id, name) in [
        (SensorId::Mic1, "cam_T_mic1"),
        (SensorId::Mic2, "cam_T_mic2"),
    ] {
        let p = cal.pose_sigma(id).unwrap_or([None; 6]);
        let list = |v: &[Option<f64>]| {
            v.iter()
                .map(|x| x.map_or("nan".to_string(), |x| format!("{x:?}")))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(
            s,
            "[uncertainty.{name}]\nrotation_vector_rad = [{}]\nposition_m = [{}]\n",
            list(&p[..3]),
            list(&p[3..])
        );
    }
    s
}

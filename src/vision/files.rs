//! Files of a calibration: the rig description (`rig.toml`: the two grids, their link
//! `M_T_m` and the image sizes), detected points (`observations.csv`: `sensor,view,point,u,v`)
//! and the result (`calibration.toml`: K, distortion and `cam_T_mic1`, `cam_T_mic2`, which
//! later scenes can include as their frames).

use std::fmt::Write as _;

use glam::{DAffine3, DQuat, DVec2};

use super::camera::Sensor;
use super::rig::{Observations, PlanarGrid, Rig, SensorId, SyntheticRig, ViewSpec};
use super::sensor_toml::{
    parse_rig_sensor, parse_sensor, refuse_fold, rig_sensor_line, sensor_section,
};
use crate::io::toml_input::orientation::parse_orientation;
use crate::io::toml_input::reader::TableNode;
use crate::io::toml_input::{parse_toml, SceneError};

/// Reads `rig.toml`. Sensor parameters other than the image size are not part of it.
pub fn parse_rig(text: &str, origin: &str) -> Result<Rig, SceneError> {
    let doc = parse_toml(text, origin)?;
    let root = TableNode::root(&doc);
    root.deny_unknown(&["pattern", "sensors"])?;
    let pattern =
        root.require_table("pattern", "[pattern.big], [pattern.small], [pattern.link]")?;
    pattern.deny_unknown(&["big", "small", "link"])?;
    let big = parse_grid(&pattern, "big")?;
    let small = parse_grid(&pattern, "small")?;
    let link = pattern.require_table(
        "link",
        "position and orientation of the small grid in the big grid's frame",
    )?;
    let big_t_small = parse_frame(&link)?;
    let sensors = root.require_table("sensors", "camera, mic1, mic2 with width and height")?;
    sensors.deny_unknown(&["camera", "mic1", "mic2"])?;
    Ok(Rig {
        camera: parse_rig_sensor(&sensors, SensorId::Camera)?,
        mic1: parse_rig_sensor(&sensors, SensorId::Mic1)?,
        mic2: parse_rig_sensor(&sensors, SensorId::Mic2)?,
        cam_t_mic1: DAffine3::IDENTITY,
        cam_t_mic2: DAffine3::IDENTITY,
        big,
        small,
        big_t_small,
    })
}

/// A grid of the pattern, `pattern.<key>`: its points along and across and their pitch.
fn parse_grid(pattern: &TableNode, key: &str) -> Result<PlanarGrid, SceneError> {
    let t = pattern.require_table(key, "cols, rows, pitch")?;
    t.deny_unknown(&["cols", "rows", "pitch"])?;
    let count = |k: &str| -> Result<usize, SceneError> {
        let n = t.require(k, "a whole number of points, at least 2")?;
        let v = n.finite_f64()?;
        if v < 2.0 || v.fract() != 0.0 || v > 1000.0 {
            return Err(SceneError::invalid(
                n.path(),
                format!("is {v}; expected a whole number of points from 2 to 1000"),
            ));
        }
        Ok(v as usize)
    };
    let pn = t.require("pitch", "the point spacing in metres")?;
    let pitch = pn.finite_f64()?;
    if pitch <= 0.0 {
        return Err(SceneError::invalid(
            pn.path(),
            format!("is {pitch}; the pitch must be positive (metres)"),
        ));
    }
    Ok(PlanarGrid {
        cols: count("cols")?,
        rows: count("rows")?,
        pitch,
    })
}

fn quat_of(t: &DAffine3) -> DQuat {
    DQuat::from_mat3(&t.matrix3).normalize()
}

/// Writes `rig.toml` for a rig (its patterns, link and image sizes).
pub fn rig_toml(rig: &Rig) -> String {
    let q = quat_of(&rig.big_t_small);
    let p = rig.big_t_small.translation;
    let mut s = String::from(
        "# The linked calibration pattern and the image sizes (magswarm calibrate). SI units.\n\n",
    );
    for (name, g, what) in [
        ("big", &rig.big, "seen by the camera"),
        ("small", &rig.small, "seen by the microscopes"),
    ] {
        let _ = writeln!(
            s,
            "[pattern.{name}]   # {what}\ncols = {}\nrows = {}\npitch = {:?}\n",
            g.cols, g.rows, g.pitch
        );
    }
    let _ = writeln!(
        s,
        "[pattern.link]   # M_T_m: the small grid in the big grid's frame\nposition = [{:?}, {:?}, {:?}]\norientation = {{ quaternion = [{:?}, {:?}, {:?}, {:?}] }}\n",
        p.x, p.y, p.z, q.x, q.y, q.z, q.w
    );
    let _ = writeln!(s, "[sensors]");
    for id in SensorId::ALL {
        s += &rig_sensor_line(id, rig.sensor(id));
    }
    s
}

/// Why an observations file could not be read.
#[derive(Debug, thiserror::Error)]
#[error("{origin} line {line}: {message}")]
pub struct ObservationsError {
    /// File name.
    pub origin: String,
    /// Line (1-based).
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

/// Reads `observations.csv` (`sensor,view,point,u,v`; a view's points all present or absent).
pub fn parse_observations(
    text: &str,
    origin: &str,
    rig: &Rig,
) -> Result<Observations, ObservationsError> {
    let err = |line: usize, message: String| ObservationsError {
        origin: origin.into(),
        line,
        message,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());
    match lines.next() {
        Some((_, "sensor,view,point,u,v")) => {}
        Some((n, other)) => {
            return Err(err(
                n,
                format!("expected the header `sensor,view,point,u,v`, found `{other}`"),
            ))
        }
        None => return Err(err(1, "empty file".into())),
    }
    let mut rows: Vec<(SensorId, usize, usize, DVec2, usize)> = Vec::new();
    for (n, l) in lines {
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if f.len() != 5 {
            return Err(err(
                n,
                format!("expected 5 values sensor,view,point,u,v, found {}", f.len()),
            ));
        }
        let id = SensorId::parse(f[0]).ok_or_else(|| {
            err(
                n,
                format!("unknown sensor `{}`; expected camera, mic1 or mic2", f[0]),
            )
        })?;
        let field =
            |k: usize, name: &str, what: &str| err(n, format!("{name} `{}` is not {what}", f[k]));
        let view: usize = f[1]
            .parse()
            .map_err(|_| field(1, "view", "a whole number"))?;
        let point: usize = f[2]
            .parse()
            .map_err(|_| field(2, "point", "a whole number"))?;
        let u: f64 = f[3].parse().map_err(|_| field(3, "u", "a number"))?;
        let v: f64 = f[4].parse().map_err(|_| field(4, "v", "a number"))?;
        if !(u.is_finite() && v.is_finite()) {
            return Err(err(n, "u and v must be finite".into()));
        }
        if view > 100_000 {
            return Err(err(n, format!("view {view} is implausibly large")));
        }
        if point >= rig.grid(id).len() {
            return Err(err(
                n,
                format!(
                    "point {point} does not exist: the {} pattern has {} points",
                    id.name(),
                    rig.grid(id).len()
                ),
            ));
        }
        rows.push((id, view, point, DVec2::new(u, v), n));
    }
    let views = rows.iter().map(|r| r.1 + 1).max().unwrap_or(0);
    let mut obs = Observations {
        views,
        ..Default::default()
    };
    for id in SensorId::ALL {
        let n = rig.grid(id).len();
        let mut per: Vec<Vec<Option<DVec2>>> = vec![vec![None; n]; views];
        for r in rows.iter().filter(|r| r.0 == id) {
            if per[r.1][r.2].replace(r.3).is_some() {
                return Err(err(
                    r.4,
                    format!("{} view {} point {} given twice", id.name(), r.1, r.2),
                ));
            }
        }
        *obs.of_mut(id) = per
            .into_iter()
            .map(|pts| {
                if pts.iter().all(|p| p.is_none()) {
                    None
                } else {
                    // A partial view keeps its found points; the calibration reports it.
                    Some(pts.into_iter().flatten().collect())
                }
            })
            .collect();
    }
    Ok(obs)
}

/// Writes observations as `observations.csv`.
pub fn observations_csv(obs: &Observations) -> String {
    let mut s = String::from("sensor,view,point,u,v\n");
    for id in SensorId::ALL {
        for (v, pts) in obs.of(id).iter().enumerate() {
            for (k, p) in pts.iter().flatten().enumerate() {
                let _ = writeln!(s, "{},{v},{k},{:?},{:?}", id.name(), p.x, p.y);
            }
        }
    }
    s
}

/// The calibration result as TOML (K matrices, distortion, `cam_T_mic1`, `cam_T_mic2`).
pub fn calibration_toml(rig: &Rig) -> String {
    let mut s = String::from("# Hybrid vision calibration (magswarm calibrate): intrinsics in pixels, distortion\n# (OpenCV's model; `distortion` names the terms estimated), poses a_T_b mapping frame b to a,\n# SI units.\n\n");
    for id in SensorId::ALL {
        s += &sensor_section(id, rig.sensor(id));
    }
    for (name, t) in [
        ("cam_T_mic1", &rig.cam_t_mic1),
        ("cam_T_mic2", &rig.cam_t_mic2),
    ] {
        let q = quat_of(t);
        let p = t.translation;
        let _ = writeln!(
            s,
            "[frames.{name}]\nposition = [{:?}, {:?}, {:?}]\norientation = {{ quaternion = [{:?}, {:?}, {:?}, {:?}] }}\n",
            p.x, p.y, p.z, q.x, q.y, q.z, q.w
        );
    }
    s
}

fn parse_frame(node: &TableNode) -> Result<DAffine3, SceneError> {
    node.deny_unknown(&["position", "orientation"])?;
    let pos = node.require("position", "[x, y, z] in metres")?.vec3()?;
    let mut warnings = Vec::new();
    let rot = match node.get("orientation") {
        Some(n) => parse_orientation(&n, &mut warnings)?,
        None => DQuat::IDENTITY,
    };
    Ok(DAffine3::from_rotation_translation(rot, pos))
}

/// Reads a calibration in the format of [`calibration_toml`]: the three sensors and
/// `[frames.cam_T_mic1]`, `[frames.cam_T_mic2]` (extra top-level keys in `allowed_extra` are
/// left to the caller).
pub fn parse_calibration_table(
    root: &TableNode,
    allowed_extra: &[&str],
) -> Result<(Sensor, Sensor, Sensor, DAffine3, DAffine3), SceneError> {
    // `[uncertainty]`: the 1-sigma a calibration writes beside its values; information only.
    let mut allowed = vec!["camera", "mic1", "mic2", "frames", "uncertainty"];
    allowed.extend_from_slice(allowed_extra);
    root.deny_unknown(&allowed)?;
    let frames = root.require_table("frames", "[frames.cam_T_mic1] and [frames.cam_T_mic2]")?;
    frames.deny_unknown(&["cam_T_mic1", "cam_T_mic2"])?;
    let frame = |k: &str| -> Result<DAffine3, SceneError> {
        let t = frames.require_table(k, "position and orientation")?;
        parse_frame(&t)
    };
    Ok((
        parse_sensor(root, SensorId::Camera)?,
        parse_sensor(root, SensorId::Mic1)?,
        parse_sensor(root, SensorId::Mic2)?,
        frame("cam_T_mic1")?,
        frame("cam_T_mic2")?,
    ))
}

/// Reads `calibration.toml` (as written by `magswarm calibrate`) into a rig with `patterns`'
/// grids and link.
pub fn parse_calibration(text: &str, origin: &str, patterns: &Rig) -> Result<Rig, SceneError> {
    let doc = parse_toml(text, origin)?;
    let (camera, mic1, mic2, cam_t_mic1, cam_t_mic2) =
        parse_calibration_table(&TableNode::root(&doc), &[])?;
    Ok(Rig {
        camera,
        mic1,
        mic2,
        cam_t_mic1,
        cam_t_mic2,
        ..patterns.clone()
    })
}

/// Reads a synthetic rig: the true calibration (sections as in `calibration.toml`), the
/// patterns (`[pattern.*]` as in `rig.toml`) and `[views]` (count, seed, max_tilt_deg,
/// max_turn_deg, jitter_m, and `nominal`, the `cam_T_M` about which the views are drawn).
pub fn parse_synthetic(text: &str, origin: &str) -> Result<SyntheticRig, SceneError> {
    let doc = parse_toml(text, origin)?;
    let root = TableNode::root(&doc);
    let (camera, mic1, mic2, cam_t_mic1, cam_t_mic2) =
        parse_calibration_table(&root, &["pattern", "views"])?;
    for (id, s) in [
        (SensorId::Camera, &camera),
        (SensorId::Mic1, &mic1),
        (SensorId::Mic2, &mic2),
    ] {
        refuse_fold(id, s)?;
    }
    let patterns = {
        let mut d = toml::Table::new();
        if let Some(p) = doc.get("pattern") {
            d.insert("pattern".into(), p.clone());
        }
        let mut sensors = toml::Table::new();
        for (id, s) in [
            (SensorId::Camera, &camera),
            (SensorId::Mic1, &mic1),
            (SensorId::Mic2, &mic2),
        ] {
            let mut t = toml::Table::new();
            t.insert("width".into(), toml::Value::Integer(s.width as i64));
            t.insert("height".into(), toml::Value::Integer(s.height as i64));
            sensors.insert(id.name().into(), toml::Value::Table(t));
        }
        d.insert("sensors".into(), toml::Value::Table(sensors));
        parse_rig(&toml::to_string(&d).unwrap_or_default(), origin)?
    };
    let views = root.require_table(
        "views",
        "count, seed, max_tilt_deg, max_turn_deg, jitter_m, nominal",
    )?;
    views.deny_unknown(&[
        "count",
        "seed",
        "max_tilt_deg",
        "max_turn_deg",
        "jitter_m",
        "nominal",
    ])?;
    let cn = views.require("count", "the number of views, at least 3")?;
    let count = cn.finite_f64()?;
    if count < 3.0 || count.fract() != 0.0 || count > 1000.0 {
        return Err(SceneError::invalid(
            cn.path(),
            format!("is {count}; expected a whole number of views from 3 to 1000"),
        ));
    }
    let seed = views
        .get("seed")
        .map(|n| n.finite_f64())
        .unwrap_or(Ok(1.0))?;
    // A tilt beyond 80 degrees shows the board edge-on; a turn about its normal may go all the
    // way round (the detector tells the board's half turns apart).
    let angle = |k: &str, default: f64, max: f64| -> Result<f64, SceneError> {
        match views.get(k) {
            None => Ok(default),
            Some(n) => {
                let v = n.finite_f64()?;
                if !(0.0..=max).contains(&v) {
                    return Err(SceneError::invalid(
                        n.path(),
                        format!("is {v}; expected 0 to {max} degrees"),
                    ));
                }
                Ok(v)
            }
        }
    };
    let jitter = views
        .get("jitter_m")
        .map(|n| n.finite_f64())
        .unwrap_or(Ok(0.0))?
        .abs();
    let nominal = parse_frame(
        &views.require_table("nominal", "{ position, orientation }, the nominal cam_T_M")?,
    )?;
    let truth = Rig {
        camera,
        mic1,
        mic2,
        cam_t_mic1,
        cam_t_mic2,
        ..patterns
    };
    let spec = ViewSpec {
        count: count as usize,
        seed: seed as u64,
        max_tilt_deg: angle("max_tilt_deg", 30.0, 80.0)?,
        max_turn_deg: angle("max_turn_deg", 10.0, 180.0)?,
        jitter_m: jitter,
    };
    Ok(SyntheticRig::from_truth(truth, nominal, &spec))
}

/// Writes a synthetic rig in the format [`parse_synthetic`] reads.
pub fn synthetic_toml(syn: &SyntheticRig) -> String {
    let mut s = String::from("# A synthetic hybrid vision rig with known truth (magswarm calibrate --synthetic --spec).\n# The true calibration, the linked patterns and how the views are drawn. SI units.\n\n");
    let cal = calibration_toml(&syn.truth);
    s += cal.split_once("\n\n").map(|(_, rest)| rest).unwrap_or(&cal);
    let rig = rig_toml(&syn.truth);
    let patterns = rig.split("[sensors]").next().unwrap_or("");
    s += patterns
        .split_once("\n\n")
        .map(|(_, rest)| rest)
        .unwrap_or(patterns);
    let q = quat_of(&syn.nominal);
    let p = syn.nominal.translation;
    let v = &syn.spec;
    let _ = writeln!(
        s,
        "[views]\ncount = {}\nseed = {}\nmax_tilt_deg = {:?}\nmax_turn_deg = {:?}\njitter_m = {:?}\nnominal = {{ position = [{:?}, {:?}, {:?}], orientation = {{ quaternion = [{:?}, {:?}, {:?}, {:?}] }} }}",
        v.count, v.seed, v.max_tilt_deg, v.max_turn_deg, v.jitter_m, p.x, p.y, p.z, q.x, q.y, q.z, q.w
    );
    s
}

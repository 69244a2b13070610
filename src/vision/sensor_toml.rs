//! A sensor's table in the calibration files: `[camera]`, `[mic1]`, `[mic2]` of a synthetic
//! rig's truth and of `calibration.toml` (intrinsics, OpenCV's distortion coefficients and the
//! terms estimated), and `[sensors]` of `rig.toml` (image size and the terms to estimate).
//! docs/vision.md "Distortion models" says which terms suit which optics.

use std::fmt::Write as _;

use super::camera::{Distortion, DistortionTerms, Intrinsics, Sensor};
use super::rig::SensorId;
use crate::io::toml_input::reader::TableNode;
use crate::io::toml_input::SceneError;

/// `distortion = [...]` of a sensor's table, or the sensor's default terms where absent.
fn parse_terms(t: &TableNode, id: SensorId) -> Result<DistortionTerms, SceneError> {
    let Some(n) = t.get("distortion") else {
        return Ok(id.default_distortion());
    };
    DistortionTerms::from_names(n.string_list()?).map_err(|m| SceneError::invalid(n.path(), m))
}

/// An image side, `key` of the table at `path`: whole pixels from 8 to 65536.
fn image_side(t: &TableNode, key: &str, path: &str) -> Result<u32, SceneError> {
    let n = t.require(key, "the image size in pixels")?;
    let v = n.finite_f64()?;
    if v < 8.0 || v.fract() != 0.0 || v > 65536.0 {
        return Err(SceneError::invalid(
            format!("{path}.{key}"),
            format!("is {v}; expected a whole number of pixels from 8 to 65536"),
        ));
    }
    Ok(v as u32)
}

/// A sensor's image size and estimated terms, `sensors.<name>` of `rig.toml` (its other
/// parameters are the calibration's).
pub(super) fn parse_rig_sensor(sensors: &TableNode, id: SensorId) -> Result<Sensor, SceneError> {
    let t = sensors.require_table(id.name(), "{ width, height } in pixels")?;
    t.deny_unknown(&["width", "height", "distortion"])?;
    Ok(Sensor {
        k: Intrinsics {
            fx: 1.0,
            fy: 1.0,
            cx: 0.0,
            cy: 0.0,
        },
        dist: Distortion::default(),
        model: parse_terms(&t, id)?,
        width: image_side(&t, "width", t.path())?,
        height: image_side(&t, "height", t.path())?,
    })
}

const SENSOR_KEYS: [&str; 15] = [
    "width",
    "height",
    "fx",
    "fy",
    "cx",
    "cy",
    "k1",
    "k2",
    "p1",
    "p2",
    "k3",
    "k4",
    "k5",
    "k6",
    "distortion",
];

/// A sensor's full table, `[<name>]`: a synthetic rig's truth or a calibration's result.
/// Distortion coefficients left out are zero.
pub(super) fn parse_sensor(root: &TableNode, id: SensorId) -> Result<Sensor, SceneError> {
    let name = id.name();
    let t = root.require_table(
        name,
        "width, height, fx, fy, cx, cy and the distortion coefficients",
    )?;
    t.deny_unknown(&SENSOR_KEYS)?;
    let num = |k: &str| -> Result<f64, SceneError> { t.require(k, "a number")?.finite_f64() };
    let positive = |k: &str| -> Result<f64, SceneError> {
        t.require(k, "a positive number")?
            .positive_f64("a focal length")
    };
    let c: Vec<f64> = DistortionTerms::NAMES
        .iter()
        .map(|k| t.get(k).map(|n| n.finite_f64()).unwrap_or(Ok(0.0)))
        .collect::<Result<_, _>>()?;
    let s = Sensor {
        k: Intrinsics {
            fx: positive("fx")?,
            fy: positive("fy")?,
            cx: num("cx")?,
            cy: num("cy")?,
        },
        dist: DistortionTerms::ALL.distortion(&c),
        model: parse_terms(&t, id)?,
        width: image_side(&t, "width", name)?,
        height: image_side(&t, "height", name)?,
    };
    Ok(s)
}

/// A synthetic truth whose distortion folds over inside the image is refused: part of such an
/// image is the image of no point, so it can be neither rendered nor fitted. (A calibration's
/// result is not checked: beyond its views a fit may fold, and later scenes still read it.)
pub(super) fn refuse_fold(id: SensorId, s: &Sensor) -> Result<(), SceneError> {
    match s.distortion_fold() {
        None => Ok(()),
        Some(r) => Err(SceneError::invalid(
            format!("{}.k1", id.name()),
            format!(
                "the distortion (k1 to k6) folds over at {r:.3} in normalised coordinates, \
                 inside the image: no point maps to the image beyond it; check the coefficients"
            ),
        )),
    }
}

fn terms_list(m: DistortionTerms) -> String {
    let names: Vec<String> = m.names().iter().map(|n| format!("\"{n}\"")).collect();
    format!("[{}]", names.join(", "))
}

/// A sensor's `[<name>]` table as [`parse_sensor`] reads it. The rational terms are written
/// only where they are estimated or not zero, so that a Brown-Conrady sensor's table stays as
/// it was.
pub(super) fn sensor_section(id: SensorId, se: &Sensor) -> String {
    let (k, d) = (&se.k, &se.dist);
    let mut s = format!(
        "[{}]\nwidth = {}\nheight = {}\nfx = {:?}\nfy = {:?}\ncx = {:?}\ncy = {:?}\n",
        id.name(),
        se.width,
        se.height,
        k.fx,
        k.fy,
        k.cx,
        k.cy
    );
    let c = DistortionTerms::coefficients(d);
    for (i, (n, v)) in DistortionTerms::NAMES.iter().zip(c).enumerate() {
        if i < 5 || v != 0.0 || se.model.has(i) {
            let _ = writeln!(s, "{n} = {v:?}");
        }
    }
    let _ = writeln!(s, "distortion = {}\n", terms_list(se.model));
    s
}

/// A sensor's line of `rig.toml`'s `[sensors]`.
pub(super) fn rig_sensor_line(id: SensorId, se: &Sensor) -> String {
    format!(
        "{} = {{ width = {}, height = {}, distortion = {} }}\n",
        id.name(),
        se.width,
        se.height,
        terms_list(se.model)
    )
}

//! Magnets from Python: the checks a scene's `[[actuator.magnet]]` gets (src/scene/actuator.rs),
//! on the numbers of a `magswarm.Cuboid` or a converted magpylib magnet.
//!
//! The Python layer packs each magnet as 13 float64s: dimension (3, m), polarization (3, T,
//! the magnet's local frame), position (3, m), orientation quaternion local -> parent
//! `[x, y, z, w]` (scipy's scalar-last order, the scene files' order).

use glam::DVec3;
use magswarm::physics::{Actuator, CuboidMagnet};
use magswarm::scene::actuator::{check_magnet_values, unit_quaternion, MagnetFinding};
use numpy::PyReadonlyArray2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// One magnet, checked; `what` names it in messages (`Cuboid`, `sources[2]`). Returns the
/// magnet and the warnings a scene would print for it: the limits are the scene reader's own
/// ([`check_magnet_values`], [`unit_quaternion`]), plus finiteness, which TOML numbers get
/// from the reader.
pub fn magnet(row: &[f64], what: &str) -> Result<(CuboidMagnet, Vec<String>), String> {
    let v3 = |k: usize| DVec3::new(row[k], row[k + 1], row[k + 2]);
    let (dimension, polarization, position) = (v3(0), v3(3), v3(6));
    for (name, v) in [
        ("dimension", dimension),
        ("polarization", polarization),
        ("position", position),
    ] {
        if !v.is_finite() {
            return Err(format!(
                "{what}: {name} = {:?} is not finite; give three finite numbers",
                v.to_array()
            ));
        }
    }
    let say = |f: MagnetFinding| format!("{what}: {} {}", f.field, f.message);
    let found = check_magnet_values(dimension, polarization, position).map_err(say)?;
    let (orientation, warning) =
        unit_quaternion([row[9], row[10], row[11], row[12]]).map_err(say)?;
    let warnings = found.into_iter().chain(warning).map(say).collect();
    Ok((
        CuboidMagnet {
            dimension,
            polarization,
            position,
            orientation,
        },
        warnings,
    ))
}

/// Checks one magnet's numbers (13 float64s, see the module's doc) and returns the unit
/// quaternion it will use and the warnings to show; raises `ValueError` naming the bad value.
#[pyfunction]
#[pyo3(signature = (row, what = "Cuboid"))]
pub fn check_magnet(row: Vec<f64>, what: &str) -> PyResult<([f64; 4], Vec<String>)> {
    if row.len() != 13 {
        return Err(PyValueError::new_err(format!(
            "{what}: expected 13 numbers (dimension, polarization, position, quaternion), got {}",
            row.len()
        )));
    }
    let (m, warnings) = magnet(&row, what).map_err(PyValueError::new_err)?;
    Ok((m.orientation.to_array(), warnings))
}

/// The actuator of an `(m, 13)` array of magnets (the Python layer's packing), checked.
pub fn actuator(a: &PyReadonlyArray2<'_, f64>) -> PyResult<Actuator> {
    let flat = crate::arrays::rows(a, 13, "sources")?;
    if flat.is_empty() {
        return Err(PyValueError::new_err(
            "no magnets: give a magswarm.Cuboid, a magswarm.Actuator, a Scene, a magpylib \
             Cuboid or Collection, or a list of these",
        ));
    }
    let magnets = flat
        .chunks_exact(13)
        .enumerate()
        .map(|(i, row)| magnet(row, &format!("sources[{i}]")).map(|(m, _)| m))
        .collect::<Result<Vec<_>, _>>()
        .map_err(PyValueError::new_err)?;
    Ok(Actuator { magnets })
}

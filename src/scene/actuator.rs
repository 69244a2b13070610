//! The `[actuator]` section: `[[actuator.magnet]]` entries in magpylib's conventions.
//!
//! ```toml
//! [[actuator.magnet]]
//! dimension = [0.02, 0.02, 0.01]           # full edge lengths, m
//! polarization = [0.0, 0.0, 1.3]           # J = mu0 M, tesla, in the magnet's local frame
//! position = [0.0179, 0.0, 0.0]            # centre, m (optional, default the origin)
//! orientation = { axis = [0.0, 1.0, 0.0], angle_deg = -74.8 }   # local -> actuator; optional
//! # or: orientation = { quaternion = [x, y, z, w] }
//! ```

use glam::{DQuat, DVec3};

use super::reader::TableNode;
use super::SceneError;
use crate::physics::{Actuator, CuboidMagnet};

pub(crate) use crate::io::toml_input::orientation::parse_orientation;
pub use crate::io::toml_input::orientation::{unit_quaternion, MagnetFinding};

/// Parses `[actuator]`, appending warnings (overlapping magnets, normalised quaternions).
pub(crate) fn parse_actuator(
    node: &TableNode,
    warnings: &mut Vec<String>,
) -> Result<Actuator, SceneError> {
    node.deny_unknown(&["magnet"])?;
    let magnets_node = node.require("magnet", "at least one `[[actuator.magnet]]` entry")?;
    let tables = magnets_node.tables()?;
    if tables.is_empty() {
        return Err(SceneError::invalid(
            magnets_node.path(),
            "is empty; expected at least one `[[actuator.magnet]]` entry",
        ));
    }
    let magnets = tables
        .iter()
        .map(|t| parse_magnet(t, warnings))
        .collect::<Result<Vec<_>, _>>()?;
    let actuator = Actuator { magnets };
    for (i, j) in actuator.overlapping_pairs() {
        warnings.push(format!(
            "actuator.magnet[{i}] and actuator.magnet[{j}] overlap; their fields are superposed \
             as if each were whole"
        ));
    }
    Ok(actuator)
}

/// The largest polarization accepted, T: a hundred times the physical range, far below
/// where B or the Jacobian could overflow (a 1e300 T magnet was accepted silently before and
/// every result was reported as an "edge" NaN).
pub const MAX_POLARIZATION_T: f64 = 100.0;

/// Above this polarization a scene gets a warning, T.
pub const WARN_POLARIZATION_T: f64 = 2.0;

/// The largest edge length or coordinate accepted, m.
pub const MAX_LENGTH_M: f64 = 1e6;

/// The limits every magnet obeys wherever it comes from (a scene file, the Python package):
/// positive edges of at most [`MAX_LENGTH_M`], |J| at most [`MAX_POLARIZATION_T`] (a warning
/// above [`WARN_POLARIZATION_T`]), a position within [`MAX_LENGTH_M`] of the origin. Returns
/// the warnings, or the first value that breaks a limit.
pub fn check_magnet_values(
    dimension: DVec3,
    polarization: DVec3,
    position: DVec3,
) -> Result<Vec<MagnetFinding>, MagnetFinding> {
    for (i, d) in dimension.to_array().iter().enumerate() {
        if d.is_nan() || *d <= 0.0 {
            return Err(MagnetFinding::new(
                format!("dimension[{i}]"),
                format!("is {d}; a magnet's edge length must be positive (metres)"),
            ));
        }
        if *d > MAX_LENGTH_M {
            return Err(MagnetFinding::new(
                format!("dimension[{i}]"),
                format!("is {d} m; at most {MAX_LENGTH_M} m (a larger value overflows the field's arithmetic)"),
            ));
        }
    }
    let j = polarization.length();
    if j.is_nan() || j > MAX_POLARIZATION_T {
        return Err(MagnetFinding::new(
            "polarization",
            format!(
                "has magnitude {j:e} T; at most {MAX_POLARIZATION_T} T (NdFeB, the strongest \
                 permanent magnet, reaches about 1.5 T; beyond, the results overflow)"
            ),
        ));
    }
    let mut warnings = Vec::new();
    if j > WARN_POLARIZATION_T {
        warnings.push(MagnetFinding::new(
            "polarization",
            format!("has magnitude {j} T, above the ~1.5 T of the strongest permanent magnets"),
        ));
    }
    if !position.is_finite() || position.abs().max_element() > MAX_LENGTH_M {
        return Err(MagnetFinding::new(
            "position",
            format!(
                "is {:?}; coordinates must lie within {MAX_LENGTH_M} m of the origin",
                position.to_array()
            ),
        ));
    }
    Ok(warnings)
}

fn parse_magnet(t: &TableNode, warnings: &mut Vec<String>) -> Result<CuboidMagnet, SceneError> {
    parse_magnet_with(t, warnings, &[])
}

/// A magnet table that may hold the keys `extra` besides the magnet's own (read by the
/// caller).
pub(crate) fn parse_magnet_with(
    t: &TableNode,
    warnings: &mut Vec<String>,
    extra: &[&str],
) -> Result<CuboidMagnet, SceneError> {
    let mut allowed = vec!["dimension", "polarization", "position", "orientation"];
    allowed.extend_from_slice(extra);
    t.deny_unknown(&allowed)?;
    let dim_node = t.require("dimension", "[a, b, c], the full edge lengths in metres")?;
    let dimension = dim_node.vec3()?;
    let pol_node = t.require(
        "polarization",
        "[Jx, Jy, Jz] in tesla, in the magnet's frame",
    )?;
    let polarization = pol_node.vec3()?;
    let pos_node = t.get("position");
    let position = match &pos_node {
        Some(n) => n.vec3()?,
        None => DVec3::ZERO,
    };
    // The value a finding names, as a key path of this table.
    let key = |f: &MagnetFinding| match f.field.strip_prefix("dimension") {
        Some(index) => format!("{}{index}", dim_node.path()),
        None if f.field == "polarization" => pol_node.path().to_string(),
        None => pos_node.as_ref().map_or_else(
            || format!("{}.position", t.path()),
            |n| n.path().to_string(),
        ),
    };
    let found = check_magnet_values(dimension, polarization, position)
        .map_err(|f| SceneError::invalid(key(&f), f.message.clone()))?;
    warnings.extend(found.iter().map(|f| format!("{} {}", key(f), f.message)));
    let orientation = match t.get("orientation") {
        Some(n) => parse_orientation(&n, warnings)?,
        None => DQuat::IDENTITY,
    };
    Ok(CuboidMagnet {
        dimension,
        polarization,
        position,
        orientation,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> DVec3 {
        DVec3::new(x, y, z)
    }

    #[test]
    fn magnet_limits_name_the_first_bad_value() {
        let ok = check_magnet_values(v(0.02, 0.02, 0.01), v(0.0, 0.0, 1.3), DVec3::ZERO);
        assert_eq!(ok, Ok(vec![]));
        let e = check_magnet_values(v(0.02, f64::NAN, 0.01), v(0.0, 0.0, 1.3), DVec3::ZERO);
        assert_eq!(e.unwrap_err().field, "dimension[1]");
        let e = check_magnet_values(v(0.02, 0.02, -1.0), v(0.0, 0.0, 1.3), DVec3::ZERO);
        assert!(e.unwrap_err().message.contains("must be positive"));
        let e = check_magnet_values(v(0.02, 0.02, 0.01), v(0.0, 0.0, 101.0), DVec3::ZERO);
        assert_eq!(e.unwrap_err().field, "polarization");
        let e = check_magnet_values(v(0.02, 0.02, 0.01), v(0.0, 0.0, 1.0), v(0.0, 2e6, 0.0));
        assert_eq!(e.unwrap_err().field, "position");
        let w = check_magnet_values(v(0.02, 0.02, 0.01), v(0.0, 0.0, 3.0), DVec3::ZERO).unwrap();
        assert_eq!(w.len(), 1);
        assert!(w[0].message.contains("above the ~1.5 T"), "{:?}", w);
    }

    #[test]
    fn quaternions_are_made_unit_with_a_warning_when_far_from_it() {
        let (q, w) = unit_quaternion([0.0, 0.0, 0.0, 1.0]).unwrap();
        assert_eq!((q, w), (DQuat::IDENTITY, None));
        let (q, w) = unit_quaternion([0.0, 0.0, 0.0, 2.0]).unwrap();
        assert!((q.length() - 1.0).abs() < 1e-15 && w.is_some());
        assert!(unit_quaternion([0.0; 4]).is_err());
        assert!(unit_quaternion([f64::NAN, 0.0, 0.0, 1.0]).is_err());
    }
}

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

use super::error::SceneError;
use super::reader::{Node, TableNode};
use crate::physics::{Actuator, CuboidMagnet};

/// Quaternions whose norm differs from 1 by more than this are normalised with a warning.
const QUATERNION_WARN_TOLERANCE: f64 = 1e-6;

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
    for (i, d) in dimension.to_array().iter().enumerate() {
        if *d <= 0.0 {
            return Err(SceneError::invalid(
                format!("{}[{i}]", dim_node.path()),
                format!("is {d}; a magnet's edge length must be positive (metres)"),
            ));
        }
    }
    for (i, d) in dimension.to_array().iter().enumerate() {
        if *d > MAX_LENGTH_M {
            return Err(SceneError::invalid(
                format!("{}[{i}]", dim_node.path()),
                format!("is {d} m; at most {MAX_LENGTH_M} m (a larger value overflows the field's arithmetic)"),
            ));
        }
    }
    let pol_node = t.require(
        "polarization",
        "[Jx, Jy, Jz] in tesla, in the magnet's frame",
    )?;
    let polarization = pol_node.vec3()?;
    let j = polarization.length();
    if j > MAX_POLARIZATION_T {
        return Err(SceneError::invalid(
            pol_node.path(),
            format!(
                "has magnitude {j:e} T; at most {MAX_POLARIZATION_T} T (NdFeB, the strongest \
                 permanent magnet, reaches about 1.5 T; beyond, the results overflow)"
            ),
        ));
    }
    if j > WARN_POLARIZATION_T {
        warnings.push(format!(
            "{} has magnitude {j} T, above the ~1.5 T of the strongest permanent magnets",
            pol_node.path()
        ));
    }
    let position = match t.get("position") {
        Some(n) => {
            let p = n.vec3()?;
            if p.abs().max_element() > MAX_LENGTH_M {
                return Err(SceneError::invalid(
                    n.path(),
                    format!(
                        "is {:?}; coordinates must lie within {MAX_LENGTH_M} m of the origin",
                        p.to_array()
                    ),
                ));
            }
            p
        }
        None => DVec3::ZERO,
    };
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

/// `{ axis = [..], angle_deg = .. }` or `{ quaternion = [x, y, z, w] }`, local -> parent.
pub(crate) fn parse_orientation(
    node: &Node,
    warnings: &mut Vec<String>,
) -> Result<DQuat, SceneError> {
    let t = node.table()?;
    t.deny_unknown(&["axis", "angle_deg", "quaternion"])?;
    let has_axis = t.has("axis") || t.has("angle_deg");
    match (has_axis, t.get("quaternion")) {
        (true, Some(_)) => Err(SceneError::invalid(
            t.path(),
            "give either `axis` with `angle_deg`, or `quaternion`, not both",
        )),
        (false, None) => Err(SceneError::invalid(
            t.path(),
            "is empty; expected `{ axis = [x, y, z], angle_deg = a }` or `{ quaternion = [x, y, z, w] }`",
        )),
        (false, Some(qn)) => {
            let q = qn.finite_array(4)?;
            let quat = DQuat::from_xyzw(q[0], q[1], q[2], q[3]);
            let norm = quat.length();
            if !norm.is_finite() || norm <= 1e-9 {
                return Err(SceneError::invalid(
                    qn.path(),
                    format!("is {q:?} with norm {norm}; a rotation quaternion [x, y, z, w] must have a non-zero norm"),
                ));
            }
            if (norm - 1.0).abs() > QUATERNION_WARN_TOLERANCE {
                warnings.push(format!(
                    "{} has norm {norm}; it was normalised to a unit quaternion",
                    qn.path()
                ));
            }
            Ok(quat / norm)
        }
        (true, None) => {
            let axis_node = t.require("axis", "the rotation axis [x, y, z]")?;
            let axis = axis_node.vec3()?;
            let angle = t
                .require("angle_deg", "the rotation angle in degrees")?
                .finite_f64()?;
            let len = axis.length();
            if len <= 0.0 {
                return Err(SceneError::invalid(
                    axis_node.path(),
                    format!("is {:?}; a rotation axis must have non-zero length", axis.to_array()),
                ));
            }
            Ok(DQuat::from_axis_angle(axis / len, angle.to_radians()))
        }
    }
}

//! Orientations in input files, local -> parent: `{ axis, angle_deg }` or `{ quaternion }`,
//! and the unit quaternion rule that scene files and the Python package share.

use glam::DQuat;

use super::reader::Node;
use super::SceneError;

/// A quaternion whose norm is off by more than this is normalised with a warning.
const QUATERNION_WARN_TOLERANCE: f64 = 1e-6;

/// A finding about one value of a magnet: `field` is the value's name within the magnet
/// (`dimension[1]`, `polarization`, `position`, `quaternion`), `message` says what is wrong and
/// reads after the value's full name (`is -0.01; a magnet's edge length must be positive ...`).
#[derive(Debug, Clone, PartialEq)]
pub struct MagnetFinding {
    /// The value, relative to the magnet.
    pub field: String,
    /// What is wrong, to follow the value's name.
    pub message: String,
}

impl MagnetFinding {
    pub(crate) fn new(field: impl Into<String>, message: String) -> Self {
        Self {
            field: field.into(),
            message,
        }
    }
}

/// A rotation quaternion `[x, y, z, w]` made unit, with a warning when its norm was off by
/// more than 1e-6; an error for a zero or non-finite norm.
pub fn unit_quaternion(q: [f64; 4]) -> Result<(DQuat, Option<MagnetFinding>), MagnetFinding> {
    let quat = DQuat::from_xyzw(q[0], q[1], q[2], q[3]);
    let norm = quat.length();
    if !norm.is_finite() || norm <= 1e-9 {
        return Err(MagnetFinding::new(
            "quaternion",
            format!(
                "is {q:?} with norm {norm}; a rotation quaternion [x, y, z, w] must have a non-zero norm"
            ),
        ));
    }
    let warning = ((norm - 1.0).abs() > QUATERNION_WARN_TOLERANCE).then(|| {
        MagnetFinding::new(
            "quaternion",
            format!("has norm {norm}; it was normalised to a unit quaternion"),
        )
    });
    Ok((quat / norm, warning))
}

/// `{ axis = [..], angle_deg = .. }` or `{ quaternion = [x, y, z, w] }`, local -> parent.
pub fn parse_orientation(node: &Node, warnings: &mut Vec<String>) -> Result<DQuat, SceneError> {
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
            let (quat, warning) = unit_quaternion([q[0], q[1], q[2], q[3]])
                .map_err(|f| SceneError::invalid(qn.path(), f.message))?;
            warnings.extend(warning.map(|f| format!("{} {}", qn.path(), f.message)));
            Ok(quat)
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

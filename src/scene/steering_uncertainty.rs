//! `[steering.uncertainty]`: the standard deviations of each world's truth about the scene's
//! values, and the success tolerance of an ensemble. docs/steering.md, "Ensembles".
//!
//! ```toml
//! [steering.uncertainty]
//! viscosity = 0.1                 # relative
//! ms = 0.05                       # relative
//! radius = 0.02                   # relative
//! mounting_translation = 50e-6    # m per axis, eff_T_act
//! mounting_rotation_deg = 0.1     # per axis
//! calibration_translation = 20e-6 # m per axis, cam_T_mic
//! calibration_rotation_deg = 0.01 # per axis
//! success_tolerance = 100e-6      # m: path error p95 within it, and the path finished
//! ```

use super::reader::TableNode;
use super::steering::{non_negative, opt_f64, positive};
use super::SceneError;
use crate::steer::spec::Uncertainty;

/// The default success tolerance, m.
const SUCCESS_TOLERANCE: f64 = 100e-6;

/// `[steering.uncertainty]`, if the scene has one.
pub(super) fn parse_uncertainty(st: &TableNode) -> Result<Option<Uncertainty>, SceneError> {
    let Some(t) = st.subtable("uncertainty")? else {
        return Ok(None);
    };
    t.deny_unknown(&[
        "viscosity",
        "ms",
        "radius",
        "mounting_translation",
        "mounting_rotation_deg",
        "calibration_translation",
        "calibration_rotation_deg",
        "success_tolerance",
    ])?;
    let sd = |k: &str| opt_f64(&t, k, 0.0, non_negative);
    Ok(Some(Uncertainty {
        viscosity: sd("viscosity")?,
        ms: sd("ms")?,
        radius: sd("radius")?,
        mounting_translation: sd("mounting_translation")?,
        mounting_rotation: sd("mounting_rotation_deg")?.to_radians(),
        calibration_translation: sd("calibration_translation")?,
        calibration_rotation: sd("calibration_rotation_deg")?.to_radians(),
        success_tolerance: opt_f64(&t, "success_tolerance", SUCCESS_TOLERANCE, positive)?,
    }))
}

//! The controller keys of `[steering]`: `control`, `law` and each law's settings
//! (`tolerance`, `arrive`, `margin`, `kp`, `ki`, `max_correction`, `speed` and
//! `[steering.track]`), validated with errors that name the key. docs/steering.md.
//!
//! ```toml
//! [steering]
//! control = "closed_loop"
//! law = "track"                  # "paper", "lead" or "track"
//! speed = 4e-4                   # track: the reference's speed along the path, m/s
//! tolerance = 20e-6              # track: the start and the end are reached within it, m
//! [steering.track]               # optional: kp (1/s), ki (1/s^2), max_correction (m/s),
//! kp = 2.0                       #  feedforward (true: the model's offset; false: the point
//! feedforward = true             #  on the reference, the robot lags)
//! ```

use super::reader::TableNode;
use super::steering::{non_negative, opt_f64, positive};
use super::SceneError;
use crate::steer::motion::MotionLimits;
use crate::steer::spec::{
    Control, Law, TrackParams, LEAD_KI, LEAD_KP, LEAD_MAX_CORRECTION, PAPER_TOLERANCE,
    TRACK_TOLERANCE,
};

/// `control` and its law from `[steering]`, with the arm `motion` (the tracking law's speed
/// must be within the arm's).
pub(super) fn parse_control(st: &TableNode, motion: &MotionLimits) -> Result<Control, SceneError> {
    let kind = match st.get("control") {
        Some(n) => n.string()?.to_string(),
        None => "open_loop".into(),
    };
    let law_name = st
        .get("law")
        .map(|n| n.string().map(str::to_string))
        .transpose()?;
    if st.get("speed").is_some() && law_name.as_deref() != Some("track") {
        return Err(SceneError::invalid(
            "steering.speed",
            "applies to law = \"track\" only; set steering.law = \"track\" or remove it",
        ));
    }
    match kind.as_str() {
        "open_loop" => Ok(Control::OpenLoop {
            arrive: opt_f64(st, "arrive", 20e-6, positive)?,
            margin: opt_f64(st, "margin", 0.2, non_negative)?,
            track: match law_name.as_deref() {
                None => None,
                Some("track") => Some(parse_track(st, motion)?),
                Some(other) => {
                    return Err(SceneError::invalid(
                        "steering.law",
                        format!(
                            "is \"{other}\"; an open loop takes no law or \"track\" (the \
                             others watch the robot: control = \"closed_loop\")"
                        ),
                    ))
                }
            },
        }),
        "closed_loop" => {
            let law = match law_name.as_deref() {
                None | Some("paper") => Law::Paper,
                Some("lead") => Law::Lead {
                    kp: opt_f64(st, "kp", LEAD_KP, non_negative)?,
                    ki: opt_f64(st, "ki", LEAD_KI, non_negative)?,
                    max_correction: opt_f64(st, "max_correction", LEAD_MAX_CORRECTION, positive)?,
                },
                Some("track") => Law::Track(parse_track(st, motion)?),
                Some(other) => {
                    return Err(SceneError::invalid(
                        "steering.law",
                        format!("is \"{other}\"; expected \"paper\", \"lead\" or \"track\""),
                    ))
                }
            };
            let default = match law {
                Law::Track(_) => TRACK_TOLERANCE,
                _ => PAPER_TOLERANCE,
            };
            Ok(Control::ClosedLoop {
                tolerance: opt_f64(st, "tolerance", default, positive)?,
                law,
            })
        }
        other => Err(SceneError::invalid(
            "steering.control",
            format!("is \"{other}\"; expected \"open_loop\" or \"closed_loop\""),
        )),
    }
}

/// The tracking law's `speed` and `[steering.track]`.
fn parse_track(st: &TableNode, motion: &MotionLimits) -> Result<TrackParams, SceneError> {
    for key in ["kp", "ki", "max_correction"] {
        if st.get(key).is_some() {
            return Err(SceneError::invalid(
                format!("steering.{key}"),
                format!(
                    "is a setting of law = \"lead\"; the tracking law's is steering.track.{key} \
                     (in other units: docs/steering.md)"
                ),
            ));
        }
    }
    let Some(node) = st.get("speed") else {
        return Err(SceneError::invalid(
            "steering.speed",
            "missing; law = \"track\" needs the reference's speed along the path, m/s \
             (e.g. speed = 4e-4)",
        ));
    };
    let speed = positive(&node)?;
    if speed > motion.speed {
        return Err(SceneError::invalid(
            "steering.speed",
            format!(
                "is {speed} m/s, faster than the arm's steering.motion.speed = {} m/s; the \
                 convergence point moves with the arm",
                motion.speed
            ),
        ));
    }
    let mut p = TrackParams::with_speed(speed);
    if let Some(t) = st.subtable("track")? {
        t.deny_unknown(&["kp", "ki", "max_correction", "feedforward"])?;
        p.kp = opt_f64(&t, "kp", p.kp, non_negative)?;
        p.ki = opt_f64(&t, "ki", p.ki, non_negative)?;
        p.max_correction = t.get("max_correction").map(|n| positive(&n)).transpose()?;
        if let Some(n) = t.get("feedforward") {
            p.feedforward = n.boolean()?;
        }
    }
    Ok(p)
}

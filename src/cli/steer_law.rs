//! `steer --law` and `--speed`: the controller's law of a run instead of the scene's, so that
//! one scene compares the paper's rule, the lead law and the tracking law
//! (docs/steering.md, "Every scene under each law").

use anyhow::bail;

use magswarm::steer::spec::{
    Control, Law, SteerSpec, TrackParams, PAPER_TOLERANCE, TRACK_TOLERANCE,
};

/// Applies `--law` and `--speed` to `spec`. `paper` and `lead` apply to closed loops; `track`
/// to both (an open loop then plans the tracking law's effector trajectory), with `--speed`
/// or the scene's `steering.speed`.
pub fn apply_law(
    spec: &mut SteerSpec,
    law: Option<&str>,
    speed: Option<f64>,
) -> anyhow::Result<()> {
    if let Some(v) = speed {
        if law != Some("track") {
            bail!("--speed sets the tracking law's speed: give it with --law track");
        }
        if !(v.is_finite() && v > 0.0) {
            bail!("--speed must be a positive number of m/s, got {v}");
        }
        if v > spec.motion.speed {
            bail!(
                "--speed {v} m/s is faster than the arm's steering.motion.speed = {} m/s",
                spec.motion.speed
            );
        }
    }
    let Some(l) = law else {
        return Ok(());
    };
    let track = match (speed, spec.control.track()) {
        (Some(v), Some(p)) => Some(TrackParams { speed: v, ..p }),
        (Some(v), None) => Some(TrackParams::with_speed(v)),
        (None, p) => p,
    };
    spec.control = match (l, spec.control) {
        ("track", Control::OpenLoop { arrive, margin, .. }) => {
            let Some(p) = track else {
                bail!(
                    "--law track needs a speed: give --speed (m/s) or the scene's steering.speed"
                );
            };
            Control::OpenLoop {
                arrive,
                margin,
                track: Some(p),
            }
        }
        ("track", Control::ClosedLoop { law, .. }) => {
            let Some(p) = track else {
                bail!(
                    "--law track needs a speed: give --speed (m/s) or the scene's steering.speed"
                );
            };
            // The tracking law's own tolerance unless the scene set it for this law.
            let tolerance = match law {
                Law::Track(_) => spec.control.tolerance(),
                _ => TRACK_TOLERANCE,
            };
            Control::ClosedLoop {
                tolerance,
                law: Law::Track(p),
            }
        }
        (_, Control::OpenLoop { .. }) => {
            bail!("--law {l} applies to closed-loop scenes (steering.control = \"closed_loop\"); an open loop takes --law track")
        }
        ("paper", Control::ClosedLoop { law, tolerance }) => Control::ClosedLoop {
            tolerance: paper_tolerance(law, tolerance),
            law: Law::Paper,
        },
        ("lead", Control::ClosedLoop { law, tolerance }) => Control::ClosedLoop {
            tolerance: paper_tolerance(law, tolerance),
            law: match law {
                l @ Law::Lead { .. } => l,
                _ => Law::LEAD,
            },
        },
        (other, _) => bail!("--law must be paper, lead or track, got `{other}`"),
    };
    Ok(())
}

/// The paper's 200 um when a tracking scene is run under the paper's or the lead law (its
/// 20 um would be a far stricter rule than the paper's), else the scene's.
fn paper_tolerance(law: Law, tolerance: f64) -> f64 {
    match law {
        Law::Track(_) => PAPER_TOLERANCE,
        _ => tolerance,
    }
}

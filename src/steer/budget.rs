//! A steering run bounded before it starts: its latest end from what drives it (a replay's
//! duration, the open-loop plan's longest possible end, `steering.max_time`), the steps,
//! frames, memory and disk that follow, and the refusals of a run that would not fit
//! (docs/steering.md, "Bounds of a run"). Nothing here simulates: the bound is known before
//! the planner or any world runs.

use super::spec::{Control, SteerSpec};
use super::world::{GoalEvent, PathFrame, World};

/// At most this many steps per world: the swarm's noise is keyed by a 32-bit step index,
/// as for `magswarm swarm`.
pub const MAX_STEPS: u64 = u32::MAX as u64;

/// Bytes of `path.csv` per recorded frame (six vectors of three `{:e}` numbers and the time;
/// 330-420 bytes measured on the steering scenes, rounded up).
const PATH_CSV_ROW: u64 = 480;
/// Bytes of `errors.csv` per goal event (about 40 measured).
const ERRORS_CSV_ROW: u64 = 64;

/// What a run may cost, at most.
#[derive(Debug, Clone, PartialEq)]
pub struct SteerBudget {
    /// The latest end of every world, s.
    pub end_s: f64,
    /// What sets it, for messages: a flag or a scene key.
    pub end_from: String,
    /// Steps per world at most.
    pub steps: u64,
    /// Frames of one recorded world at most.
    pub frames: u64,
    /// Bytes held in memory at most.
    pub memory: u64,
    /// Bytes written at most.
    pub disk: u64,
}

/// The latest end of a run and what sets it: a replay's `duration`, else the open-loop
/// plan's longest end (every goal reached at the planner's `goal_timeout`, plus `margin` of
/// it, then `hold`: [`super::run::SteerSetup::plan`] cannot go past it), else
/// `steering.max_time`; never past `max_time`.
pub fn latest_end(spec: &SteerSpec, replay: Option<(f64, &str)>) -> (f64, String) {
    let max = if spec.max_time_is_default {
        (
            spec.max_time,
            "steering.max_time (not set: its default, goals x steering.goal_timeout + \
             steering.hold + 10 x the path's length over steering.motion.speed)"
                .to_string(),
        )
    } else {
        (spec.max_time, "steering.max_time".to_string())
    };
    let driver = match (replay, spec.control) {
        (Some((d, from)), _) => Some((d, from.to_string())),
        (None, Control::OpenLoop { margin, .. }) => Some((
            spec.goals.len() as f64 * spec.goal_timeout * (1.0 + margin) + spec.hold,
            "the open-loop plan (goals x steering.goal_timeout x (1 + steering.margin) + \
             steering.hold)"
                .to_string(),
        )),
        (None, Control::ClosedLoop { .. }) => None,
    };
    match driver {
        Some(d) if d.0 <= max.0 => d,
        _ => max,
    }
}

/// The bound of `worlds` worlds of `spec` at time step `dt`, the first `recorded` keeping a
/// frame every `record_every` steps; `replay` is a replay's duration and what set it.
pub fn estimate(
    spec: &SteerSpec,
    dt: f64,
    (worlds, recorded, record_every): (usize, usize, u64),
    replay: Option<(f64, &str)>,
) -> SteerBudget {
    let (end_s, end_from) = latest_end(spec, replay);
    // f64 first: an end of 1e300 s saturates instead of wrapping.
    let steps_f = (end_s / dt).ceil() + 1.0;
    let steps = if steps_f >= u64::MAX as f64 {
        u64::MAX
    } else {
        steps_f as u64
    };
    let frames = steps / record_every.max(1) + 2;
    let (w, r) = (worlds as u64, recorded as u64);
    let goals = spec.goals.len() as u64 + 1;
    let frame = std::mem::size_of::<PathFrame>() as u64 + PATH_CSV_ROW;
    // A recorded world keeps its frames and every step's path error (for the exact 95th
    // percentile); every world its goal events and their errors.csv rows.
    let per_recorded = frames
        .saturating_mul(frame)
        .saturating_add(steps.saturating_mul(8));
    let per_world = std::mem::size_of::<World>() as u64
        + goals * (std::mem::size_of::<GoalEvent>() as u64 + ERRORS_CSV_ROW)
        + 64;
    SteerBudget {
        end_s,
        end_from,
        steps,
        frames,
        memory: r
            .saturating_mul(per_recorded)
            .saturating_add(w.saturating_mul(per_world)),
        disk: r
            .saturating_mul(frames.saturating_mul(PATH_CSV_ROW))
            .saturating_add(w.saturating_mul(goals * ERRORS_CSV_ROW)),
    }
}

impl SteerBudget {
    /// Refuses a run longer than [`MAX_STEPS`] steps, naming what set its end.
    pub fn check_steps(&self, dt: f64) -> Result<(), String> {
        if self.steps <= MAX_STEPS {
            return Ok(());
        }
        Err(format!(
            "{} sets the run's latest end at {:e} s, {:.3e} steps of simulation.dt = {dt} s; at \
             most {MAX_STEPS} steps per run: shorten it (or set a smaller steering.max_time)",
            self.end_from, self.end_s, self.steps as f64
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The estimate grows with what drives it and saturates instead of wrapping.
    #[test]
    fn the_bound_follows_the_driver_and_never_wraps() {
        let scene = crate::scene::Scene::load(Some(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenes/steer_fig18_closed_loop.toml"
        ))))
        .unwrap();
        let mut spec = scene.steering_spec().unwrap();
        let dt = 1e-3;
        let base = estimate(&spec, dt, (1, 1, 10), None);
        assert_eq!(base.end_s, spec.max_time);
        assert!(base.steps as f64 >= spec.max_time / dt);
        let replay = estimate(&spec, dt, (1, 1, 10), Some((2.0, "--duration")));
        assert_eq!(
            (replay.end_s, replay.end_from.as_str()),
            (2.0, "--duration")
        );
        assert!(replay.check_steps(dt).is_ok());
        let huge = estimate(&spec, dt, (10, 10, 10), Some((1e300, "--duration")));
        assert_eq!(huge.end_s, spec.max_time, "never past max_time");
        spec.max_time = 1e300;
        let huge = estimate(&spec, dt, (10, 10, 10), Some((1e300, "--duration")));
        assert_eq!(huge.steps, u64::MAX);
        assert_eq!(huge.memory, u64::MAX);
        let e = huge.check_steps(dt).unwrap_err();
        assert!(e.starts_with("--duration sets"), "{e}");
        // Ten times the worlds hold about ten times the memory.
        let one = estimate(&spec, dt, (1000, 0, 10), Some((1.0, "x")));
        let ten = estimate(&spec, dt, (10_000, 0, 10), Some((1.0, "x")));
        assert_eq!(ten.memory, 10 * one.memory);
    }
}

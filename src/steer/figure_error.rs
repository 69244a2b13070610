//! The bottom panel of `steer.png`: the distance from the robot to the planned path against
//! time, for world 0 and, over several recorded worlds (an ensemble), their median and the
//! band from the 5th to the 95th percentile. docs/steering.md, "Figures".

use glam::DVec3;

use super::path::distance_to_polyline;
use super::world::WorldRecord;
use crate::plot::{Line, Panel, Swatch};

const WORLD0: [u8; 3] = [230, 40, 40];
const MEDIAN: [u8; 3] = [30, 30, 30];
const BAND: [u8; 3] = [150, 150, 220];

/// The `q` quantile of `v` (sorted in place), linear between order statistics.
fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    crate::swarm::run::quantile(v, q).unwrap_or(f64::NAN)
}

/// The path-error panel of `records` (recorded worlds, frames at the same times) against the
/// polyline of `goals`, in micrometres against seconds, `width` px wide.
pub fn path_error_panel(goals: &[DVec3], records: &[WorldRecord], width: u32) -> Panel {
    let error_um =
        |r: &WorldRecord, k: usize| distance_to_polyline(goals, r.frames[k].robot_m) * 1e6;
    // The path error counts from when the first goal is left (before, the robot is brought
    // onto the start: docs/steering.md).
    let counted = |r: &WorldRecord, k: usize| {
        r.goals
            .first()
            .is_some_and(|g| r.frames[k].t >= g.t && g.goal == 0)
    };
    let curve = |r: &WorldRecord| -> Vec<[f64; 2]> {
        (0..r.frames.len())
            .filter(|&k| counted(r, k))
            .map(|k| [r.frames[k].t, error_um(r, k)])
            .collect()
    };
    let mut lines = Vec::new();
    let longest = records.iter().map(|r| r.frames.len()).max().unwrap_or(0);
    if records.len() > 1 {
        let (mut lo, mut mid, mut hi) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..longest {
            let mut at: Vec<f64> = records
                .iter()
                .filter(|r| k < r.frames.len() && counted(r, k))
                .map(|r| error_um(r, k))
                .collect();
            if at.is_empty() {
                continue;
            }
            let t = records
                .iter()
                .find(|r| k < r.frames.len())
                .map_or(0.0, |r| r.frames[k].t);
            lo.push([t, quantile(&mut at, 0.05)]);
            mid.push([t, quantile(&mut at, 0.5)]);
            hi.push([t, quantile(&mut at, 0.95)]);
        }
        for band in [lo, hi] {
            lines.push(Line {
                points: band,
                colour: BAND,
                width: 1,
            });
        }
        lines.push(Line {
            points: mid,
            colour: MEDIAN,
            width: 2,
        });
    }
    if let Some(r) = records.first() {
        lines.push(Line {
            points: curve(r),
            colour: WORLD0,
            width: 1,
        });
    }
    let t_end = records
        .iter()
        .filter_map(|r| r.frames.last().map(|f| f.t))
        .fold(1e-3, f64::max);
    let top = lines
        .iter()
        .flat_map(|l| l.points.iter().map(|p| p[1]))
        .filter(|e| e.is_finite())
        .fold(1.0, f64::max);
    let mut panel = Panel {
        u_range: [0.0, t_end],
        v_range: [0.0, top * 1.1],
        u_label: "time (s)".into(),
        v_label: "distance to the path (µm)".into(),
        title: "Distance from the robot to the planned path, once the first goal is left".into(),
        overlay: lines,
        axis_factor: 1.0,
        plot_aspect: Some(0.3),
        width,
        ..Panel::default()
    };
    panel.legend(Swatch::Line(WORLD0), "world 0");
    if records.len() > 1 {
        panel.legend(
            Swatch::Line(MEDIAN),
            format!("median of {} recorded worlds", records.len()),
        );
        panel.legend(Swatch::Line(BAND), "5 % and 95 % of them");
    }
    panel
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::steer::world::{GoalEvent, PathFrame};

    /// A world whose robot stands `off` from the u axis at times 0, 1, 2, 3 s, its first goal
    /// left at 1 s.
    fn world(off: f64) -> WorldRecord {
        let q = DVec3::new(0.5e-3, off, 0.0);
        WorldRecord {
            frames: (0..4)
                .map(|k| PathFrame {
                    t: k as f64,
                    robot: q,
                    goal: q,
                    actuator: DVec3::ZERO,
                    cp: q,
                    observed: None,
                    reference: None,
                    robot_m: q,
                    cp_m: q,
                    reference_m: None,
                })
                .collect(),
            goals: vec![GoalEvent {
                goal: 0,
                t: 1.0,
                error: 0.0,
                reached: true,
            }],
            ..WorldRecord::default()
        }
    }

    /// The curves start when the first goal is left; the median of three worlds 10, 20 and
    /// 60 um off the path is 20 um, world 0's curve is its own 10 um.
    #[test]
    fn the_panel_draws_world_0_and_the_median_from_the_first_goal_on() {
        let goals = [DVec3::ZERO, DVec3::new(1e-3, 0.0, 0.0)];
        let recs = [world(1e-5), world(2e-5), world(6e-5)];
        let p = path_error_panel(&goals, &recs, 400);
        let (median, world0) = (&p.overlay[2], &p.overlay[3]);
        assert_eq!(median.colour, MEDIAN);
        assert_eq!(world0.points.len(), 3, "frames from 1 s on");
        assert_eq!(world0.points[0][0], 1.0);
        assert!(world0.points.iter().all(|q| (q[1] - 10.0).abs() < 1e-9));
        assert!(median.points.iter().all(|q| (q[1] - 20.0).abs() < 1e-9));
        assert!(p.legend.iter().any(|l| l.label.contains("median of 3")));
    }
}

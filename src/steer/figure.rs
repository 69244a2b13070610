//! `steer.png`: the planned path, the robots' paths and the convergence point's path over the
//! in-plane force of the actuator at its starting pose (as the paper draws Fig. 15-18), with
//! the tracking law's reference point; below it the tracking error at each goal point
//! (Fig. 17(c, d)) and the distance to the path against time (`figure_error.rs`).

use glam::DVec3;

use super::world::WorldRecord;
use crate::figures::{arrows_of, workspace_lines};
use crate::grid::PlaneGrid;
use crate::physics::{force, Actuator, MagnetizationModel};
use crate::plot::{Arrow, Figure, Line, Marker, Panel, Scale, Shape, Swatch, MASK};
use crate::swarm::model::Workspace;

/// Colours of the figure.
const PLANNED: [u8; 3] = [255, 255, 255];
const ROBOT: [u8; 3] = [230, 40, 40];
const CP: [u8; 3] = [40, 220, 60];
const MISSED: [u8; 3] = [120, 120, 120];
const REFERENCE: [u8; 3] = [40, 200, 255];

/// What the figure's force background is computed from: the force on a robot of `model` and
/// `volume` with the actuator shifted by `shift` (actuator frame) from where the scene puts it
/// relative to the workspace `ws`, so that its convergence point is on the first goal.
#[derive(Debug, Clone, Copy)]
pub struct ForceSource<'a> {
    /// The actuator at its starting pose.
    pub actuator: &'a Actuator,
    /// The workspace (plane, outline, obstacles).
    pub ws: &'a Workspace,
    /// Shift of the actuator (actuator frame) that puts its convergence point on goal 0.
    pub shift: DVec3,
    /// The robots' magnetisation model.
    pub model: MagnetizationModel,
    /// The robots' volume, m^3.
    pub volume: f64,
}

/// The view of the figure: `u_range`, `v_range` in the micro-workspace frame, m.
pub type View = ([f64; 2], [f64; 2]);

/// The box around `points` with a margin of 15 % of its longer side (at least 1 mm).
fn view_around<'p>(points: impl Iterator<Item = &'p DVec3>) -> View {
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in points {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let pad = ((hi - lo).max_element() * 0.15).max(1e-3);
    ([lo.x - pad, hi.x + pad], [lo.y - pad, hi.y + pad])
}

/// The view of the planned path alone: known before the robots move, so that the force
/// background can be computed beside the planning and the simulation ([`force_background`]).
pub fn goals_view(goals: &[DVec3]) -> View {
    view_around(goals.iter())
}

/// The figure's view: the planned path's ([`goals_view`]) when every recorded robot position
/// lies in it, else the box around the goals and the robots' paths with its margin.
pub fn figure_view(goals: &[DVec3], records: &[WorldRecord]) -> View {
    let robots = || {
        records
            .iter()
            .flat_map(|r| r.frames.iter().map(|f| &f.robot_m))
    };
    let view = goals_view(goals);
    let inside =
        |p: &DVec3| p.x >= view.0[0] && p.x <= view.0[1] && p.y >= view.1[0] && p.y <= view.1[1];
    if robots().all(inside) {
        view
    } else {
        view_around(goals.iter().chain(robots()))
    }
}

/// The in-plane force over a view: the top panel's colours and arrows. Its cost is the f64
/// force at some 10^4 points, so the steering command computes it on a thread while the run
/// plans and simulates (docs/figures.md, "Cost").
#[derive(Debug, Clone)]
pub struct ForceBackground {
    /// The view it covers.
    pub view: View,
    grid: (usize, usize),
    values: Vec<f64>,
    arrows: Vec<Arrow>,
}

/// The force background of `src` over `view`: |F| in the plane at 240 x (40-480) samples
/// (interpolated from every 4th with a checked error, `figures::smooth_field_on_grid`), NaN
/// where the plane cuts a magnet, and 14 arrows across.
pub fn force_background(src: &ForceSource, view: View) -> ForceBackground {
    let (u_range, v_range) = view;
    let aspect = (v_range[1] - v_range[0]) / (u_range[1] - u_range[0]);
    let nu = 240usize;
    let nv = ((nu as f64) * aspect).round().clamp(40.0, 480.0) as usize;
    // Plane point q of the workspace is at from_plane(q) + shift in the actuator frame.
    let plane = crate::analysis::Plane {
        origin: src.ws.plane.origin + src.shift,
        ..src.ws.plane
    };
    let g = PlaneGrid {
        plane,
        u_range,
        v_range,
        nu,
        nv,
    };
    let n = src.ws.plane.normal();
    let in_plane = |p: DVec3| {
        let f = force(&src.model, src.volume, &src.actuator.field(p));
        f - n * f.dot(n)
    };
    let inside = crate::figures::inside_magnets(src.actuator, &g, (nu, nv));
    let values: Vec<f64> = crate::figures::smooth_field_on_grid(&g, in_plane, &inside)
        .iter()
        .map(|f| f.length())
        .collect();
    let arrows = arrows_of(src.actuator, &g, 14, [200, 200, 200], in_plane);
    ForceBackground {
        view,
        grid: (nu, nv),
        values,
        arrows,
    }
}

/// The figure of a steering run. `records` are the recorded worlds; `goals` the planned
/// points (micro-workspace frame); the force background is that of `src` (see
/// [`ForceSource`]): `background` when it covers the figure's view ([`figure_view`]), else
/// computed here. Returns the figure and whether `background` was used.
/// `scheduled`: the goals were left when their planned time was over (open loop, replay), not
/// when the robot was seen at them, so the error plot says so instead of "reached".
pub fn steer_figure(
    src: &ForceSource,
    background: Option<ForceBackground>,
    goals: &[DVec3],
    records: &[WorldRecord],
    title: &str,
    scheduled: bool,
) -> (Figure, bool) {
    let view = figure_view(goals, records);
    let used = background.as_ref().is_some_and(|b| b.view == view);
    let ForceBackground {
        grid: (nu, nv),
        values,
        arrows,
        ..
    } = match background {
        Some(b) if used => b,
        _ => force_background(src, view),
    };
    let (u_range, v_range) = view;
    let ws = src.ws;
    let mut dots: Vec<(f64, f64, [u8; 3])> = Vec::new();
    for r in records {
        dots.extend(r.frames.iter().map(|f| (f.cp_m.x, f.cp_m.y, CP)));
    }
    for r in records {
        dots.extend(r.frames.iter().map(|f| (f.robot_m.x, f.robot_m.y, ROBOT)));
    }
    // The reference over the robot: where they part, the robot's red shows beside it.
    for r in records {
        dots.extend(
            r.frames
                .iter()
                .filter_map(|f| f.reference_m.map(|q| (q.x, q.y, REFERENCE))),
        );
    }
    let tracked = records
        .iter()
        .any(|r| r.frames.iter().any(|f| f.reference_m.is_some()));
    let masked = values.iter().any(|v| v.is_nan());
    // The micro-workspace frame of the goals (the actuator moves, so its frame would not do).
    let (ul, vl) = (
        "u (cm), workspace frame".to_string(),
        "v (cm), workspace frame".to_string(),
    );
    let lines: Vec<Line> = workspace_lines(ws)
        .into_iter()
        .map(|points| Line {
            points,
            colour: [0, 0, 0],
            width: 2,
        })
        .collect();
    // The planned path on top, so that the robot's path shows beside it.
    let overlay = vec![Line {
        points: goals.iter().map(|g| [g.x, g.y]).collect(),
        colour: PLANNED,
        width: 1,
    }];
    let mut top = Panel {
        values,
        nu,
        nv,
        u_range,
        v_range,
        u_label: ul,
        v_label: vl,
        title: title.to_string(),
        bar_label: "|F| in the plane, point on goal 0 (µN)".into(),
        bar_factor: 1e6,
        scale: Scale::Log10,
        arrows,
        markers: goals
            .first()
            .map(|g| Marker {
                u: g.x,
                v: g.y,
                colour: [255, 200, 0],
                shape: Shape::Disc,
            })
            .into_iter()
            .collect(),
        dots,
        lines,
        overlay,
        axis_factor: 100.0,
        width: 620,
        ..Panel::default()
    };
    top.legend(Swatch::Line(PLANNED), "planned path");
    top.legend(Swatch::Dots(ROBOT), "robot");
    top.legend(Swatch::Dots(CP), "convergence point");
    if tracked {
        top.legend(Swatch::Dots(REFERENCE), "reference point (tracking law)");
    }
    top.legend(Swatch::Marker([255, 200, 0], Shape::Disc), "goal 0");
    top.legend(Swatch::Arrow([200, 200, 200]), "force direction");
    top.legend(Swatch::Line([0, 0, 0]), "workspace outline");
    if masked {
        top.legend(Swatch::Patch(MASK), "magnet (cut by the plane)");
    }
    let bottom = goal_error_panel(goals.len(), records, scheduled, tracked);
    let mut panels = vec![top, bottom];
    // A path needs two goals; a release (one goal) has no distance to a path to draw.
    if goals.len() >= 2 {
        panels.push(super::figure_error::path_error_panel(goals, records, 620));
    }
    (Figure::column(panels), used)
}

/// The middle panel: the distance from the robot to each goal when it was left (red: reached,
/// left on schedule or passed by the tracking law's reference; grey: missed), micrometres.
fn goal_error_panel(
    goals: usize,
    records: &[WorldRecord],
    scheduled: bool,
    tracked: bool,
) -> Panel {
    let mut err_dots = Vec::new();
    let mut emax: f64 = 1e-6;
    for r in records {
        for e in &r.goals {
            emax = emax.max(e.error);
            let c = if e.reached { ROBOT } else { MISSED };
            err_dots.push((e.goal as f64, e.error * 1e6, c));
        }
    }
    let mut bottom = Panel {
        u_range: [-0.5, goals as f64 - 0.5],
        v_range: [0.0, emax * 1e6 * 1.1],
        u_label: "goal point".into(),
        // Goals are counted: whole numbers only (one goal showed ticks at -0.4 .. 0.4).
        u_ticks: goals.clamp(1, 7),
        v_label: "error (µm)".into(),
        title: "Distance from the robot to each goal when it was left".into(),
        dots: err_dots,
        dot_size: 5,
        axis_factor: 1.0,
        plot_aspect: Some(0.3),
        width: 620,
        ..Panel::default()
    };
    let any_missed = records.iter().any(|r| r.goals.iter().any(|e| !e.reached));
    if scheduled {
        bottom.legend(Swatch::Dots(ROBOT), "goal left on schedule (not observed)");
    } else if tracked {
        bottom.legend(
            Swatch::Dots(ROBOT),
            "goal passed by the reference (the first and last: seen within the tolerance)",
        );
    } else {
        bottom.legend(
            Swatch::Dots(ROBOT),
            "goal reached (seen within the tolerance)",
        );
    }
    if !scheduled || any_missed {
        bottom.legend(Swatch::Dots(MISSED), "goal missed (timed out)");
    }
    bottom
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::steer::world::{GoalEvent, PathFrame};

    /// A recorded world whose robot passes through `points` (micro-workspace frame).
    fn record(points: &[DVec3]) -> WorldRecord {
        WorldRecord {
            stopped_at_max_time: false,
            frames: points
                .iter()
                .enumerate()
                .map(|(k, &p)| PathFrame {
                    t: k as f64,
                    robot: p,
                    goal: p,
                    actuator: DVec3::ZERO,
                    cp: p,
                    observed: None,
                    reference: None,
                    robot_m: p,
                    cp_m: p,
                    reference_m: None,
                })
                .collect(),
            goals: vec![GoalEvent {
                goal: 0,
                t: 0.0,
                error: 1e-5,
                reached: true,
            }],
            ..WorldRecord::default()
        }
    }

    /// The background computed beside the run is the one the figure would compute: used only
    /// for the view it covers, and then the figure's bytes are those of a figure computed
    /// from scratch; a robot outside the planned path's view widens the view, and a background
    /// over the old view is then not used (the figure is again the one from scratch).
    #[test]
    fn the_background_beside_the_run_is_used_only_for_its_view() {
        let scene = crate::scene::Scene::default_scene();
        let swarm = scene.swarm.as_ref().expect("the default scene has a swarm");
        let pop = &swarm.populations[0];
        let src = ForceSource {
            actuator: &scene.actuator,
            ws: &swarm.workspace,
            shift: DVec3::ZERO,
            model: pop.model,
            volume: pop.volume(),
        };
        let goals = [
            DVec3::ZERO,
            DVec3::new(2e-3, 0.0, 0.0),
            DVec3::new(2e-3, 1e-3, 0.0),
        ];
        let view = goals_view(&goals);
        // 15 % of the 2 mm side is under the 1 mm floor.
        assert_eq!(view, ([-1e-3, 3e-3], [-1e-3, 2e-3]));
        let background = force_background(&src, view);
        let png = |bg: Option<ForceBackground>, rec: &[WorldRecord]| {
            let (fig, _) = steer_figure(&src, bg, &goals, rec, "test", true);
            fig.png().unwrap()
        };
        // A background with the right view but other values shows whether it was used.
        let mut marked = background.clone();
        marked.values.iter_mut().for_each(|v| *v *= 3.0);
        // The robots inside the planned path's view: the background is used.
        let inside = [record(&[
            DVec3::new(1e-3, 5e-4, 0.0),
            DVec3::new(2.9e-3, -0.9e-3, 0.0),
        ])];
        assert_eq!(figure_view(&goals, &inside), view);
        assert_eq!(png(Some(background.clone()), &inside), png(None, &inside));
        assert_ne!(png(Some(marked.clone()), &inside), png(None, &inside));
        // One frame 0.5 mm past the view's edge: the view takes it in, with its margin, and the
        // background over the old view is not used.
        let outside = [record(&[
            DVec3::new(1e-3, 5e-4, 0.0),
            DVec3::new(3.5e-3, 0.0, 0.0),
        ])];
        let (u, v) = figure_view(&goals, &outside);
        let want = ([-1e-3, 4.5e-3], [-1e-3, 2e-3]);
        for (a, b) in [u, v]
            .iter()
            .flatten()
            .zip([want.0, want.1].iter().flatten())
        {
            assert!((a - b).abs() < 1e-15, "view {u:?} {v:?}, want {want:?}");
        }
        assert_eq!(png(Some(marked.clone()), &outside), png(None, &outside));
        assert_ne!(png(None, &outside), png(None, &inside));
        // And the figure says so.
        let used = |bg, rec: &[WorldRecord]| steer_figure(&src, bg, &goals, rec, "test", true).1;
        assert!(used(Some(marked.clone()), &inside));
        assert!(!used(Some(marked.clone()), &outside));
        assert!(!used(None, &inside));
    }
}

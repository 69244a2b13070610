//! `steer.png`: the planned path, the robots' paths and the convergence point's path over the
//! in-plane force of the actuator at its starting pose (as the paper draws Fig. 15-18), and
//! below it the tracking error at each goal point (Fig. 17(c, d)).

use glam::DVec3;

use super::world::WorldRecord;
use crate::figures::{arrows_of, workspace_lines};
use crate::grid::PlaneGrid;
use crate::physics::{force, Actuator, MagnetizationModel};
use crate::plot::{Figure, Line, Marker, Panel, Scale, Shape, Swatch, MASK};
use crate::swarm::model::Workspace;

/// Colours of the figure.
const PLANNED: [u8; 3] = [255, 255, 255];
const ROBOT: [u8; 3] = [230, 40, 40];
const CP: [u8; 3] = [40, 220, 60];
const MISSED: [u8; 3] = [120, 120, 120];

/// The figure of a steering run. `records` are the recorded worlds; `goals` the planned
/// points (micro-workspace frame); the force is that of a robot of `model` and `volume`
/// with the actuator shifted by `shift` (actuator frame) from where the scene puts it
/// relative to the workspace, so that its convergence point is on the first goal.
/// `scheduled`: the goals were left when their planned time was over (open loop, replay), not
/// when the robot was seen at them, so the error plot says so instead of "reached".
#[allow(clippy::too_many_arguments)]
pub fn steer_figure(
    actuator: &Actuator,
    ws: &Workspace,
    shift: DVec3,
    model: MagnetizationModel,
    volume: f64,
    goals: &[DVec3],
    records: &[WorldRecord],
    title: &str,
    scheduled: bool,
) -> Figure {
    // The view: the planned path and the robots' paths, with a margin.
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in goals.iter().chain(
        records
            .iter()
            .flat_map(|r| r.frames.iter().map(|f| &f.robot_m)),
    ) {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let pad = ((hi - lo).max_element() * 0.15).max(1e-3);
    let (u_range, v_range) = ([lo.x - pad, hi.x + pad], [lo.y - pad, hi.y + pad]);
    let aspect = (v_range[1] - v_range[0]) / (u_range[1] - u_range[0]);
    let nu = 240usize;
    let nv = ((nu as f64) * aspect).round().clamp(40.0, 480.0) as usize;
    // The field with the actuator placed so that its convergence point is on the first goal:
    // plane point q of the workspace is at from_plane(q) + shift in the actuator frame.
    let plane = crate::analysis::Plane {
        origin: ws.plane.origin + shift,
        ..ws.plane
    };
    let g = PlaneGrid {
        plane,
        u_range,
        v_range,
        nu,
        nv,
    };
    let n = ws.plane.normal();
    let in_plane = |p: DVec3| {
        let f = force(&model, volume, &actuator.field(p));
        f - n * f.dot(n)
    };
    // The f64 force at every 4th sample, interpolated with a checked error
    // (`smooth_field_on_grid`): the force is most of the figure's cost.
    let inside = crate::figures::inside_magnets(actuator, &g, (nu, nv));
    let values: Vec<f64> = crate::figures::smooth_field_on_grid(&g, in_plane, &inside)
        .iter()
        .map(|f| f.length())
        .collect();
    let mut dots: Vec<(f64, f64, [u8; 3])> = Vec::new();
    for r in records {
        dots.extend(r.frames.iter().map(|f| (f.cp_m.x, f.cp_m.y, CP)));
    }
    for r in records {
        dots.extend(r.frames.iter().map(|f| (f.robot_m.x, f.robot_m.y, ROBOT)));
    }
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
        arrows: arrows_of(actuator, &g, 14, [200, 200, 200], in_plane),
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
    top.legend(Swatch::Marker([255, 200, 0], Shape::Disc), "goal 0");
    top.legend(Swatch::Arrow([200, 200, 200]), "force direction");
    top.legend(Swatch::Line([0, 0, 0]), "workspace outline");
    if masked {
        top.legend(Swatch::Patch(MASK), "magnet (cut by the plane)");
    }
    // Error at each goal (red: reached or left on schedule, grey: missed), micrometres.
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
        u_range: [-0.5, goals.len() as f64 - 0.5],
        v_range: [0.0, emax * 1e6 * 1.1],
        u_label: "goal point".into(),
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
    } else {
        bottom.legend(
            Swatch::Dots(ROBOT),
            "goal reached (seen within the tolerance)",
        );
    }
    if !scheduled || any_missed {
        bottom.legend(Swatch::Dots(MISSED), "goal missed (timed out)");
    }
    Figure::column(vec![top, bottom])
}

//! `steer.png`: the planned path, the robots' paths and the convergence point's path over the
//! in-plane force of the actuator at its starting pose (as the paper draws Fig. 15-18), and
//! below it the tracking error at each goal point (Fig. 17(c, d)).

use glam::DVec3;

use super::world::WorldRecord;
use crate::figures::{arrows_of, workspace_outline};
use crate::grid::PlaneGrid;
use crate::output::canvas::Canvas;
use crate::output::heatmap::{render, HeatMap, Scale};
use crate::physics::{force, Actuator, MagnetizationModel};
use crate::swarm::model::Workspace;

/// Colours of the figure.
const PLANNED: [u8; 3] = [255, 255, 255];
const ROBOT: [u8; 3] = [230, 40, 40];
const CP: [u8; 3] = [40, 220, 60];

/// The two panels stacked.
fn stack(top: &Canvas, bottom: &Canvas) -> Canvas {
    let w = top.width.max(bottom.width);
    let mut c = Canvas::new(w, top.height + bottom.height, [255, 255, 255]);
    for (img, y0) in [(top, 0u32), (bottom, top.height)] {
        for y in 0..img.height {
            let src = (y * img.width * 3) as usize;
            let dst = (((y + y0) * w) * 3) as usize;
            c.rgb[dst..dst + (img.width * 3) as usize]
                .copy_from_slice(&img.rgb[src..src + (img.width * 3) as usize]);
        }
    }
    c
}

/// The figure of a steering run. `records` are the recorded worlds; `goals` the planned
/// points (micro-workspace frame); the force is that of a robot of `model` and `volume`
/// with the actuator shifted by `shift` (actuator frame) from where the scene puts it
/// relative to the workspace, so that its convergence point is on the first goal.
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
) -> Canvas {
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
    let pts = g.points();
    let n = ws.plane.normal();
    let in_plane = |p: DVec3| {
        let f = force(&model, volume, &actuator.field(p));
        f - n * f.dot(n)
    };
    let values: Vec<f64> = pts
        .iter()
        .map(|p| {
            if actuator.contains(*p) {
                f64::NAN
            } else {
                in_plane(*p).length()
            }
        })
        .collect();
    let mut dots: Vec<(f64, f64, [u8; 3])> = workspace_outline(ws)
        .into_iter()
        .map(|(u, v)| (u, v, [0, 0, 0]))
        .collect();
    for r in records {
        dots.extend(r.frames.iter().map(|f| (f.cp_m.x, f.cp_m.y, CP)));
    }
    for r in records {
        dots.extend(r.frames.iter().map(|f| (f.robot_m.x, f.robot_m.y, ROBOT)));
    }
    // The planned path on top, dashed, so that the robot's path shows beside it.
    for w in goals.windows(2) {
        for k in (0..8).step_by(2) {
            let p = w[0] + (w[1] - w[0]) * (k as f64 / 8.0);
            dots.push((p.x, p.y, PLANNED));
        }
    }
    let map = HeatMap {
        values: &values,
        nu,
        nv,
        u_range,
        v_range,
        u_label: "u (cm)".into(),
        v_label: "v (cm)".into(),
        title: format!("{title} (white planned, red robot, green CP)"),
        bar_label: "|F| in plane, CP on goal 0 (uN)".into(),
        bar_factor: 1e6,
        scale: Scale::Log10,
        range: None,
        arrows: arrows_of(actuator, &g, 14, [200, 200, 200], in_plane),
        markers: goals
            .first()
            .map(|g| (g.x, g.y, [255, 200, 0]))
            .into_iter()
            .collect(),
        dots,
        axis_factor: 100.0,
        plot_aspect: None,
    };
    let top = render(&map, 620);
    // Error at each goal (red: reached, grey: missed), micrometres.
    let mut err_dots = Vec::new();
    let mut emax: f64 = 1e-6;
    for r in records {
        for e in &r.goals {
            emax = emax.max(e.error);
            let c = if e.reached { ROBOT } else { [120, 120, 120] };
            err_dots.push((e.goal as f64, e.error * 1e6, c));
        }
    }
    let panel = HeatMap {
        values: &[],
        nu: 1,
        nv: 1,
        u_range: [-0.5, goals.len() as f64 - 0.5],
        v_range: [0.0, emax * 1e6 * 1.1],
        u_label: "goal point".into(),
        v_label: "error (um)".into(),
        title: "Distance from the robot to each goal when it was left".into(),
        bar_label: String::new(),
        bar_factor: 1.0,
        scale: Scale::Linear,
        range: None,
        arrows: Vec::new(),
        markers: Vec::new(),
        dots: err_dots,
        axis_factor: 1.0,
        plot_aspect: Some(0.3),
    };
    stack(&top, &render(&panel, 620))
}

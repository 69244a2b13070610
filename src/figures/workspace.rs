//! The workspace drawn in its plane, and the swarm and basin figures over it.

use glam::DVec3;

use super::*;
use crate::analysis::Plane;
use crate::engine::Evaluator;
use crate::gpu::GpuError;
use crate::grid::PlaneGrid;
use crate::physics::{force, Actuator, MagnetizationModel};
use crate::plot::{Figure, Line, Marker, Panel, Rgb, Scale, Shape, Swatch, MASK};
use crate::swarm::model::{Boundary, Workspace};

/// The workspace's outline and its posts, as closed lines (plane coordinates).
pub fn workspace_lines(ws: &Workspace) -> Vec<Vec<[f64; 2]>> {
    let mut out = Vec::new();
    match ws.boundary {
        Boundary::Rectangle { size } => {
            let (a, b) = (0.5 * size[0], 0.5 * size[1]);
            out.push(vec![[-a, -b], [a, -b], [a, b], [-a, b], [-a, -b]]);
        }
        Boundary::Circle { radius } => {
            out.push(
                (0..=360)
                    .map(|k| {
                        let t = k as f64 / 360.0 * std::f64::consts::TAU;
                        [radius * t.cos(), radius * t.sin()]
                    })
                    .collect(),
            );
        }
    }
    for o in &ws.obstacles {
        out.push(
            (0..=48)
                .map(|k| {
                    let t = k as f64 / 48.0 * std::f64::consts::TAU;
                    [
                        o.center[0] + o.radius * t.cos(),
                        o.center[1] + o.radius * t.sin(),
                    ]
                })
                .collect(),
        );
    }
    out
}

/// Axis labels and offsets for plane coordinates of a workspace: where its axes are the
/// actuator frame's x, y or z (positive), the figure is drawn in actuator coordinates
/// ("x (cm)", shifted by the plane's origin); otherwise in the workspace's own u and v.
pub fn workspace_axes(plane: &Plane) -> ([String; 2], [f64; 2]) {
    let name = |a: DVec3| -> Option<(usize, &'static str)> {
        [(0usize, "x"), (1, "y"), (2, "z")]
            .into_iter()
            .find(|(k, _)| a[*k] > 1.0 - 1e-12)
    };
    match (name(plane.u), name(plane.v)) {
        (Some((a, an)), Some((b, bn))) => (
            [format!("{an} (cm)"), format!("{bn} (cm)")],
            [plane.origin[a], plane.origin[b]],
        ),
        _ => (
            ["workspace u (cm)".into(), "workspace v (cm)".into()],
            [0.0, 0.0],
        ),
    }
}

/// A map panel over `g`, plane coordinates of `ws` with the axes [`workspace_axes`] names, and
/// the offset that [`shift_panel`] applies once the panel is filled.
fn workspace_panel(g: &PlaneGrid, ws: &Workspace, title: &str) -> (Panel, [f64; 2]) {
    let ([u_label, v_label], offset) = workspace_axes(&ws.plane);
    let panel = Panel {
        nu: g.nu,
        nv: g.nv,
        u_range: g.u_range,
        v_range: g.v_range,
        u_label,
        v_label,
        title: title.to_string(),
        axis_factor: 100.0,
        width: 560,
        ..Panel::default()
    };
    (panel, offset)
}

/// The convergence point's marker at plane coordinates `c`.
pub fn cp_marker(c: [f64; 2]) -> Marker {
    Marker {
        u: c[0],
        v: c[1],
        colour: CP_COLOUR,
        shape: Shape::Plus,
    }
}

/// Shifts every coordinate of a panel drawn in plane coordinates by `offset` (data units).
pub fn shift_panel(p: &mut Panel, offset: [f64; 2]) {
    if offset == [0.0, 0.0] {
        return;
    }
    for k in 0..2 {
        p.u_range[k] += offset[0];
        p.v_range[k] += offset[1];
    }
    for a in &mut p.arrows {
        a.u += offset[0];
        a.v += offset[1];
    }
    for m in &mut p.markers {
        m.u += offset[0];
        m.v += offset[1];
    }
    for d in &mut p.dots {
        d.0 += offset[0];
        d.1 += offset[1];
    }
    for l in &mut p.lines {
        for q in &mut l.points {
            q[0] += offset[0];
            q[1] += offset[1];
        }
    }
}

/// Fig. 4 / Fig. 15 style: the in-plane force on a robot over the workspace (colour, log
/// scale, µN; arrows for direction) with robot paths (white dots, red end points), the
/// convergence point, the zero-force arc, the outline and the magnets the plane cuts (grey).
/// `paths` are (u, v) per frame, plane coordinates; the axes are the actuator's.
#[allow(clippy::too_many_arguments)]
pub fn swarm_figure(
    evaluator: &mut Evaluator,
    actuator: &Actuator,
    ws: &Workspace,
    model: MagnetizationModel,
    volume: f64,
    cp: Option<[f64; 2]>,
    paths: &[Vec<[f64; 2]>],
    title: &str,
) -> Result<Figure, GpuError> {
    let g = workspace_grid(ws, 360);
    // Cells inside a magnet the plane cuts are drawn grey (NaN), as in the field maps.
    let forces = in_plane_forces(evaluator, actuator, &g, model, volume)?;
    let values: Vec<f64> = forces.iter().map(|f| f.length()).collect();
    let field_force = |p: DVec3| force(&model, volume, &actuator.field(p));
    let mut dots: Vec<(f64, f64, Rgb)> = Vec::new();
    for path in paths {
        dots.extend(path.iter().map(|p| (p[0], p[1], [255, 255, 255])));
    }
    for path in paths {
        if let Some(e) = path.last() {
            dots.push((e[0], e[1], [230, 40, 40]));
        }
    }
    let (base, offset) = workspace_panel(&g, ws, title);
    let mut panel = Panel {
        bar_label: "|F| in the plane (µN)".into(),
        bar_factor: 1e6,
        scale: Scale::Log10,
        arrows: arrows_of(actuator, &g, 16, [200, 200, 200], field_force),
        dots,
        ..base
    };
    panel.legend(Swatch::Dots([255, 255, 255]), "robot paths");
    panel.legend(Swatch::Dots([230, 40, 40]), "final positions");
    panel.legend(Swatch::Arrow([200, 200, 200]), "force direction");
    if let Some(c) = cp {
        panel.lines.extend(contours(
            &pull_towards(&g, &forces, c),
            &g,
            0.0,
            ARC_COLOUR,
            2,
        ));
        panel.markers.push(cp_marker(c));
        panel.legend(Swatch::Marker(CP_COLOUR, Shape::Plus), "convergence point");
        panel.legend(
            Swatch::Line(ARC_COLOUR),
            "zero-force arc: no pull towards the point",
        );
    }
    for l in workspace_lines(ws) {
        panel.lines.push(Line {
            points: l,
            colour: [0, 0, 0],
            width: 2,
        });
    }
    panel.legend(Swatch::Line([0, 0, 0]), "workspace outline");
    if has_masked(&values) {
        panel.legend(Swatch::Patch(MASK), "magnet (cut by the plane)");
    }
    panel.values = values;
    shift_panel(&mut panel, offset);
    Ok(panel.into())
}

/// The convergence basin: time to converge per cell (colour, s), grey where a robot never
/// converged or no robot fits, with the outline and the point; actuator coordinates.
pub fn basin_figure(
    values: &[f64],
    g: &PlaneGrid,
    ws: &Workspace,
    cp: Option<[f64; 2]>,
    title: &str,
) -> Figure {
    let (base, offset) = workspace_panel(g, ws, title);
    let mut panel = Panel {
        values: values.to_vec(),
        bar_label: "time to converge (s)".into(),
        lines: workspace_lines(ws)
            .into_iter()
            .map(|points| Line {
                points,
                colour: [0, 0, 0],
                width: 2,
            })
            .collect(),
        markers: cp.map(cp_marker).into_iter().collect(),
        ..base
    };
    panel.legend(Swatch::Patch(MASK), "never converged, or no robot fits");
    if cp.is_some() {
        panel.legend(Swatch::Marker(CP_COLOUR, Shape::Plus), "convergence point");
    }
    panel.legend(Swatch::Line([0, 0, 0]), "workspace outline");
    shift_panel(&mut panel, offset);
    panel.into()
}

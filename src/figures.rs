//! The paper's field figures (Fig. 2-4), built from scenes: heat maps of |B| with direction
//! arrows, the field vectors of the two magnet systems around the convergence point, and the
//! in-plane force around it. Pure computation; the CLI writes the files.

use glam::DVec3;

use crate::analysis::{find_convergence_points, ConvergencePoint, Plane};
use crate::engine::Evaluator;
use crate::fieldmap::display_index;
use crate::gpu::GpuError;
use crate::grid::PlaneGrid;
use crate::output::canvas::Canvas;
use crate::output::heatmap::{render, Arrow, HeatMap, Scale};
use crate::physics::{force, Actuator, MagnetizationModel};
use crate::scene::Scene;
pub use crate::swarm::basin::workspace_grid;
use crate::swarm::model::{Boundary, Workspace};

/// Red, for system 1.
pub const RED: [u8; 3] = [210, 30, 30];
/// Blue, for system 2.
pub const BLUE: [u8; 3] = [30, 60, 220];

fn grid(u: [f64; 2], v: [f64; 2], n: usize) -> PlaneGrid {
    let nv = ((n as f64) * (v[1] - v[0]) / (u[1] - u[0]))
        .round()
        .max(2.0) as usize;
    PlaneGrid {
        plane: Plane::xz(0.0),
        u_range: u,
        v_range: v,
        nu: n,
        nv,
    }
}

pub(crate) fn arrows_of(
    actuator: &Actuator,
    g: &PlaneGrid,
    na: usize,
    colour: [u8; 3],
    f: impl Fn(DVec3) -> DVec3,
) -> Vec<Arrow> {
    let nb = ((na as f64) * (g.v_range[1] - g.v_range[0]) / (g.u_range[1] - g.u_range[0]))
        .round()
        .max(2.0) as usize;
    let mut out = Vec::new();
    for b in 0..nb {
        for a in 0..na {
            let u = g.u_range[0] + (a as f64 + 0.5) / na as f64 * (g.u_range[1] - g.u_range[0]);
            let v = g.v_range[0] + (b as f64 + 0.5) / nb as f64 * (g.v_range[1] - g.v_range[0]);
            let p = g.plane.point(u, v);
            if actuator.contains(p) {
                continue;
            }
            let d = f(p);
            out.push(Arrow {
                u,
                v,
                du: d.dot(g.plane.u),
                dv: d.dot(g.plane.v),
                colour,
                length: 14.0,
            });
        }
    }
    out
}

/// |B| over a region of the xz-plane (y = 0) with normalised in-plane direction arrows of B
/// (Fig. 2); magnets masked grey; the convergence point, if given, marked.
pub fn field_magnitude_figure(
    evaluator: &mut Evaluator,
    actuator: &Actuator,
    title: &str,
    u: [f64; 2],
    v: [f64; 2],
    scale: Scale,
    mark: Option<DVec3>,
) -> Result<Canvas, GpuError> {
    let g = grid(u, v, 480);
    let pts = g.points();
    let samples = evaluator.eval(&pts)?;
    let values: Vec<f64> = pts
        .iter()
        .zip(&samples)
        .map(|(p, s)| {
            if actuator.contains(*p) {
                f64::NAN
            } else {
                s.magnitude()
            }
        })
        .collect();
    let map = HeatMap {
        values: &values,
        nu: g.nu,
        nv: g.nv,
        u_range: u,
        v_range: v,
        u_label: "x (cm)".into(),
        v_label: "z (cm)".into(),
        title: title.into(),
        bar_label: "|B| (mT)".into(),
        bar_factor: 1e3,
        scale,
        range: None,
        arrows: arrows_of(actuator, &g, 18, [255, 255, 255], |p| actuator.b(p)),
        markers: mark
            .map(|m| vec![(m.x, m.z, [255, 80, 80])])
            .unwrap_or_default(),
        dots: Vec::new(),
        axis_factor: 100.0,
        plot_aspect: None,
    };
    Ok(render(&map, 560))
}

/// The convergence point of an actuator in the xz-plane near the z axis (the paper's
/// [0, 0, 5.93] cm), if any.
pub fn convergence_point(actuator: &Actuator) -> Option<ConvergencePoint> {
    find_convergence_points(actuator, &Plane::xz(0.0), [-0.03, 0.03], [0.02, 0.10], 61)
        .into_iter()
        .min_by(|a, b| a.position.x.abs().total_cmp(&b.position.x.abs()))
}

/// Fig. 3: B of system 1 (red), system 2 (blue) and their sum (black) on a grid around the
/// convergence point, arrow lengths proportional to |B| on one shared scale.
pub fn system_vectors_figure(system1: &Actuator, system2: &Actuator, centre: DVec3) -> Canvas {
    let (hu, hv) = (0.012, 0.012);
    let u = [centre.x - hu, centre.x + hu];
    let v = [centre.z - hv, centre.z + hv];
    let n = 7;
    let mut samples = Vec::new();
    for b in 0..n {
        for a in 0..n {
            let x = u[0] + (a as f64 + 0.5) / n as f64 * (u[1] - u[0]);
            let z = v[0] + (b as f64 + 0.5) / n as f64 * (v[1] - v[0]);
            let p = DVec3::new(x, 0.0, z);
            samples.push((x, z, system1.b(p), system2.b(p)));
        }
    }
    let max = samples
        .iter()
        .map(|s| s.2.length().max(s.3.length()))
        .fold(0.0, f64::max);
    let px_per_t = 36.0 / max;
    let mut arrows = Vec::new();
    for (x, z, b1, b2) in samples {
        for (b, col) in [(b1, RED), (b2, BLUE), (b1 + b2, [0, 0, 0])] {
            arrows.push(Arrow {
                u: x,
                v: z,
                du: b.x,
                dv: b.z,
                colour: col,
                length: (b.length() * px_per_t).max(2.0),
            });
        }
    }
    let map = HeatMap {
        values: &[],
        nu: 1,
        nv: 1,
        u_range: u,
        v_range: v,
        u_label: "x (cm)".into(),
        v_label: "z (cm)".into(),
        title: format!(
            "B of system 1 (red), system 2 (blue), sum (black); max arrow {:.2} mT",
            max * 1e3
        ),
        bar_label: String::new(),
        bar_factor: 1.0,
        scale: Scale::Linear,
        range: None,
        arrows,
        markers: vec![(centre.x, centre.z, [0, 160, 0])],
        dots: Vec::new(),
        axis_factor: 100.0,
        plot_aspect: None,
    };
    render(&map, 560)
}

/// Fig. 4: the in-plane force on the robot (magnitude as colour, µN; direction as arrows)
/// around the convergence point.
pub fn force_figure(
    evaluator: &mut Evaluator,
    actuator: &Actuator,
    volume: f64,
    model: MagnetizationModel,
    centre: DVec3,
    radius_m: f64,
) -> Result<Canvas, GpuError> {
    let u = [centre.x - 0.02, centre.x + 0.02];
    let v = [centre.z - 0.025, centre.z + 0.025];
    let g = grid(u, v, 400);
    let pts = g.points();
    let samples = evaluator.eval(&pts)?;
    let values: Vec<f64> = samples
        .iter()
        .map(|s| {
            let f = force(&model, volume, s);
            (f - g.plane.normal() * f.dot(g.plane.normal())).length()
        })
        .collect();
    let field_force = |p: DVec3| force(&model, volume, &actuator.field(p));
    let map = HeatMap {
        values: &values,
        nu: g.nu,
        nv: g.nv,
        u_range: u,
        v_range: v,
        u_label: "x (cm)".into(),
        v_label: "z (cm)".into(),
        title: format!(
            "In-plane force on a {:.0} um robot around the convergence point",
            radius_m * 1e6
        ),
        bar_label: "|F| in plane (uN)".into(),
        bar_factor: 1e6,
        scale: Scale::Log10,
        range: None,
        arrows: arrows_of(actuator, &g, 14, [255, 255, 255], field_force),
        markers: vec![(centre.x, centre.z, [255, 80, 80])],
        dots: Vec::new(),
        axis_factor: 100.0,
        plot_aspect: None,
    };
    Ok(render(&map, 480))
}

/// Points (u, v) along the workspace outline and around its posts, for drawing as dots.
pub fn workspace_outline(ws: &Workspace) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    match ws.boundary {
        Boundary::Rectangle { size } => {
            let (a, b) = (0.5 * size[0], 0.5 * size[1]);
            for k in 0..=400 {
                let f = k as f64 / 400.0;
                let x = -a + 2.0 * a * f;
                let y = -b + 2.0 * b * f;
                out.extend([(x, -b), (x, b), (-a, y), (a, y)]);
            }
        }
        Boundary::Circle { radius } => {
            for k in 0..1200 {
                let t = k as f64 / 1200.0 * std::f64::consts::TAU;
                out.push((radius * t.cos(), radius * t.sin()));
            }
        }
    }
    for o in &ws.obstacles {
        for k in 0..48 {
            let t = k as f64 / 48.0 * std::f64::consts::TAU;
            out.push((
                o.center[0] + o.radius * t.cos(),
                o.center[1] + o.radius * t.sin(),
            ));
        }
    }
    out
}

/// Fig. 4 / Fig. 15 style: the in-plane force on a robot over the workspace (colour, log
/// scale, µN; arrows for direction) with robot paths (white dots, red end points), the
/// convergence point (green), the outline (black) and the magnets the plane cuts (grey).
/// `paths` are (u, v) per frame.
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
) -> Result<Canvas, GpuError> {
    let g = workspace_grid(ws, 360);
    let pts = g.points();
    let samples = evaluator.eval(&pts)?;
    let n = ws.plane.normal();
    // Cells inside a magnet the plane cuts are drawn grey (NaN), as in the field maps.
    let values: Vec<f64> = samples
        .iter()
        .zip(&pts)
        .map(|(s, p)| {
            if actuator.contains(*p) {
                return f64::NAN;
            }
            let f = force(&model, volume, s);
            (f - n * f.dot(n)).length()
        })
        .collect();
    let field_force = |p: DVec3| force(&model, volume, &actuator.field(p));
    let mut dots: Vec<(f64, f64, [u8; 3])> = workspace_outline(ws)
        .into_iter()
        .map(|(u, v)| (u, v, [0, 0, 0]))
        .collect();
    for path in paths {
        dots.extend(path.iter().map(|p| (p[0], p[1], [255, 255, 255])));
        if let Some(e) = path.last() {
            dots.push((e[0], e[1], [230, 40, 40]));
        }
    }
    let map = HeatMap {
        values: &values,
        nu: g.nu,
        nv: g.nv,
        u_range: g.u_range,
        v_range: g.v_range,
        u_label: "u (cm)".into(),
        v_label: "v (cm)".into(),
        title: title.to_string(),
        bar_label: "|F| in plane (uN)".into(),
        bar_factor: 1e6,
        scale: Scale::Log10,
        range: None,
        arrows: arrows_of(actuator, &g, 16, [200, 200, 200], field_force),
        markers: cp.map(|c| (c[0], c[1], [0, 200, 0])).into_iter().collect(),
        dots,
        axis_factor: 100.0,
        plot_aspect: None,
    };
    Ok(render(&map, 560))
}

/// The convergence basin: time to converge per cell (colour, s), grey where a robot never
/// converged or the cell is outside the workspace, with the outline and the point.
pub fn basin_figure(
    values: &[f64],
    g: &PlaneGrid,
    ws: &Workspace,
    cp: Option<[f64; 2]>,
    title: &str,
) -> Canvas {
    let dots = workspace_outline(ws)
        .into_iter()
        .map(|(u, v)| (u, v, [0, 0, 0]))
        .collect();
    let map = HeatMap {
        values,
        nu: g.nu,
        nv: g.nv,
        u_range: g.u_range,
        v_range: g.v_range,
        u_label: "u (cm)".into(),
        v_label: "v (cm)".into(),
        title: title.to_string(),
        bar_label: "time to converge (s)".into(),
        bar_factor: 1.0,
        scale: Scale::Linear,
        range: None,
        arrows: Vec::new(),
        markers: cp
            .map(|c| (c[0], c[1], [230, 40, 40]))
            .into_iter()
            .collect(),
        dots,
        axis_factor: 100.0,
        plot_aspect: None,
    };
    render(&map, 560)
}

/// The |B| heat map: log colour scale in mT, magnets masked grey, normalised in-plane
/// direction arrows of B (from the f64 reference), in the style of the paper's Fig. 2.
pub fn field_map_figure(
    scene: &Scene,
    grid: &PlaneGrid,
    (du, dv): (usize, usize),
    magnitude: &[f32],
    plane_desc: &str,
    u_label: &str,
    v_label: &str,
) -> Canvas {
    let actuator: &Actuator = &scene.actuator;
    // Display samples (nearest grid samples, at most 1024 per side), magnets masked.
    let mut values = Vec::with_capacity(du * dv);
    for j in 0..dv {
        let gj = display_index(j, dv, grid.nv);
        for i in 0..du {
            let p = grid.point(display_index(i, du, grid.nu), gj);
            let v = magnitude[j * du + i] as f64;
            values.push(if actuator.contains(p) { f64::NAN } else { v });
        }
    }
    let mut arrows = Vec::new();
    let (na, nb) = (
        16usize,
        ((16.0 * (grid.v_range[1] - grid.v_range[0]) / (grid.u_range[1] - grid.u_range[0])).round()
            as usize)
            .clamp(4, 40),
    );
    for b in 0..nb {
        for a in 0..na {
            let u = grid.u_range[0]
                + (a as f64 + 0.5) / na as f64 * (grid.u_range[1] - grid.u_range[0]);
            let v = grid.v_range[0]
                + (b as f64 + 0.5) / nb as f64 * (grid.v_range[1] - grid.v_range[0]);
            let p = grid.plane.point(u, v);
            if actuator.contains(p) {
                continue;
            }
            let bf = actuator.b(p);
            arrows.push(Arrow {
                u,
                v,
                du: bf.dot(grid.plane.u),
                dv: bf.dot(grid.plane.v),
                colour: [255, 255, 255],
                length: 14.0,
            });
        }
    }
    let name = scene.name.clone().unwrap_or_else(|| "scene".into());
    let map = HeatMap {
        values: &values,
        nu: du,
        nv: dv,
        u_range: grid.u_range,
        v_range: grid.v_range,
        u_label: u_label.into(),
        v_label: v_label.into(),
        title: format!("|B| of {name}, {plane_desc}"),
        bar_label: "|B| (mT)".into(),
        bar_factor: 1e3,
        scale: Scale::Log10,
        range: None,
        arrows,
        markers: Vec::new(),
        dots: Vec::new(),
        axis_factor: 100.0,
        plot_aspect: None,
    };
    render(&map, 640)
}

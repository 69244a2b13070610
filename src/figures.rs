//! The paper's field figures (Fig. 2-4) and the swarm and basin figures, built from scenes:
//! heat maps of |B| with contours that show the convergence point as a maximum within the
//! plane, the field vectors of the two magnet systems and their sum, and the in-plane force
//! with the zero-force arc. Pure computation into [`Figure`]s; the CLI writes the files
//! (`docs/figures.md` says what each shows).

use glam::DVec3;

use crate::analysis::{find_convergence_points, ConvergencePoint, Plane};
use crate::engine::Evaluator;
use crate::fieldmap::display_index;
use crate::gpu::GpuError;
use crate::grid::PlaneGrid;
use crate::physics::{force, Actuator, MagnetizationModel};
use crate::plot::{
    contour_lines, Arrow, Figure, Line, Marker, Panel, Rgb, Scale, Shape, Swatch, MASK,
};
use crate::scene::Scene;
pub use crate::swarm::basin::workspace_grid;
use crate::swarm::model::{Boundary, Workspace};

/// Red, for system 1.
pub const RED: Rgb = [210, 30, 30];
/// Blue, for system 2.
pub const BLUE: Rgb = [30, 60, 220];
/// The convergence point's marker.
pub const CP_COLOUR: Rgb = [255, 60, 60];
/// The zero-force arc.
pub const ARC_COLOUR: Rgb = [255, 150, 0];
/// Contours of |B|.
pub const CONTOUR_COLOUR: Rgb = [255, 255, 255];

/// The last closed contour of |B| around the point (through its saddle).
pub const SADDLE_COLOUR: Rgb = [255, 110, 200];

/// Where between the saddle's |B| and the point's Fig. 2 and 3 draw contours: closed rings
/// around the point are what make it a maximum within the plane.
pub const CONTOUR_FRACTIONS: [f64; 4] = [0.2, 0.4, 0.6, 0.8];

/// Draws the convergence point as a maximum of `values` (|B| on grid `g`, T) within the
/// plane: the point (plane coordinates `cp`, |B| `b`), the last closed contour around it
/// (through the saddle where its hill joins a higher one or leaves the view) and contours
/// between that and the point; with `zoom`, colours spanning from a little below the saddle
/// to the point, values above it light grey. Returns the saddle's |B|, if the point is a
/// maximum on the grid.
pub fn mark_maximum(
    panel: &mut Panel,
    values: &[f64],
    g: &PlaneGrid,
    cp: [f64; 2],
    b: f64,
    zoom: bool,
) -> Option<f64> {
    panel.markers.push(Marker {
        u: cp[0],
        v: cp[1],
        colour: CP_COLOUR,
        shape: Shape::Plus,
    });
    panel.legend(
        Swatch::Marker(CP_COLOUR, Shape::Plus),
        format!("convergence point, |B| = {:.4} mT", b * 1e3),
    );
    let cell = |x: f64, r: [f64; 2], n: usize| {
        (((x - r[0]) / (r[1] - r[0]) * n as f64).floor().max(0.0) as usize).min(n - 1)
    };
    let seed = (cell(cp[0], g.u_range, g.nu), cell(cp[1], g.v_range, g.nv));
    // The grid's own maximum near the point (the sample nearest it may sit just off the top).
    let mut best = seed;
    for j in seed.1.saturating_sub(2)..(seed.1 + 3).min(g.nv) {
        for i in seed.0.saturating_sub(2)..(seed.0 + 3).min(g.nu) {
            if values[j * g.nu + i] > values[best.1 * g.nu + best.0] {
                best = (i, j);
            }
        }
    }
    let saddle = crate::plot::last_closed_level(values, g.nu, g.nv, best)?;
    let top = values[best.1 * g.nu + best.0];
    for t in CONTOUR_FRACTIONS {
        panel.lines.extend(contours(
            values,
            g,
            saddle + t * (top - saddle),
            CONTOUR_COLOUR,
            1,
        ));
    }
    panel
        .lines
        .extend(contours(values, g, saddle, SADDLE_COLOUR, 2));
    panel.legend(
        Swatch::Line(CONTOUR_COLOUR),
        "|B| contours between the saddle and the point",
    );
    panel.legend(
        Swatch::Line(SADDLE_COLOUR),
        format!("last closed contour (saddle), {:.4} mT", saddle * 1e3),
    );
    if zoom {
        panel.range = Some([saddle - 0.5 * (top - saddle), top]);
        panel.above = Some([225, 225, 225]);
        panel.legend(Swatch::Patch([225, 225, 225]), "|B| above the point's");
    }
    Some(saddle)
}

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

/// The range spanned by the first and last samples of a pixel-centre grid (for contours).
fn sample_span(g: &PlaneGrid) -> ([f64; 2], [f64; 2]) {
    let a = g.coords(0, 0);
    let b = g.coords(g.nu - 1, g.nv - 1);
    ([a[0], b[0]], [a[1], b[1]])
}

/// Contour lines of `values` on grid `g` at `level`, as lines of one colour.
pub fn contours(values: &[f64], g: &PlaneGrid, level: f64, colour: Rgb, width: u32) -> Vec<Line> {
    let (u, v) = sample_span(g);
    contour_lines(values, g.nu, g.nv, u, v, level)
        .into_iter()
        .map(|points| Line {
            points,
            colour,
            width,
        })
        .collect()
}

pub(crate) fn arrows_of(
    actuator: &Actuator,
    g: &PlaneGrid,
    na: usize,
    colour: Rgb,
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

/// The in-plane component of the force pulling towards `cp` (plane coordinates), per grid
/// sample: its zero contour is the zero-force arc, beyond which robots are pushed away.
fn pull_towards(g: &PlaneGrid, forces: &[DVec3], cp: [f64; 2]) -> Vec<f64> {
    let mut out = Vec::with_capacity(forces.len());
    for j in 0..g.nv {
        for i in 0..g.nu {
            let f = forces[j * g.nu + i];
            let [u, v] = g.coords(i, j);
            let r = glam::DVec2::new(cp[0] - u, cp[1] - v);
            let fi = glam::DVec2::new(f.dot(g.plane.u), f.dot(g.plane.v));
            out.push(if f.is_finite() && r.length() > 0.0 {
                fi.dot(r / r.length())
            } else {
                f64::NAN
            });
        }
    }
    out
}

/// The in-plane part (normal `n` removed) of the force on a robot at each sample; NaN inside
/// a magnet the plane cuts, so that it is masked grey like the field maps.
fn in_plane_forces(
    actuator: &Actuator,
    pts: &[DVec3],
    samples: &[crate::physics::FieldSample],
    model: MagnetizationModel,
    volume: f64,
    n: DVec3,
) -> Vec<DVec3> {
    samples
        .iter()
        .zip(pts)
        .map(|(s, p)| {
            if actuator.contains(*p) {
                return DVec3::NAN;
            }
            let f = force(&model, volume, s);
            f - n * f.dot(n)
        })
        .collect()
}

fn has_masked(values: &[f64]) -> bool {
    values.iter().any(|v| v.is_nan())
}

/// |B| over a region of the xz-plane (y = 0) with normalised in-plane direction arrows of B
/// (Fig. 2); magnets masked grey. With a convergence point `mark` (position, |B| in T) the
/// point is marked with the closed contours around it ([`mark_maximum`]); `zoom` spans the
/// colours over the point's hill (values above it in light grey), so that the maximum within
/// the plane shows on a linear scale (Fig. 2(d)).
#[allow(clippy::too_many_arguments)]
pub fn field_magnitude_figure(
    evaluator: &mut Evaluator,
    actuator: &Actuator,
    title: &str,
    u: [f64; 2],
    v: [f64; 2],
    scale: Scale,
    mark: Option<(DVec3, f64)>,
    zoom: bool,
) -> Result<Figure, GpuError> {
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
    let mut panel = Panel {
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
        arrows: arrows_of(actuator, &g, 18, [255, 255, 255], |p| actuator.b(p)),
        axis_factor: 100.0,
        width: 560,
        ..Panel::default()
    };
    panel.legend(
        Swatch::Arrow([255, 255, 255]),
        "direction of B in the plane",
    );
    if let Some((c, b)) = mark {
        mark_maximum(&mut panel, &values, &g, [c.x, c.z], b, zoom);
    }
    if has_masked(&values) {
        panel.legend(Swatch::Patch(MASK), "magnet (cut by the plane)");
    }
    panel.values = values;
    Ok(panel.into())
}

/// The convergence point of an actuator in the xz-plane near the z axis (the paper's
/// [0, 0, 5.93] cm), if any.
pub fn convergence_point(actuator: &Actuator) -> Option<ConvergencePoint> {
    find_convergence_points(actuator, &Plane::xz(0.0), [-0.03, 0.03], [0.02, 0.10], 61)
        .into_iter()
        .min_by(|a, b| a.position.x.abs().total_cmp(&b.position.x.abs()))
}

/// Fig. 3 in two panels, because the two systems nearly cancel at the point (their sum is a
/// small fraction of either there, so on one scale its arrows vanish): (a) B of system 1 (red) and system 2 (blue) on one scale,
/// (b) their sum, |B| as colour and B as arrows on its own scale, with the convergence point,
/// where the sum's |B| peaks within the plane. The field is the f64 reference.
pub fn system_vectors_figure(system1: &Actuator, system2: &Actuator, centre: DVec3) -> Figure {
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
    let max_sum = samples
        .iter()
        .map(|s| (s.2 + s.3).length())
        .fold(0.0, f64::max);
    let arrow = |x: f64, z: f64, b: DVec3, colour: Rgb, scale: f64| Arrow {
        u: x,
        v: z,
        du: b.x,
        dv: b.z,
        colour,
        length: (b.length() * scale).max(2.0),
    };
    let mut a_arrows = Vec::new();
    let mut b_arrows = Vec::new();
    for &(x, z, b1, b2) in &samples {
        a_arrows.push(arrow(x, z, b1, RED, 36.0 / max));
        a_arrows.push(arrow(x, z, b2, BLUE, 36.0 / max));
        b_arrows.push(arrow(x, z, b1 + b2, [0, 0, 0], 36.0 / max_sum));
    }
    let cp = Marker {
        u: centre.x,
        v: centre.z,
        colour: CP_COLOUR,
        shape: Shape::Plus,
    };
    let mut left = Panel {
        u_range: u,
        v_range: v,
        u_label: "x (cm)".into(),
        v_label: "z (cm)".into(),
        title: "Fig. 3(a): B of the two systems".into(),
        arrows: a_arrows,
        markers: vec![cp],
        axis_factor: 100.0,
        width: 440,
        ..Panel::default()
    };
    left.legend(Swatch::Arrow(RED), "system 1");
    left.legend(Swatch::Arrow(BLUE), "system 2");
    left.legend(Swatch::Marker(CP_COLOUR, Shape::Plus), "convergence point");
    left.legend(
        Swatch::Arrow([90, 90, 90]),
        format!("longest arrow {:.2} mT", max * 1e3),
    );
    // The sum's |B| under its arrows, from the same f64 field.
    let g = grid(u, v, 160);
    let values: Vec<f64> = g
        .points()
        .iter()
        .map(|p| (system1.b(*p) + system2.b(*p)).length())
        .collect();
    let b_cp = (system1.b(centre) + system2.b(centre)).length();
    let mut right = Panel {
        nu: g.nu,
        nv: g.nv,
        u_range: u,
        v_range: v,
        u_label: "x (cm)".into(),
        v_label: "z (cm)".into(),
        title: "Fig. 3(b): their sum, the actuator's B".into(),
        bar_label: "|B| of the sum (mT)".into(),
        bar_factor: 1e3,
        arrows: b_arrows,
        axis_factor: 100.0,
        width: 440,
        ..Panel::default()
    };
    right.legend(Swatch::Arrow([0, 0, 0]), "system 1 + system 2");
    right.legend(
        Swatch::Arrow([90, 90, 90]),
        format!("longest arrow {:.3} mT", max_sum * 1e3),
    );
    mark_maximum(&mut right, &values, &g, [centre.x, centre.z], b_cp, true);
    right.values = values;
    Figure::row(vec![left, right])
}

/// Fig. 4: the in-plane force on the robot (magnitude as colour, µN; direction as arrows)
/// around the convergence point, with the zero-force arc: where the force has no component
/// towards the point (beyond it robots are pushed away).
pub fn force_figure(
    evaluator: &mut Evaluator,
    actuator: &Actuator,
    volume: f64,
    model: MagnetizationModel,
    centre: DVec3,
    radius_m: f64,
) -> Result<Figure, GpuError> {
    let u = [centre.x - 0.02, centre.x + 0.02];
    let v = [centre.z - 0.025, centre.z + 0.025];
    let g = grid(u, v, 400);
    let pts = g.points();
    let samples = evaluator.eval(&pts)?;
    let normal = g.plane.normal();
    let forces = in_plane_forces(actuator, &pts, &samples, model, volume, normal);
    let values: Vec<f64> = forces.iter().map(|f| f.length()).collect();
    let field_force = |p: DVec3| force(&model, volume, &actuator.field(p));
    let pull = pull_towards(&g, &forces, [centre.x, centre.z]);
    let mut panel = Panel {
        nu: g.nu,
        nv: g.nv,
        u_range: u,
        v_range: v,
        u_label: "x (cm)".into(),
        v_label: "z (cm)".into(),
        title: format!(
            "Fig. 4: in-plane force on a {:.0} µm robot around the convergence point",
            radius_m * 1e6
        ),
        bar_label: "|F| in the plane (µN)".into(),
        bar_factor: 1e6,
        scale: Scale::Log10,
        arrows: arrows_of(actuator, &g, 14, [255, 255, 255], field_force),
        lines: contours(&pull, &g, 0.0, ARC_COLOUR, 2),
        markers: vec![Marker {
            u: centre.x,
            v: centre.z,
            colour: CP_COLOUR,
            shape: Shape::Plus,
        }],
        axis_factor: 100.0,
        width: 480,
        ..Panel::default()
    };
    panel.legend(Swatch::Arrow([255, 255, 255]), "force direction");
    panel.legend(Swatch::Marker(CP_COLOUR, Shape::Plus), "convergence point");
    panel.legend(
        Swatch::Line(ARC_COLOUR),
        "zero-force arc: no pull towards the point",
    );
    if has_masked(&values) {
        panel.legend(Swatch::Patch(MASK), "magnet (cut by the plane)");
    }
    panel.values = values;
    Ok(panel.into())
}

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
    let pts = g.points();
    let samples = evaluator.eval(&pts)?;
    let n = ws.plane.normal();
    // Cells inside a magnet the plane cuts are drawn grey (NaN), as in the field maps.
    let forces = in_plane_forces(actuator, &pts, &samples, model, volume, n);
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
    let ([ul, vl], offset) = workspace_axes(&ws.plane);
    let mut panel = Panel {
        nu: g.nu,
        nv: g.nv,
        u_range: g.u_range,
        v_range: g.v_range,
        u_label: ul,
        v_label: vl,
        title: title.to_string(),
        bar_label: "|F| in the plane (µN)".into(),
        bar_factor: 1e6,
        scale: Scale::Log10,
        arrows: arrows_of(actuator, &g, 16, [200, 200, 200], field_force),
        dots,
        axis_factor: 100.0,
        width: 560,
        ..Panel::default()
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
        panel.markers.push(Marker {
            u: c[0],
            v: c[1],
            colour: CP_COLOUR,
            shape: Shape::Plus,
        });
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
    let ([ul, vl], offset) = workspace_axes(&ws.plane);
    let mut panel = Panel {
        values: values.to_vec(),
        nu: g.nu,
        nv: g.nv,
        u_range: g.u_range,
        v_range: g.v_range,
        u_label: ul,
        v_label: vl,
        title: title.to_string(),
        bar_label: "time to converge (s)".into(),
        axis_factor: 100.0,
        width: 560,
        lines: workspace_lines(ws)
            .into_iter()
            .map(|points| Line {
                points,
                colour: [0, 0, 0],
                width: 2,
            })
            .collect(),
        markers: cp
            .map(|c| Marker {
                u: c[0],
                v: c[1],
                colour: CP_COLOUR,
                shape: Shape::Plus,
            })
            .into_iter()
            .collect(),
        ..Panel::default()
    };
    panel.legend(Swatch::Patch(MASK), "never converged, or no robot fits");
    if cp.is_some() {
        panel.legend(Swatch::Marker(CP_COLOUR, Shape::Plus), "convergence point");
    }
    panel.legend(Swatch::Line([0, 0, 0]), "workspace outline");
    shift_panel(&mut panel, offset);
    panel.into()
}

/// The |B| heat map of `magswarm field`: log colour scale in mT, magnets masked grey,
/// normalised in-plane direction arrows of B (from the f64 reference), in the style of the
/// paper's Fig. 2, with the local maxima of |B| in the view (convergence points) marked.
#[allow(clippy::too_many_arguments)]
pub fn field_map_figure(
    scene: &Scene,
    grid: &PlaneGrid,
    display: (usize, usize),
    magnitude: &[f32],
    plane_desc: &str,
    u_label: &str,
    v_label: &str,
    maxima: &[ConvergencePoint],
) -> Figure {
    FieldMapFrame::new(scene, grid, display, plane_desc, u_label, v_label, maxima)
        .with_magnitude(magnitude)
}

/// Everything of the field map's figure but |B| itself: the panel with its arrows, markers and
/// legend, and which display samples lie inside a magnet. It depends only on the scene and the
/// grid, so `magswarm field` builds it while the map is evaluated and written (the magnet test
/// of up to 10^6 display samples and the maxima search are most of the figure's cost).
pub struct FieldMapFrame {
    panel: Panel,
    masked: Vec<bool>,
}

impl FieldMapFrame {
    /// The frame of the map of `grid` shown on `du x dv` display samples (nearest grid samples).
    pub fn new(
        scene: &Scene,
        grid: &PlaneGrid,
        (du, dv): (usize, usize),
        plane_desc: &str,
        u_label: &str,
        v_label: &str,
        maxima: &[ConvergencePoint],
    ) -> Self {
        let actuator: &Actuator = &scene.actuator;
        // Rows in parallel: the magnet test of up to 10^6 samples is most of building the figure.
        use rayon::prelude::*;
        let masked: Vec<bool> = (0..dv)
            .into_par_iter()
            .flat_map_iter(|j| {
                let gj = display_index(j, dv, grid.nv);
                (0..du)
                    .map(move |i| actuator.contains(grid.point(display_index(i, du, grid.nu), gj)))
            })
            .collect();
        let mut arrows = Vec::new();
        let (na, nb) = (
            16usize,
            ((16.0 * (grid.v_range[1] - grid.v_range[0]) / (grid.u_range[1] - grid.u_range[0]))
                .round() as usize)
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
        let mut panel = Panel {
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
            arrows,
            axis_factor: 100.0,
            width: 640,
            ..Panel::default()
        };
        panel.legend(
            Swatch::Arrow([255, 255, 255]),
            "direction of B in the plane",
        );
        for m in maxima {
            let q = m.position - grid.plane.origin;
            panel.markers.push(Marker {
                u: q.dot(grid.plane.u),
                v: q.dot(grid.plane.v),
                colour: CP_COLOUR,
                shape: Shape::Plus,
            });
        }
        if let Some(m) = maxima.first() {
            panel.legend(
                Swatch::Marker(CP_COLOUR, Shape::Plus),
                if maxima.len() == 1 {
                    format!(
                        "convergence point (max of |B| in the plane), {:.4} mT",
                        m.b_magnitude * 1e3
                    )
                } else {
                    format!("{} local maxima of |B| in the plane", maxima.len())
                },
            );
        }
        Self { panel, masked }
    }

    /// The figure, with `magnitude` (|B| on the display samples, row-major, T) as colour.
    pub fn with_magnitude(mut self, magnitude: &[f32]) -> Figure {
        self.panel.values = magnitude
            .iter()
            .zip(&self.masked)
            .map(|(&v, &inside)| if inside { f64::NAN } else { v as f64 })
            .collect();
        // Grey is a magnet cut by the plane (or a sample on a magnet's edge, where B is NaN).
        if has_masked(&self.panel.values) {
            self.panel
                .legend(Swatch::Patch(MASK), "magnet (cut by the plane)");
        }
        self.panel.into()
    }
}

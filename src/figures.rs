//! The paper's field figures (Fig. 2-4) and the swarm and basin figures, built from scenes:
//! heat maps of |B| with contours that show the convergence point as a maximum within the
//! plane, the field vectors of the two magnet systems and their sum, and the in-plane force
//! with the zero-force arc. Pure computation into [`Figure`]s; the CLI writes the files
//! (`docs/figures.md` says what each shows).

use glam::DVec3;

use crate::analysis::{find_convergence_points, refine_grid_maxima, ConvergencePoint, Plane};
use crate::engine::Evaluator;
use crate::fieldmap::display_index;
use crate::gpu::GpuError;
use crate::grid::PlaneGrid;
use crate::physics::{force, Actuator, MagnetizationModel};
use crate::plot::{
    contour_lines, Arrow, Figure, Line, Marker, Panel, Rgb, Scale, Shape, Swatch, MASK,
};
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

/// Spacing, in grid samples, of the nodes [`smooth_field_on_grid`] evaluates.
const NODE_STEP: usize = 4;

/// A smooth vector field `f` (evaluated in f64, on all cores) at every sample of `g`, for a
/// figure: evaluated at every 4th sample in each direction and interpolated between them
/// (bicubic Lagrange, per component), so a figure's 10^4-10^5 samples cost about 1/16 of
/// their f64 evaluations. The interpolation is checked, not assumed: `f` is evaluated exactly at
/// 256 samples midway between nodes (where the interpolation error is largest), and if any
/// differs from the interpolant by more than 1e-5 of the largest |f| there, or the view holds a
/// magnet (`inside` of any sample), or a node's value is not finite, every sample is
/// evaluated exactly instead. A 12 mm steering view of the default actuator's force, nodes
/// 0.4 mm apart: at most 2e-6 of the largest |F| at any sample (the unit test; with nodes twice
/// as far apart the check refuses and every sample is evaluated), under a colour level even
/// where |F| is 1 % of its largest on a log scale. Returns `f` per sample, row-major, NaN inside.
pub fn smooth_field_on_grid(
    g: &PlaneGrid,
    f: impl Fn(DVec3) -> DVec3 + Sync,
    inside: &[bool],
) -> Vec<DVec3> {
    use rayon::prelude::*;
    let (nu, nv) = (g.nu, g.nv);
    let exact = || -> Vec<DVec3> {
        (0..nu * nv)
            .into_par_iter()
            .with_min_len(256)
            .map(|k| {
                if inside[k] {
                    DVec3::NAN
                } else {
                    f(g.point(k % nu, k / nu))
                }
            })
            .collect()
    };
    // Nodes at sample indices -S, 0, S, 2S, ... past the last sample by 2S (the bicubic
    // stencil of the last cell).
    let s = NODE_STEP;
    let (mu, mv) = (nu.div_ceil(s) + 3, nv.div_ceil(s) + 3);
    if inside.iter().any(|&m| m) || nu < 2 * s || nv < 2 * s {
        return exact();
    }
    let node_point = |a: usize, b: usize| {
        let [u, v] = g.coords_at((a as f64 - 1.0) * s as f64, (b as f64 - 1.0) * s as f64);
        g.plane.point(u, v)
    };
    let nodes: Vec<Option<DVec3>> = (0..mu * mv)
        .into_par_iter()
        .with_min_len(64)
        .map(|k| {
            let v = f(node_point(k % mu, k / mu));
            v.is_finite().then_some(v)
        })
        .collect();
    let Some(nodes) = nodes.into_iter().collect::<Option<Vec<DVec3>>>() else {
        return exact();
    };
    // Cubic Lagrange weights of the four nodes at -1, 0, 1, 2 around t in [0, 1) (error of
    // order h^4; Catmull-Rom's is h^3, measured 8x worse here).
    let weights = |t: f64| {
        let (a, b, c, d) = (t + 1.0, t, t - 1.0, t - 2.0);
        [
            -b * c * d / 6.0,
            a * c * d / 2.0,
            -a * b * d / 2.0,
            a * b * c / 6.0,
        ]
    };
    let interpolate = |i: f64, j: f64| {
        // Node a holds sample index (a - 1) S.
        let (x, y) = (i / s as f64 + 1.0, j / s as f64 + 1.0);
        let (a, b) = (x.floor() as usize, y.floor() as usize);
        let (wx, wy) = (weights(x - a as f64), weights(y - b as f64));
        let mut out = DVec3::ZERO;
        for (q, wq) in wy.iter().enumerate() {
            for (p, wp) in wx.iter().enumerate() {
                out += nodes[(b + q - 1) * mu + (a + p - 1)] * (wp * wq);
            }
        }
        out
    };
    let values: Vec<DVec3> = (0..nu * nv)
        .into_par_iter()
        .with_min_len(1024)
        .map(|k| interpolate((k % nu) as f64, (k / nu) as f64))
        .collect();
    // The check: 256 samples midway between nodes, spread over the view.
    let checks: Vec<(usize, usize)> = (0..16)
        .flat_map(|b| (0..16).map(move |a| (a, b)))
        .map(|(a, b)| {
            let pick = |c: usize, n: usize| ((c * n / 16) / s * s + s / 2).min(n - 1);
            (pick(a, nu), pick(b, nv))
        })
        .collect();
    let errors: Vec<(f64, f64)> = checks
        .par_iter()
        .map(|&(i, j)| {
            let e = f(g.point(i, j));
            ((e - values[j * nu + i]).length(), e.length())
        })
        .collect();
    let scale = errors.iter().map(|e| e.1).fold(0.0, f64::max);
    if errors.iter().all(|e| e.0 <= 1e-5 * scale) {
        values
    } else {
        exact()
    }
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
pub fn field_map_figure(
    actuator: &Actuator,
    scene_name: Option<&str>,
    grid: &PlaneGrid,
    display: (usize, usize),
    magnitude: &[f32],
    plane_desc: &str,
    (u_label, v_label): (&str, &str),
) -> Figure {
    FieldMapFrame::new(
        actuator, scene_name, grid, display, plane_desc, u_label, v_label,
    )
    .with_magnitude(magnitude)
}

/// Which of the `du x dv` display samples of `grid` (nearest grid samples, row-major) lie
/// inside or on a magnet: exactly `actuator.contains` of each, tested only where the sample
/// lies within a magnet's bounding sphere (a magnet covers a small part of a map's view, and
/// the full test of 10^5-10^6 samples against every magnet was a third of the figure's cost).
pub fn inside_magnets(
    actuator: &Actuator,
    grid: &PlaneGrid,
    (du, dv): (usize, usize),
) -> Vec<bool> {
    let plane = &grid.plane;
    // Each magnet's bounding sphere cut by the plane: centre (cs, ct) in plane coordinates and
    // squared radius; padded by 1e-9 of the radius so that rounding never drops a sample that
    // `contains` would count (the exact test decides).
    let discs: Vec<(usize, f64, f64, f64)> = actuator
        .magnets
        .iter()
        .enumerate()
        .filter_map(|(k, m)| {
            let r = 0.5 * m.dimension.length() * (1.0 + 1e-9) + 1e-15;
            let q = m.position - plane.origin;
            let (cs, ct) = (q.dot(plane.u), q.dot(plane.v));
            let d = q - plane.u * cs - plane.v * ct;
            let r2 = r * r - d.length_squared();
            (r2 >= 0.0).then_some((k, cs, ct, r2))
        })
        .collect();
    use rayon::prelude::*;
    (0..dv)
        .into_par_iter()
        .flat_map_iter(|j| {
            let gj = display_index(j, dv, grid.nv);
            let t = grid.coords(0, gj)[1];
            let row: Vec<(usize, f64, f64)> = discs
                .iter()
                .filter(|&&(_, _, ct, r2)| (t - ct) * (t - ct) <= r2)
                .map(|&(k, cs, ct, r2)| (k, cs, r2 - (t - ct) * (t - ct)))
                .collect();
            (0..du).map(move |i| {
                let gi = display_index(i, du, grid.nu);
                let s = grid.coords(gi, gj)[0];
                row.iter().any(|&(k, cs, w2)| {
                    (s - cs) * (s - cs) <= w2 && actuator.magnets[k].contains(grid.point(gi, gj))
                })
            })
        })
        .collect()
}

/// Everything of the field map's figure that does not depend on |B|: the panel with its
/// arrows and legend, and which display samples lie inside a magnet. It depends only on the
/// scene and the grid, so `magswarm field` builds it while the map is evaluated and written.
pub struct FieldMapFrame {
    panel: Panel,
    masked: Vec<bool>,
    actuator: Actuator,
    grid: PlaneGrid,
}

impl FieldMapFrame {
    /// The frame of the map of `grid` shown on `du x dv` display samples (nearest grid
    /// samples), of `actuator` from the scene named `scene_name` (the title's name).
    pub fn new(
        actuator: &Actuator,
        scene_name: Option<&str>,
        grid: &PlaneGrid,
        (du, dv): (usize, usize),
        plane_desc: &str,
        u_label: &str,
        v_label: &str,
    ) -> Self {
        let masked = inside_magnets(actuator, grid, (du, dv));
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
        let name = scene_name.unwrap_or("scene").to_string();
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
        Self {
            panel,
            masked,
            actuator: actuator.clone(),
            grid: *grid,
        }
    }

    /// The local maxima of |B| in the view, outside the magnets: every display sample above its
    /// eight neighbours (of the map's own |B|, magnets masked) refined by Newton's method on the
    /// f64 field ([`refine_grid_maxima`]), largest first.
    pub fn maxima(&self, values: &[f64]) -> Vec<ConvergencePoint> {
        let (du, dv, g) = (self.panel.nu, self.panel.nv, &self.grid);
        refine_grid_maxima(
            &self.actuator,
            &g.plane,
            (g.u_range, g.v_range),
            (du, dv),
            |i, j| g.coords(display_index(i, du, g.nu), display_index(j, dv, g.nv)),
            values,
        )
        .into_iter()
        .filter(|m| !self.actuator.contains(m.position))
        .collect()
    }

    /// The figure, with `magnitude` (|B| on the display samples, row-major, T) as colour and
    /// its maxima marked.
    pub fn with_magnitude(mut self, magnitude: &[f32]) -> Figure {
        self.panel.values = magnitude
            .iter()
            .zip(&self.masked)
            .map(|(&v, &inside)| if inside { f64::NAN } else { v as f64 })
            .collect();
        let maxima = self.maxima(&self.panel.values);
        let plane = &self.grid.plane;
        for m in &maxima {
            let q = m.position - plane.origin;
            self.panel.markers.push(Marker {
                u: q.dot(plane.u),
                v: q.dot(plane.v),
                colour: CP_COLOUR,
                shape: Shape::Plus,
            });
        }
        if let Some(m) = maxima.first() {
            self.panel.legend(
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
        // Grey is a magnet cut by the plane (or a sample on a magnet's edge, where B is NaN).
        if has_masked(&self.panel.values) {
            self.panel
                .legend(Swatch::Patch(MASK), "magnet (cut by the plane)");
        }
        self.panel.into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::magnet::CuboidMagnet;
    use crate::rng::SplitMix64;
    use glam::{DQuat, DVec3};

    /// The interpolated force of a steering figure is the f64 force within 1e-5 of the
    /// largest |F| at every sample (the check inside asks that at 256 samples); a field with a
    /// kink in the view, and a view with a magnet, are evaluated exactly at every sample.
    #[test]
    fn smooth_fields_are_interpolated_within_their_check_and_others_evaluated() {
        let scene = crate::scene::Scene::default_scene();
        let actuator = &scene.actuator;
        let cp = convergence_point(actuator).expect("the default actuator's point");
        let c = cp.position;
        let grid = PlaneGrid {
            plane: Plane::xz(0.0),
            u_range: [c.x - 0.006, c.x + 0.006],
            v_range: [c.z - 0.004, c.z + 0.008],
            nu: 120,
            nv: 130,
        };
        let model = MagnetizationModel::SaturatedAligned { ms: 4.8e5 };
        let f = |p: DVec3| {
            let f = force(&model, 1e-11, &actuator.field(p));
            f - DVec3::Y * f.y
        };
        let none = vec![false; grid.len()];
        let smooth = smooth_field_on_grid(&grid, f, &none);
        let exact: Vec<DVec3> = grid.points().into_iter().map(f).collect();
        let top = exact.iter().map(|v| v.length()).fold(0.0, f64::max);
        let worst = smooth
            .iter()
            .zip(&exact)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, f64::max);
        println!(
            "interpolated force: worst error {:.2e} of the largest |F|",
            worst / top
        );
        assert!(worst <= 1e-5 * top, "{worst:e} of {top:e}");
        assert!(
            smooth != exact,
            "the field was not interpolated (the test would mean nothing)"
        );
        // A kink (|x| through the middle of the view): the check sees it, all evaluated.
        let kink = |p: DVec3| DVec3::new((p.x - c.x).abs(), 1.0, 0.0);
        let got = smooth_field_on_grid(&grid, kink, &none);
        let want: Vec<DVec3> = grid.points().into_iter().map(kink).collect();
        assert_eq!(got, want);
        // A magnet in the view: evaluated everywhere, NaN inside.
        let mut inside = none.clone();
        inside[grid.len() / 2] = true;
        let got = smooth_field_on_grid(&grid, f, &inside);
        assert!(got[grid.len() / 2].is_nan());
        assert_eq!(got[..grid.len() / 2], exact[..grid.len() / 2]);
    }

    /// The bounding-sphere shortcut of [`inside_magnets`] changes nothing: on random magnets
    /// (random sizes, centres and orientations) and random planes, many through the magnets,
    /// it marks exactly the display samples that `Actuator::contains` marks.
    #[test]
    fn magnet_mask_is_the_full_containment_test() {
        let mut rng = SplitMix64::fresh("magnet mask");
        let mut r = move |lo: f64, hi: f64| lo + (hi - lo) * rng.unit();
        let mut marked = 0usize;
        for _ in 0..40 {
            let magnets = (0..1 + (r(0.0, 6.0) as usize))
                .map(|_| CuboidMagnet {
                    dimension: DVec3::new(r(0.002, 0.03), r(0.002, 0.03), r(0.002, 0.03)),
                    polarization: DVec3::new(0.0, 0.0, 1.2),
                    position: DVec3::new(r(-0.03, 0.03), r(-0.01, 0.01), r(-0.03, 0.03)),
                    orientation: DQuat::from_euler(
                        glam::EulerRot::XYZ,
                        r(-3.2, 3.2),
                        r(-3.2, 3.2),
                        r(-3.2, 3.2),
                    ),
                })
                .collect();
            let actuator = Actuator { magnets };
            let plane = Plane::new(
                DVec3::new(r(-0.01, 0.01), r(-0.01, 0.01), r(-0.01, 0.01)),
                DVec3::new(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0)),
                DVec3::new(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0)),
            )
            .expect("random axes are not parallel");
            let (nu, nv) = (r(20.0, 90.0) as usize, r(20.0, 90.0) as usize);
            let grid = PlaneGrid {
                plane,
                u_range: [r(-0.06, -0.01), r(0.01, 0.06)],
                v_range: [r(-0.06, -0.01), r(0.01, 0.06)],
                nu,
                nv,
            };
            let display = (r(10.0, nu as f64) as usize, r(10.0, nv as f64) as usize);
            let fast = inside_magnets(&actuator, &grid, display);
            let full: Vec<bool> = (0..display.1)
                .flat_map(|j| (0..display.0).map(move |i| (i, j)))
                .map(|(i, j)| {
                    actuator.contains(grid.point(
                        display_index(i, display.0, grid.nu),
                        display_index(j, display.1, grid.nv),
                    ))
                })
                .collect();
            assert_eq!(fast, full);
            marked += full.iter().filter(|&&m| m).count();
        }
        // A plane on a magnet's face: every sample of the face is on the surface, `contains`.
        let cube = Actuator {
            magnets: vec![CuboidMagnet {
                dimension: DVec3::splat(0.01),
                polarization: DVec3::new(0.0, 0.0, 1.2),
                position: DVec3::ZERO,
                orientation: DQuat::IDENTITY,
            }],
        };
        let face = PlaneGrid {
            plane: Plane::new(DVec3::new(0.0, 0.0, 0.005), DVec3::X, DVec3::Y).unwrap(),
            u_range: [-0.005, 0.005],
            v_range: [-0.005, 0.005],
            nu: 16,
            nv: 16,
        };
        assert!(inside_magnets(&cube, &face, (16, 16)).iter().all(|&m| m));
        // The test means something only if the planes cut magnets.
        assert!(marked > 100, "only {marked} samples inside magnets");
    }
}

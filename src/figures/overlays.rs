//! What the field figures draw over a heat map: the convergence point as a maximum (its
//! contours and saddle), contours, force arrows and the smooth field they are drawn from.

use glam::DVec3;

use super::*;
use crate::grid::PlaneGrid;
use crate::physics::{force, Actuator, MagnetizationModel};
use crate::plot::{contour_lines, Arrow, Line, Panel, Rgb, Shape, Swatch};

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
    panel.markers.push(cp_marker(cp));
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

/// A panel of the xz-plane over `u` x `v` (m), axes in cm, with `g`'s samples where it shows a
/// map (the paper's figures, Fig. 2-4).
pub(super) fn xz_panel(u: [f64; 2], v: [f64; 2], g: Option<&PlaneGrid>, title: String) -> Panel {
    Panel {
        nu: g.map_or(1, |g| g.nu),
        nv: g.map_or(1, |g| g.nv),
        u_range: u,
        v_range: v,
        u_label: "x (cm)".into(),
        v_label: "z (cm)".into(),
        title,
        axis_factor: 100.0,
        ..Panel::default()
    }
}

pub(super) fn grid(u: [f64; 2], v: [f64; 2], n: usize) -> PlaneGrid {
    let nv = ((n as f64) * (v[1] - v[0]) / (u[1] - u[0]))
        .round()
        .max(2.0) as usize;
    PlaneGrid::xz(u, v, n, nv)
}

/// The range spanned by the first and last samples of a pixel-centre grid (for contours).
pub(super) fn sample_span(g: &PlaneGrid) -> ([f64; 2], [f64; 2]) {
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
pub(super) fn pull_towards(g: &PlaneGrid, forces: &[DVec3], cp: [f64; 2]) -> Vec<f64> {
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

/// The in-plane part (the grid plane's normal removed) of the force on a robot at every
/// sample of `g`, its field from `evaluator`; NaN inside a magnet the plane cuts, so that it
/// is masked grey like the field maps.
pub(super) fn in_plane_forces(
    evaluator: &mut crate::engine::Evaluator,
    actuator: &Actuator,
    g: &PlaneGrid,
    model: MagnetizationModel,
    volume: f64,
) -> Result<Vec<DVec3>, crate::gpu::GpuError> {
    let pts = g.points();
    let samples = evaluator.eval(&pts)?;
    let n = g.plane.normal();
    let forces = samples.iter().zip(&pts).map(|(s, p)| {
        if actuator.contains(*p) {
            return DVec3::NAN;
        }
        let f = force(&model, volume, s);
        f - n * f.dot(n)
    });
    Ok(forces.collect())
}

/// Spacing, in grid samples, of the nodes [`smooth_field_on_grid`] evaluates.
pub(super) const NODE_STEP: usize = 4;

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

pub(super) fn has_masked(values: &[f64]) -> bool {
    values.iter().any(|v| v.is_nan())
}

//! The heat map of a field map (`field`): its frame, the magnets it cuts, its figure.

use super::*;
use crate::analysis::{refine_grid_maxima, ConvergencePoint};
use crate::fieldmap::display_index;
use crate::grid::PlaneGrid;
use crate::physics::Actuator;
use crate::plot::{Arrow, Figure, Panel, Scale, Shape, Swatch, MASK};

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
            self.panel
                .markers
                .push(cp_marker([q.dot(plane.u), q.dot(plane.v)]));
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

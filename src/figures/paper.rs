//! The paper's field figures: |B| over a plane (Fig. 2, 3), the two systems' field vectors
//! (Fig. 2) and the in-plane force with its zero-force arc (Fig. 4).

use glam::DVec3;

use super::*;
use crate::analysis::{find_convergence_points, ConvergencePoint, Plane};
use crate::engine::Evaluator;
use crate::gpu::GpuError;
use crate::physics::{force, Actuator, MagnetizationModel};
use crate::plot::{Arrow, Figure, Panel, Rgb, Scale, Shape, Swatch, MASK};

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
        bar_label: "|B| (mT)".into(),
        bar_factor: 1e3,
        scale,
        arrows: arrows_of(actuator, &g, 18, [255, 255, 255], |p| actuator.b(p)),
        width: 560,
        ..xz_panel(u, v, Some(&g), title.into())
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
    let cp = cp_marker([centre.x, centre.z]);
    let mut left = Panel {
        arrows: a_arrows,
        markers: vec![cp],
        width: 440,
        ..xz_panel(u, v, None, "Fig. 3(a): B of the two systems".into())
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
        bar_label: "|B| of the sum (mT)".into(),
        bar_factor: 1e3,
        arrows: b_arrows,
        width: 440,
        ..xz_panel(
            u,
            v,
            Some(&g),
            "Fig. 3(b): their sum, the actuator's B".into(),
        )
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
    let forces = in_plane_forces(evaluator, actuator, &g, model, volume)?;
    let values: Vec<f64> = forces.iter().map(|f| f.length()).collect();
    let field_force = |p: DVec3| force(&model, volume, &actuator.field(p));
    let pull = pull_towards(&g, &forces, [centre.x, centre.z]);
    let title = format!(
        "Fig. 4: in-plane force on a {:.0} µm robot around the convergence point",
        radius_m * 1e6
    );
    let mut panel = Panel {
        bar_label: "|F| in the plane (µN)".into(),
        bar_factor: 1e6,
        scale: Scale::Log10,
        arrows: arrows_of(actuator, &g, 14, [255, 255, 255], field_force),
        lines: contours(&pull, &g, 0.0, ARC_COLOUR, 2),
        markers: vec![cp_marker([centre.x, centre.z])],
        width: 480,
        ..xz_panel(u, v, Some(&g), title)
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

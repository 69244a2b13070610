//! Geometry of the sweep's constraints: the least distance between a magnet (a rotated box)
//! and the workspace's bounding rectangle, and a magnet's corners.

use glam::DVec3;

use crate::physics::CuboidMagnet;
use crate::swarm::model::Workspace;

/// The eight corners of a magnet, actuator frame.
pub fn corners(m: &CuboidMagnet) -> [DVec3; 8] {
    let h = m.dimension * 0.5;
    let mut out = [DVec3::ZERO; 8];
    for (k, c) in out.iter_mut().enumerate() {
        let s = DVec3::new(
            if k & 1 == 0 { -h.x } else { h.x },
            if k & 2 == 0 { -h.y } else { h.y },
            if k & 4 == 0 { -h.z } else { h.z },
        );
        *c = m.position + m.orientation * s;
    }
    out
}

fn project_box(m: &CuboidMagnet, p: DVec3) -> DVec3 {
    let h = m.dimension * 0.5;
    let local = m.to_local(p).clamp(-h, h);
    m.position + m.orientation * local
}

fn project_rect(ws: &Workspace, p: DVec3) -> DVec3 {
    let [hu, hv] = ws.boundary.half_extent();
    let q = ws.to_plane(p);
    ws.from_plane(DVec3::new(q.x.clamp(-hu, hu), q.y.clamp(-hv, hv), 0.0))
}

/// The least distance between magnet `m` and the workspace's bounding rectangle (in its
/// plane), m; 0 where they meet. Alternating projections between the two convex sets
/// (von Neumann / Cheney-Goldstein: for disjoint closed convex sets the iterates converge to
/// a pair of nearest points), stopped when a step moves less than 1e-12 m.
pub fn clearance(m: &CuboidMagnet, ws: &Workspace) -> f64 {
    let mut q = project_rect(ws, m.position);
    let mut p = project_box(m, q);
    for _ in 0..10_000 {
        let q2 = project_rect(ws, p);
        let p2 = project_box(m, q2);
        let moved = (q2 - q).length() + (p2 - p).length();
        q = q2;
        p = p2;
        if moved < 1e-12 {
            break;
        }
    }
    (p - q).length()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;
    use glam::DQuat;

    #[test]
    fn clearance_matches_closed_forms() {
        let scene = Scene::paper_scene();
        let ws = &scene.swarm.as_ref().unwrap().workspace;
        // The workspace: y = 0, x in +-15 mm, z in 49..69 mm.
        // A box straight below it: the gap is the distance from its top face to z = 49 mm.
        let below = CuboidMagnet::axis_aligned(
            DVec3::new(0.02, 0.02, 0.01),
            DVec3::Z,
            DVec3::new(0.0, 0.0, 0.01),
        );
        assert!((clearance(&below, ws) - 0.034).abs() < 1e-9);
        // Beside a corner, off the plane: the distance to the edge point (15, 0, 49) mm from
        // the box corner (20, 5, 44) mm, sqrt(3) * 5 mm.
        let corner = CuboidMagnet::axis_aligned(
            DVec3::splat(0.01),
            DVec3::Z,
            DVec3::new(0.025, 0.01, 0.039),
        );
        let want = 3f64.sqrt() * 0.005;
        assert!(
            (clearance(&corner, ws) - want).abs() < 1e-9,
            "{}",
            clearance(&corner, ws)
        );
        // A 10 mm cube rotated 45 degrees about y, centred under the middle: an edge points
        // up, at the centre's height plus half the face diagonal, 5 mm * sqrt(2).
        let mut rot = below;
        rot.dimension = DVec3::splat(0.01);
        rot.orientation = DQuat::from_rotation_y(std::f64::consts::FRAC_PI_4);
        let top = 0.01 + 0.005 * 2f64.sqrt();
        assert!((clearance(&rot, ws) - (0.049 - top)).abs() < 1e-9);
        // Cutting the rectangle: 0.
        let through =
            CuboidMagnet::axis_aligned(DVec3::splat(0.01), DVec3::Z, DVec3::new(0.0, 0.0, 0.06));
        assert_eq!(clearance(&through, ws), 0.0);
        // The paper actuator's magnets clear the workspace by several mm.
        for m in &scene.actuator.magnets {
            let c = clearance(m, ws);
            assert!(c > 0.02 && c < 0.05, "{c}");
        }
    }

    #[test]
    fn corners_of_a_rotated_box_keep_their_distances() {
        let mut m = CuboidMagnet::axis_aligned(
            DVec3::new(0.02, 0.01, 0.004),
            DVec3::Z,
            DVec3::new(0.1, -0.2, 0.3),
        );
        m.orientation = DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 0.7);
        let c = corners(&m);
        let centre = c.iter().sum::<DVec3>() / 8.0;
        assert!((centre - m.position).length() < 1e-15);
        assert!(((c[1] - c[0]).length() - 0.02).abs() < 1e-15);
        assert!(((c[2] - c[0]).length() - 0.01).abs() < 1e-15);
        assert!(((c[4] - c[0]).length() - 0.004).abs() < 1e-15);
    }
}

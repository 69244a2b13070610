//! Where robots may start: the checks a start position must pass (not in or touching a magnet,
//! in the plane or slab, inside the boundary, off the posts) and random starts that pass them.
//! Used by the scene reader (explicit and random starts), the basin (one start per cell) and
//! anything that places robots.

use glam::DVec3;

use super::model::{Confinement, Workspace};
use crate::physics::Actuator;
use crate::rng::SplitMix64;

/// Why a robot of radius `radius` may not start at `p` (inside or touching a magnet, off the
/// plane or slab, outside the boundary, on a post), or None.
pub fn start_problem(p: DVec3, radius: f64, ws: &Workspace, actuator: &Actuator) -> Option<String> {
    for (i, m) in actuator.magnets.iter().enumerate() {
        if m.distance_to(p) < radius {
            return Some(format!("lies inside or touches actuator.magnet[{i}]"));
        }
    }
    let q = ws.to_plane(p);
    let [lo, hi] = ws.w_limits(radius);
    if q.z < lo - 1e-9 || q.z > hi + 1e-9 {
        return Some(match ws.confinement {
            Confinement::Plane => format!(
                "is {:.3e} m off the workspace plane; robots held in the plane start in it",
                q.z
            ),
            Confinement::Slab { .. } => format!("is outside the slab (w = {:.3e} m)", q.z),
        });
    }
    if !ws.boundary.holds(q.x, q.y, radius) {
        return Some(format!(
            "(plane coordinates u = {:.4e}, v = {:.4e} m) is outside the workspace boundary",
            q.x, q.y
        ));
    }
    for (k, o) in ws.obstacles.iter().enumerate() {
        let d = ((q.x - o.center[0]).powi(2) + (q.y - o.center[1]).powi(2)).sqrt();
        if d < o.radius + radius {
            return Some(format!("overlaps workspace obstacle {k}"));
        }
    }
    None
}

/// `count` starts drawn uniformly in the plane-coordinate region `u` x `v` of `ws`, each
/// redrawn (up to 1000 times) until [`start_problem`] accepts it. Err(k): no place for robot k.
pub fn random_starts(
    ws: &Workspace,
    actuator: &Actuator,
    radius: f64,
    u: [f64; 2],
    v: [f64; 2],
    count: usize,
    rng: &mut SplitMix64,
) -> Result<Vec<DVec3>, usize> {
    let mut starts = Vec::with_capacity(count);
    for k in 0..count {
        let p = (0..1000)
            .map(|_| {
                ws.from_plane(DVec3::new(
                    u[0] + (u[1] - u[0]) * rng.unit(),
                    v[0] + (v[1] - v[0]) * rng.unit(),
                    0.0,
                ))
            })
            .find(|p| start_problem(*p, radius, ws, actuator).is_none())
            .ok_or(k)?;
        starts.push(p);
    }
    Ok(starts)
}

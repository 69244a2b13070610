//! Perturbation magnets (Fig. 15, 16) in a world, in the one form every engine evaluates.
//!
//! A magnet fixed in the base frame at `p_m` with rotation `R_m` sits in the actuator frame at
//! `c = R_act^T (p_m - a0 - e)`, turned by `R_act^T R_m` (the actuator only translates, so the
//! turn is fixed for a world). The robot's field point is `origin + shift + P q` (`P q` the
//! plane vector of its plane coordinates `q`, [`plane_vector`]), so the magnet's field there is
//! that of the same magnet centred at zero at `(origin + shift - c) + P q`. The world hands out
//! the centred magnets once ([`World::disturbance_magnets`]) and the offsets
//! `origin + shift - c` per step ([`World::disturbance_offsets`]), which the robot's own motion
//! does not change: the host's per-step loop, the segments' f64 twin and the steering kernels
//! (in float32, shaders/steer_step.wgsl) then take the same sum, and a segment may run through a
//! magnet's arrival or removal without the host (docs/gpu.md, "Steering between exposures").

use glam::{DQuat, DVec3};

use super::World;
use crate::physics::far_field::{gl_orders, NEAR_SWITCH_SIZES};
use crate::physics::{CuboidMagnet, FieldSample};
use crate::steer::spec::Disturbance;
use crate::swarm::model::Workspace;

/// `u q.x + v q.y + n q.z`: plane coordinates `q` as an actuator-frame vector (the kernels'
/// `sp.eu * q.x + sp.ev * q.y + sp.en * q.z`).
pub fn plane_vector(ws: &Workspace, q: DVec3) -> DVec3 {
    ws.plane.u * q.x + ws.plane.v * q.y + ws.plane.normal() * q.z
}

/// The field at plane point `q` of the perturbation magnets `centred`
/// ([`World::disturbance_magnets`]) whose offsets at this step are `offsets` (`None`: that
/// magnet is away), summed in order; `None` when every magnet is away.
pub fn disturbance_sum(
    ws: &Workspace,
    centred: &[CuboidMagnet],
    offsets: &[Option<DVec3>],
    q: DVec3,
) -> Option<FieldSample> {
    let near = centred.iter().zip(offsets).map(|(m, o)| o.map(|o| (*m, o)));
    sum_of(ws, near, q)
}

/// [`disturbance_sum`] of the magnets as they come: (centred magnet, offset) of each magnet
/// near, `None` for each away.
fn sum_of(
    ws: &Workspace,
    near: impl Iterator<Item = Option<(CuboidMagnet, DVec3)>>,
    q: DVec3,
) -> Option<FieldSample> {
    let pq = plane_vector(ws, q);
    let mut sum: Option<FieldSample> = None;
    for (m, o) in near.flatten() {
        let g = m.field(o + pq);
        let acc = sum.get_or_insert(FieldSample::ZERO);
        acc.b += g.b;
        acc.jacobian += g.jacobian;
    }
    sum
}

impl World<'_> {
    /// The scene's perturbation magnets, in its order, with the times they are near.
    fn perturbation_magnets(&self) -> impl Iterator<Item = (&CuboidMagnet, f64, f64)> {
        self.s.spec.disturbances.iter().filter_map(|d| match d {
            Disturbance::Magnet { magnet, on, off } => Some((magnet, *on, *off)),
            Disturbance::Workspace { .. } => None,
        })
    }

    /// How many perturbation magnets the scene has: the slots of
    /// [`Self::disturbance_offsets`].
    pub fn disturbance_count(&self) -> usize {
        self.perturbation_magnets().count()
    }

    /// The perturbation magnets in this world's actuator frame, centred at its origin (the
    /// module's rule), in the scene's order.
    pub fn disturbance_magnets(&self) -> Vec<CuboidMagnet> {
        self.perturbation_magnets()
            .map(|(m, _, _)| self.centred(m))
            .collect()
    }

    /// Magnet `m` centred at the origin of this world's actuator frame and turned into it.
    fn centred(&self, m: &CuboidMagnet) -> CuboidMagnet {
        CuboidMagnet {
            position: DVec3::ZERO,
            orientation: DQuat::from_mat3(&self.r_act.transpose()) * m.orientation,
            ..*m
        }
    }

    /// Per perturbation magnet (`out[i]`, the scene's order) at this step: the offset
    /// `origin + shift - c` from its centre to the robot's field point less the robot's plane
    /// vector, while it is near (`on <= t < off`); `None` while it is away.
    pub fn disturbance_offsets(&self, out: &mut [Option<DVec3>]) {
        for (slot, (m, on, off)) in out.iter_mut().zip(self.perturbation_magnets()) {
            *slot = self.offset_while_near(m, on, off);
        }
    }

    /// Magnet `m`'s offset now while it is near (`on <= t < off`), else `None`.
    fn offset_while_near(&self, m: &CuboidMagnet, on: f64, off: f64) -> Option<DVec3> {
        let t = self.time();
        (t >= on && t < off).then(|| self.offset_of(m))
    }

    /// Magnet `m`'s offset now, near or not (the effector's translation cancels out of it: the
    /// magnet and the workspace are both fixed in the base, the workspace's motion aside).
    fn offset_of(&self, m: &CuboidMagnet) -> DVec3 {
        let a = self.a0 + self.eff.pos;
        let o = self.s.ctx.workspace.plane.origin + self.field_shift();
        o - self.r_act.transpose() * (m.position - a)
    }

    /// Per perturbation magnet, the Gauss-Legendre orders of the dipole sum that the kernels
    /// take beyond `NEAR_SWITCH_SIZES` of it (the float32 closed form loses digits there, as the
    /// actuator's does: docs/gpu.md, "The float32 trap and the far field"): those its nearest
    /// possible field point needs for 1e-5 relative (`gl_orders`), the workspace's box at the
    /// magnet's offset now, brought nearer by every workspace motion of the scene in full.
    pub fn disturbance_orders(&self) -> Vec<[u32; 3]> {
        let ws = &self.s.ctx.workspace;
        let h = ws.half_box();
        let moved: f64 = self
            .s
            .spec
            .disturbances
            .iter()
            .map(|d| match d {
                Disturbance::Workspace { displacement, .. } => displacement.length(),
                Disturbance::Magnet { .. } => 0.0,
            })
            .sum();
        self.perturbation_magnets()
            .map(|(m, _, _)| {
                let o = ws.vector_to_plane(self.offset_of(m));
                let nearest = (o + (-o).clamp(-h, h)).length() - moved;
                gl_orders(m, nearest.max(NEAR_SWITCH_SIZES * m.size()))
            })
            .collect()
    }

    /// The field of the perturbation magnets near now at the robot (actuator frame; `None`
    /// when none is), by the module's rule: [`disturbance_sum`] of the magnets' centred
    /// records and offsets, made here one magnet at a time (the CPU path calls it every step).
    pub(super) fn disturbance_field(&self) -> Option<FieldSample> {
        let near = self.perturbation_magnets().map(|(m, on, off)| {
            self.offset_while_near(m, on, off)
                .map(|o| (self.centred(m), o))
        });
        sum_of(&self.s.ctx.workspace, near, self.state.q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::CuboidMagnet;

    /// The centred magnet at the offset plus the plane vector is the magnet at its own place
    /// seen from the field point: the same field to rounding, for a turned plane and magnet.
    #[test]
    fn a_centred_magnet_at_its_offset_is_the_magnet_in_place() {
        let scene = crate::scene::Scene::default_scene();
        let mut ws = scene
            .swarm
            .expect("the default scene has a swarm")
            .workspace;
        ws.plane.u = DVec3::new(0.0, 0.6, 0.8);
        ws.plane.v = DVec3::new(1.0, 0.0, 0.0);
        ws.plane.origin = DVec3::new(0.001, -0.002, 0.06);
        let magnet = CuboidMagnet {
            position: DVec3::new(0.002, 0.001, 0.065),
            orientation: DQuat::from_rotation_y(0.4),
            dimension: DVec3::new(1e-3, 2e-3, 1.5e-3),
            polarization: DVec3::new(0.1, 0.0, 1.2),
        };
        let q = DVec3::new(3e-4, -7e-4, 0.0);
        let shift = DVec3::new(-1e-4, 2e-4, 5e-5);
        let p = ws.from_plane(q) + shift;
        let direct = magnet.field(p);
        let centred = CuboidMagnet {
            position: DVec3::ZERO,
            ..magnet
        };
        let offset = ws.plane.origin + shift - magnet.position;
        let g = disturbance_sum(&ws, &[centred, centred], &[Some(offset), None], q).unwrap();
        let rel = (g.b - direct.b).length() / direct.b.length();
        assert!(rel < 1e-12, "B differs by {rel}");
        let largest = |m: glam::DMat3| m.to_cols_array().iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let jrel = largest(g.jacobian - direct.jacobian) / largest(direct.jacobian);
        assert!(jrel < 1e-10, "the Jacobian differs by {jrel}");
        assert!(disturbance_sum(&ws, &[centred], &[None], q).is_none());
    }
}

//! Many designs' swarms in one GPU run (design sweeps; docs/sweeps.md, "Batched
//! basins"): the magnets of every design in one array and the robots of design `d` in slots
//! `[d P, (d + 1) P)`, `P` a whole number of groups of 64, so that one dispatch per step
//! advances every design and small designs stop paying the per-dispatch cost one by one.
//!
//! Plain f64 and free of GPU types: the layout and the CPU twin of the batched field kernel
//! (`batch_field_main` in shaders/swarm.wgsl).

use glam::DVec3;

use super::run::SwarmSetup;
use super::step::RobotState;
use crate::physics::far_field::{field_by_mode, gl_orders, FieldMode, NEAR_SWITCH_SIZES};
use crate::physics::{Actuator, FieldSample};

/// Robots per group of the kernels (a design's block is a whole number of groups).
pub const GROUP: usize = 64;

/// Where one design lives in a batched run.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignSlot {
    /// Its first magnet in the batched actuator.
    pub first_magnet: usize,
    /// Its magnets.
    pub magnets: usize,
    /// Its robots (the first of its block; the rest of the block are copies of its first
    /// robot, advanced and then dropped).
    pub robots: usize,
    /// Its convergence point, plane coordinates (None: no robot counts as converged).
    pub cp: Option<DVec3>,
}

/// Why designs cannot share one run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BatchError {
    /// No designs.
    #[error("a batch needs at least one design")]
    Empty,
    /// A design without robots or magnets.
    #[error("design {0} of the batch has no robots or no magnets")]
    Degenerate(usize),
    /// Designs whose workspaces, time steps or robots differ: they need runs of their own.
    #[error("design {design} of the batch differs from design 0 in {what}; batched designs share the workspace, the simulation settings and the robots")]
    Incompatible {
        /// The design.
        design: usize,
        /// What differs.
        what: &'static str,
    },
}

/// Every design's magnets and robots laid out for one run.
#[derive(Debug, Clone)]
pub struct BatchLayout {
    /// Every design's magnets, design after design.
    pub actuator: Actuator,
    /// Every design's robots, each design's block padded to `per_design` robots; the step
    /// settings are design 0's (the same for all but the convergence point, which each
    /// design's [`DesignSlot`] holds).
    pub setup: SwarmSetup,
    /// Robots per design block: a multiple of [`GROUP`].
    pub per_design: usize,
    /// The designs, in order.
    pub designs: Vec<DesignSlot>,
}

impl BatchLayout {
    /// Lays out `designs` (each an actuator and the set-up of its robots, made by
    /// [`SwarmSetup::prepare`] from one swarm spec): they must agree in everything but the
    /// actuator and the convergence point.
    pub fn new(designs: &[(&Actuator, &SwarmSetup)]) -> Result<Self, BatchError> {
        let (_, s0) = designs.first().ok_or(BatchError::Empty)?;
        let per_design = designs
            .iter()
            .map(|(_, s)| s.initial.len())
            .max()
            .unwrap_or(0)
            .div_ceil(GROUP)
            * GROUP;
        let mut actuator = Actuator {
            magnets: Vec::new(),
        };
        let mut setup = SwarmSetup {
            ctx: s0.ctx.clone(),
            pops: s0.pops.clone(),
            pop_of: Vec::with_capacity(designs.len() * per_design),
            initial: Vec::with_capacity(designs.len() * per_design),
        };
        setup.ctx.cp = None;
        let mut slots = Vec::with_capacity(designs.len());
        for (d, (a, s)) in designs.iter().enumerate() {
            if s.initial.is_empty() || a.magnets.is_empty() {
                return Err(BatchError::Degenerate(d));
            }
            if let Some(what) = difference(s0, s) {
                return Err(BatchError::Incompatible { design: d, what });
            }
            slots.push(DesignSlot {
                first_magnet: actuator.magnets.len(),
                magnets: a.magnets.len(),
                robots: s.initial.len(),
                cp: s.ctx.cp,
            });
            actuator.magnets.extend_from_slice(&a.magnets);
            for k in 0..per_design {
                let j = if k < s.initial.len() { k } else { 0 };
                setup.initial.push(s.initial[j]);
                setup.pop_of.push(s.pop_of[j]);
            }
        }
        Ok(Self {
            actuator,
            setup,
            per_design,
            designs: slots,
        })
    }

    /// The design of slot `i`.
    pub fn design_of(&self, i: usize) -> &DesignSlot {
        &self.designs[i / self.per_design]
    }

    /// The magnets of design `d`, as an actuator.
    pub fn design_actuator(&self, d: usize) -> Actuator {
        let s = &self.designs[d];
        Actuator {
            magnets: self.actuator.magnets[s.first_magnet..s.first_magnet + s.magnets].to_vec(),
        }
    }

    /// The Gauss-Legendre orders of the batched kernel's dipole sums ([`far_orders`] of the
    /// run's magnets, every design's together).
    pub fn far_orders(&self) -> [u32; 3] {
        far_orders(&self.actuator, &self.setup.ctx.workspace)
    }

    /// Splits the run's states (in robot order) into each design's own robots.
    pub fn split(&self, states: &[RobotState]) -> Vec<Vec<RobotState>> {
        self.designs
            .iter()
            .enumerate()
            .map(|(d, s)| states[d * self.per_design..d * self.per_design + s.robots].to_vec())
            .collect()
    }
}

/// The Gauss-Legendre orders per local axis of a kernel that evaluates every robot's field
/// directly with one order triple (the batched field, the fused many-step kernel): for each
/// magnet, the orders its nearest workspace point beyond the switch needs (1e-5 relative,
/// `gl_orders`), then the largest per axis over the magnets, so that the kernel can be
/// specialised to one triple; farther points get at least the orders they need.
pub fn far_orders(actuator: &Actuator, ws: &super::model::Workspace) -> [u32; 3] {
    far_orders_shifted(actuator, ws, DVec3::ZERO, DVec3::ZERO)
}

/// [`far_orders`] for field points that are workspace points shifted by any vector whose
/// plane coordinates lie in the box `lo..=hi` (a steering world's field point moves with its
/// arm: `World::field_point`): the workspace's box is widened by it.
pub fn far_orders_shifted(
    actuator: &Actuator,
    ws: &super::model::Workspace,
    lo: DVec3,
    hi: DVec3,
) -> [u32; 3] {
    let h = ws.half_box();
    let mut out = [1u32; 3];
    for m in &actuator.magnets {
        let q = ws.to_plane(m.position);
        let nearest = q.clamp(lo - h, hi + h);
        let d = (q - nearest).length().max(NEAR_SWITCH_SIZES * m.size());
        for (o, n) in out.iter_mut().zip(gl_orders(m, d)) {
            *o = (*o).max(n);
        }
    }
    out
}

/// The bounding box, in plane coordinates, of actuator-frame shifts (`lo..=hi`; empty, lo
/// above hi, without any): the box [`far_orders_shifted`] widens the workspace by.
pub fn shift_box(
    ws: &super::model::Workspace,
    shifts: impl IntoIterator<Item = DVec3>,
) -> (DVec3, DVec3) {
    shifts.into_iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), s| {
            let q = ws.vector_to_plane(s);
            (lo.min(q), hi.max(q))
        },
    )
}

/// What keeps two set-ups out of one batch (None: they can share it): everything but the
/// convergence point and the robots' starts must agree.
pub fn difference(a: &SwarmSetup, b: &SwarmSetup) -> Option<&'static str> {
    let mut ca = a.ctx.clone();
    let mut cb = b.ctx.clone();
    ca.cp = None;
    cb.cp = None;
    if ca != cb {
        return Some("the workspace or the simulation settings");
    }
    if a.pops != b.pops {
        return Some("the robots' populations");
    }
    None
}

/// The CPU twin of `batch_field_main`: at every robot of `layout` (states in robot order),
/// the field of its own design's magnets, each by the closed form inside the switch and the
/// dipole sum of the run's orders ([`BatchLayout::far_orders`]) beyond it. f64.
pub fn batched_field(layout: &BatchLayout, states: &[RobotState]) -> Vec<FieldSample> {
    let ws = &layout.setup.ctx.workspace;
    let mode = FieldMode::Mixed(layout.far_orders());
    states
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let d = layout.design_of(i);
            let p = ws.from_plane(s.q);
            let mut sum = FieldSample::ZERO;
            for m in &layout.actuator.magnets[d.first_magnet..d.first_magnet + d.magnets] {
                sum += field_by_mode(m, p, mode);
            }
            sum
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;

    fn design(shift: f64, robots: usize) -> (Actuator, SwarmSetup) {
        let scene = Scene::default_scene();
        let mut a = scene.actuator.clone();
        for m in &mut a.magnets {
            m.position.x += shift;
        }
        let mut spec = scene.swarm.unwrap();
        let starts: Vec<DVec3> = (0..robots)
            .map(|k| {
                spec.workspace
                    .from_plane(DVec3::new(1e-4 * k as f64, 0.0, 0.0))
            })
            .collect();
        spec.populations.truncate(1);
        let pop = spec.populations[0].with_starts(starts);
        let (setup, _) = SwarmSetup::prepare(&a, &spec, Some(std::slice::from_ref(&pop)));
        (a, setup)
    }

    #[test]
    fn designs_get_whole_groups_their_own_magnets_and_their_robots_back() {
        let (a0, s0) = design(0.0, 70);
        let (a1, s1) = design(0.002, 5);
        let b = BatchLayout::new(&[(&a0, &s0), (&a1, &s1)]).unwrap();
        assert_eq!(b.per_design, 128);
        assert_eq!(b.setup.initial.len(), 256);
        assert_eq!(
            b.actuator.magnets.len(),
            a0.magnets.len() + a1.magnets.len()
        );
        assert_eq!(b.designs[1].first_magnet, a0.magnets.len());
        assert_eq!(b.design_actuator(1).magnets, a1.magnets);
        assert_eq!(b.design_of(127).first_magnet, 0);
        assert_eq!(b.design_of(128).first_magnet, a0.magnets.len());
        // Padding repeats the design's first robot.
        assert_eq!(b.setup.initial[128 + 5].q, s1.initial[0].q);
        let parts = b.split(&b.setup.initial);
        assert_eq!(parts[0].len(), 70);
        assert_eq!(parts[1].len(), 5);
        assert_eq!(parts[1][4].q, s1.initial[4].q);
    }

    #[test]
    fn the_twin_sums_only_the_robots_own_design_and_matches_the_exact_field() {
        let (a0, s0) = design(0.0, 3);
        let (a1, s1) = design(0.004, 3);
        let b = BatchLayout::new(&[(&a0, &s0), (&a1, &s1)]).unwrap();
        let f = batched_field(&b, &b.setup.initial);
        let ws = &b.setup.ctx.workspace;
        for (i, (a, base)) in [(&a0, 0), (&a1, b.per_design)].into_iter().enumerate() {
            for k in 0..3 {
                let p = ws.from_plane(b.setup.initial[base + k].q);
                let want = a.field(p);
                let got = &f[base + k];
                // The Gauss-Legendre rules are chosen for 1e-5 relative per magnet.
                let rel = (got.b - want.b).length() / want.b.length();
                assert!(rel < 1e-4, "design {i} robot {k}: {rel:e}");
            }
        }
        // The two designs' fields differ (each sees its own magnets only).
        assert!((f[0].b - f[b.per_design].b).length() > 1e-3 * f[0].b.length());
    }

    #[test]
    fn designs_of_other_workspaces_or_robots_are_refused() {
        let (a0, s0) = design(0.0, 3);
        let (a1, mut s1) = design(0.0, 3);
        s1.ctx.dt *= 2.0;
        let e = BatchLayout::new(&[(&a0, &s0), (&a1, &s1)]).unwrap_err();
        assert!(e.to_string().contains("design 1"), "{e}");
        let (a2, mut s2) = design(0.0, 3);
        s2.pops[0].radius *= 2.0;
        assert!(matches!(
            BatchLayout::new(&[(&a0, &s0), (&a2, &s2)]),
            Err(BatchError::Incompatible { design: 1, .. })
        ));
        assert_eq!(BatchLayout::new(&[]).unwrap_err(), BatchError::Empty);
    }
}

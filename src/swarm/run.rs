//! A swarm run: the set-up shared by both engines, the f64 CPU engine, and the loop that
//! records frames. The GPU engine is `gpu::swarm::SwarmRun`; both advance the same
//! [`step_robot`] equations.

use glam::DVec3;
use rayon::prelude::*;

use super::field_tiles::FieldTiles;
use super::model::{Population, SwarmSpec, Workspace};
use super::step::{step_robot, PopConstants, RobotState, StepContext};
use crate::analysis::convergence::{find_convergence_points, ConvergencePoint};
use crate::physics::{Actuator, CuboidMagnet, FieldSample};

/// Everything both engines need: the step context, per-population constants, each robot's
/// population and its initial state.
#[derive(Debug, Clone)]
pub struct SwarmSetup {
    /// Shared step settings.
    pub ctx: StepContext,
    /// Constants per population.
    pub pops: Vec<PopConstants>,
    /// Population of each robot.
    pub pop_of: Vec<u32>,
    /// Initial states (at rest).
    pub initial: Vec<RobotState>,
}

impl SwarmSetup {
    /// The largest robot's radius, m.
    pub fn max_radius(&self) -> f64 {
        self.pops.iter().map(|p| p.radius).fold(0.0, f64::max)
    }

    /// The magnets of `actuator` the workspace cuts (for the largest robot): the magnets a
    /// robot can touch, which the step treats as obstacles.
    pub fn obstacle_magnets(&self, actuator: &Actuator) -> Vec<CuboidMagnet> {
        self.ctx
            .workspace
            .magnets_cut(actuator, self.max_radius())
            .into_iter()
            .map(|i| actuator.magnets[i])
            .collect()
    }
}

/// The convergence point of the workspace: the local maximum of |B| within the workspace
/// plane and boundary (f64, docs/conventions.md) nearest the workspace origin.
pub fn workspace_convergence_point(
    actuator: &Actuator,
    ws: &Workspace,
) -> Option<ConvergencePoint> {
    let [hu, hv] = ws.boundary.half_extent();
    let found = find_convergence_points(actuator, &ws.plane, [-hu, hu], [-hv, hv], 61);
    found
        .into_iter()
        .filter(|c| ws.boundary.holds(c.plane_coords[0], c.plane_coords[1], 0.0))
        .min_by(|a, b| {
            let da = a.plane_coords[0].hypot(a.plane_coords[1]);
            let db = b.plane_coords[0].hypot(b.plane_coords[1]);
            da.total_cmp(&db)
        })
}

impl SwarmSetup {
    /// A run of `spec` in `actuator`'s field: the robots of `populations` (the spec's own
    /// with `None`) in the spec's medium and workspace, and the workspace's convergence point,
    /// found here ([`workspace_convergence_point`]; `None` when the workspace holds none, and
    /// then no robot can count as converged).
    pub fn prepare(
        actuator: &Actuator,
        spec: &SwarmSpec,
        populations: Option<&[Population]>,
    ) -> (Self, Option<ConvergencePoint>) {
        let cp = workspace_convergence_point(actuator, &spec.workspace);
        let at = cp.as_ref().map(|c| c.position);
        let setup = Self::with_populations(spec, populations.unwrap_or(&spec.populations), at);
        (setup, cp)
    }

    /// The set-up of `spec`'s populations, with the convergence point `cp` (actuator frame).
    pub fn new(spec: &SwarmSpec, cp: Option<DVec3>) -> Self {
        Self::with_populations(spec, &spec.populations, cp)
    }

    /// The set-up of `pops` (instead of the spec's own) in `spec`'s medium and workspace.
    pub fn with_populations(spec: &SwarmSpec, pops: &[Population], cp: Option<DVec3>) -> Self {
        let ws = &spec.workspace;
        let sim = &spec.simulation;
        let ctx = StepContext::of(spec, cp);
        let mut pop_of = Vec::new();
        let mut initial = Vec::new();
        for (k, p) in pops.iter().enumerate() {
            for s in &p.starts {
                pop_of.push(k as u32);
                let q = ws.to_plane(*s);
                let inside = ctx.cp.is_some_and(|cp| (q - cp).length() < ctx.tolerance);
                initial.push(RobotState {
                    q,
                    vel: DVec3::ZERO,
                    t_enter: if inside { 0.0 } else { -1.0 },
                });
            }
        }
        Self {
            ctx,
            pops: pops
                .iter()
                .map(|p| PopConstants::new(p, &spec.medium, sim))
                .collect(),
            pop_of,
            initial,
        }
    }
}

/// The f64 CPU engine: the field from the closed form at every robot, every step, on all
/// cores (the reference); or, as the twin of the GPU's interpolated mode, from the closed form
/// at the nodes of a [`FieldTiles`] tiling, interpolated.
pub struct CpuSwarm {
    /// Current states.
    pub states: Vec<RobotState>,
    steps_done: u64,
    tiles: Option<(FieldTiles, Vec<DVec3>)>,
}

impl CpuSwarm {
    /// Starts from `setup.initial`, evaluating the field at every robot.
    pub fn new(setup: &SwarmSetup) -> Self {
        Self {
            states: setup.initial.clone(),
            steps_done: 0,
            tiles: None,
        }
    }

    /// Starts from `setup.initial`, interpolating the field over `tiles`.
    pub fn interpolated(setup: &SwarmSetup, tiles: FieldTiles) -> Self {
        let nodes = tiles.node_points(&setup.ctx.workspace);
        Self {
            tiles: Some((tiles, nodes)),
            ..Self::new(setup)
        }
    }

    /// Steps taken so far.
    pub fn steps_done(&self) -> u64 {
        self.steps_done
    }

    /// Advances every robot by `steps` steps.
    pub fn advance(&mut self, actuator: &Actuator, setup: &SwarmSetup, steps: u64) {
        // Magnets the workspace cuts are obstacles (usually none).
        let cut = setup.obstacle_magnets(actuator);
        for _ in 0..steps {
            let step = self.steps_done as u32;
            let ws = &setup.ctx.workspace;
            let node_values: Option<(&FieldTiles, Vec<FieldSample>)> = self
                .tiles
                .as_ref()
                .map(|(t, nodes)| (t, nodes.par_iter().map(|p| actuator.field(*p)).collect()));
            self.states
                .par_iter_mut()
                .zip(setup.pop_of.par_iter())
                .enumerate()
                .for_each(|(i, (s, &pop))| {
                    let field = match &node_values {
                        Some((t, values)) => t.interpolate(values, s.q),
                        None => actuator.field(ws.from_plane(s.q)),
                    };
                    step_robot(
                        &setup.ctx,
                        &setup.pops[pop as usize],
                        &field,
                        &cut,
                        s,
                        i as u32,
                        step,
                    );
                });
            self.steps_done += 1;
        }
    }
}

/// A robot's state in the actuator frame: position and velocity.
pub fn to_actuator(ws: &Workspace, s: &RobotState) -> (DVec3, DVec3) {
    let (u, v, n) = (ws.plane.u, ws.plane.v, ws.plane.normal());
    (ws.from_plane(s.q), u * s.vel.x + v * s.vel.y + n * s.vel.z)
}

/// Times to converge of the robots that are converged at the end (t_enter >= 0), sorted.
pub fn convergence_times(states: &[RobotState]) -> Vec<f64> {
    let mut t: Vec<f64> = states
        .iter()
        .filter(|s| s.t_enter >= 0.0)
        .map(|s| s.t_enter)
        .collect();
    t.sort_by(f64::total_cmp);
    t
}

/// The `p`-quantile (0..1) of sorted values by linear interpolation; None when empty.
pub fn quantile(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let x = p.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let i = x.floor() as usize;
    let j = (i + 1).min(sorted.len() - 1);
    Some(sorted[i] + (sorted[j] - sorted[i]) * (x - i as f64))
}

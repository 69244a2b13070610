//! The design records of a swarm run (`Design` in shaders/swarm.wgsl) and the workspace tilings
//! they point to. A run of one design has one record and the run's tiling. A batched run
//! (docs/sweeps.md, "Batched basins") gives every design its own tiling, planned for its own
//! magnets alone, and its own block of nodes, so that a design's field, and with it its rows,
//! do not depend on the designs batched with it; the fused kernel with tiles reads a robot's
//! tiling from its design's record.

use glam::DVec3;

use super::super::error::GpuError;
use super::super::layout::GpuDesign;
use super::f4;
use crate::physics::Actuator;
use crate::swarm::batch::{far_orders, BatchLayout};
use crate::swarm::field_tiles::{FieldTiles, MAX_TILE_NODES};
use crate::swarm::model::{FieldEvaluation, Workspace};
use crate::swarm::run::SwarmSetup;

/// The tilings of a run's designs and where each design's nodes start.
#[derive(Debug, Clone)]
pub(super) struct RunTiles {
    /// Per design its tiling (one for a run of one design).
    pub tilings: Vec<FieldTiles>,
    /// Per design its first node after the run's `node_first`.
    pub node_base: Vec<usize>,
}

impl RunTiles {
    /// The tiling of a run of one design.
    pub fn one(t: FieldTiles) -> Self {
        Self {
            tilings: vec![t],
            node_base: vec![0],
        }
    }

    /// Node points of every design in all.
    pub fn n_nodes(&self) -> usize {
        self.tilings.iter().map(FieldTiles::n_nodes).sum()
    }

    /// Every design's node points in the actuator frame, design after design; w = the design.
    pub fn node_points(&self, ws: &Workspace) -> Vec<[f32; 4]> {
        let mut out = Vec::with_capacity(self.n_nodes());
        for (d, t) in self.tilings.iter().enumerate() {
            out.extend(t.node_points(ws).iter().map(|p| f4(*p, d as f64)));
        }
        out
    }
}

/// Design `d`'s own magnets.
fn design_actuator(layout: &BatchLayout, d: usize) -> Actuator {
    let s = &layout.designs[d];
    Actuator {
        magnets: layout.actuator.magnets[s.first_magnet..s.first_magnet + s.magnets].to_vec(),
    }
}

/// Every design's tiling under `mode` (None: the field directly at every robot, as when any
/// design has no tiling that meets the bound under `auto`); `interpolated` without a tiling
/// for some design is an error, as for a run of one design.
pub(super) fn batch_tiles(
    layout: &BatchLayout,
    ws: &Workspace,
    mode: FieldEvaluation,
    min_radius: f64,
) -> Result<Option<RunTiles>, GpuError> {
    let mut tilings = Vec::with_capacity(layout.designs.len());
    for d in 0..layout.designs.len() {
        match FieldTiles::for_run(&design_actuator(layout, d), ws, mode, min_radius) {
            Some(t) => tilings.push(t),
            None if mode == FieldEvaluation::Interpolated => {
                return Err(GpuError::NoTiling {
                    max_nodes: MAX_TILE_NODES,
                })
            }
            None => return Ok(None),
        }
    }
    let mut node_base = Vec::with_capacity(tilings.len());
    let mut next = 0;
    for t in &tilings {
        node_base.push(next);
        next += t.n_nodes();
    }
    if next > MAX_TILE_NODES {
        // More nodes than one run should hold: the designs' fields directly instead.
        return Ok(None);
    }
    Ok(Some(RunTiles { tilings, node_base }))
}

/// A tiling's fields of a design record (zeros without one).
fn tile_fields(t: Option<(&FieldTiles, usize)>) -> ([f32; 4], [u32; 4]) {
    match t {
        None => ([0.0; 4], [1, 1, 1, 0]),
        Some((t, base)) => {
            let inv = |x: f64| if x > 0.0 { (1.0 / x) as f32 } else { 0.0 };
            (
                [inv(t.size[0]), inv(t.size[1]), inv(t.size[2]), 0.0],
                [
                    t.counts[0] as u32,
                    t.counts[1] as u32,
                    t.counts[2] as u32,
                    base as u32,
                ],
            )
        }
    }
}

/// The run's design records: one per design of `batch`, else one for the run's magnets
/// (`n_magnets`, convergence point record `cp`).
pub(super) fn design_records(
    batch: Option<&BatchLayout>,
    tiles: Option<&RunTiles>,
    setup: &SwarmSetup,
    n_magnets: usize,
    cp: [f32; 4],
) -> Vec<GpuDesign> {
    let tiling = |d: usize| tiles.map(|t| (&t.tilings[d], t.node_base[d]));
    match batch {
        Some(b) => b
            .designs
            .iter()
            .enumerate()
            .map(|(d, s)| {
                let (tile_scale, tiles) = tile_fields(tiling(d));
                let o = far_orders(&design_actuator(b, d), &setup.ctx.workspace);
                GpuDesign {
                    cp: f4(s.cp.unwrap_or(DVec3::ZERO), setup.ctx.tolerance),
                    magnets: [
                        s.first_magnet as u32,
                        s.magnets as u32,
                        u32::from(s.cp.is_some()),
                        0,
                    ],
                    tile_scale,
                    tiles,
                    orders: [o[0], o[1], o[2], 0],
                }
            })
            .collect(),
        None => {
            let (tile_scale, tiles) = tile_fields(tiling(0));
            vec![GpuDesign {
                cp,
                magnets: [0, n_magnets as u32, u32::from(setup.ctx.cp.is_some()), 0],
                tile_scale,
                tiles,
                orders: [0; 4],
            }]
        }
    }
}

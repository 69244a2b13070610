//! Structs shared with WGSL: `#[repr(C)]`, `Pod`, and checked against naga's layout of the
//! shader's struct of the same name by `tests/gpu_layout.rs`. Keep each in sync with the
//! struct named in its comment.

use bytemuck::{Pod, Zeroable};
use glam::DMat3;

use crate::physics::CuboidMagnet;

/// One magnet, as `Magnet` in shaders/cuboid.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuMagnet {
    /// Column 0 of R (local -> parent); w = size (largest edge), m.
    pub rot_x: [f32; 4],
    /// Column 1 of R.
    pub rot_y: [f32; 4],
    /// Column 2 of R.
    pub rot_z: [f32; 4],
    /// Centre, m.
    pub center: [f32; 4],
    /// Half edge lengths in units of size.
    pub half: [f32; 4],
    /// Polarization in the local frame, T.
    pub pol: [f32; 4],
}

impl GpuMagnet {
    /// Rounds a magnet to the GPU's float32.
    pub fn from_magnet(m: &CuboidMagnet) -> Self {
        let r = DMat3::from_quat(m.orientation);
        let size = m.size();
        let v4 = |v: glam::DVec3, w: f64| [v.x as f32, v.y as f32, v.z as f32, w as f32];
        Self {
            rot_x: v4(r.x_axis, size),
            rot_y: v4(r.y_axis, 0.0),
            rot_z: v4(r.z_axis, 0.0),
            center: v4(m.position, 0.0),
            half: v4(0.5 * m.dimension / size, 0.0),
            pol: v4(m.polarization, 0.0),
        }
    }

    /// Every magnet of `actuator` at a stride of `stride` bytes (a multiple of the device's
    /// uniform offset alignment, so that each record can be bound alone as a uniform).
    pub fn aligned_records(actuator: &crate::physics::Actuator, stride: usize) -> Vec<u8> {
        assert!(
            stride >= std::mem::size_of::<Self>(),
            "stride below the record"
        );
        let mut out = vec![0u8; actuator.magnets.len() * stride];
        for (i, m) in actuator.magnets.iter().enumerate() {
            let g = Self::from_magnet(m);
            let b = bytemuck::bytes_of(&g);
            out[i * stride..i * stride + b.len()].copy_from_slice(b);
        }
        out
    }

    /// Every magnet of `actuator`, packed (a storage array of `Magnet`).
    pub fn packed_records(actuator: &crate::physics::Actuator) -> Vec<u8> {
        actuator
            .magnets
            .iter()
            .flat_map(|m| bytemuck::bytes_of(&Self::from_magnet(m)).to_vec())
            .collect()
    }
}

/// Uniforms of one field dispatch, as `DispatchParams` in shaders/field.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
pub struct DispatchParams {
    /// Points in the chunk.
    pub n_points: u32,
    /// Work items (workgroups) in this dispatch.
    pub n_items: u32,
    /// Workgroups along x of the 2D dispatch.
    pub groups_x: u32,
    /// Where the tiles' node slots begin in the node buffer (in vec4), after every group's
    /// (shaders/field.wgsl, `tile_nodes_main`); 0 where a dispatch has no tiles.
    pub tile_base: u32,
}

/// Uniforms of the derived-quantities kernel, as `DeriveParams` in shaders/derive.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct DeriveParams {
    /// Fixed moment, A m^2 (model 1).
    pub moment: [f32; 4],
    /// Points.
    pub n_points: u32,
    /// 0 saturated aligned, 1 fixed moment, 2 linear soft.
    pub model: u32,
    /// Robot volume, m^3.
    pub volume: f32,
    /// Saturation magnetisation, A/m.
    pub ms: f32,
    /// chi_eff / mu0 (model 2).
    pub chi_over_mu0: f32,
    /// Workgroups along x.
    pub groups_x: u32,
    /// Padding.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
}

/// Uniforms of the swarm kernels, as `SwarmParams` in shaders/swarm.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct SwarmParams {
    /// Workspace plane origin, actuator frame, m.
    pub origin: [f32; 4],
    /// In-plane axis u.
    pub eu: [f32; 4],
    /// In-plane axis v.
    pub ev: [f32; 4],
    /// Normal u x v.
    pub en: [f32; 4],
    /// Convergence point in plane coordinates; w = tolerance, m.
    pub cp: [f32; 4],
    /// Half size u (or circle radius), half size v, friction mu, half gap, m.
    pub bound: [f32; 4],
    /// Low corner of the tiled box, plane coordinates, m.
    pub tile_lo: [f32; 4],
    /// 1 / tile size per axis, 1/m (0 across a plane).
    pub tile_scale: [f32; 4],
    /// Tiles along u, v, w; w: nodes per tile across the slab.
    pub tile_counts: [u32; 4],
    /// Robots.
    pub n_robots: u32,
    /// Posts.
    pub n_obstacles: u32,
    /// Magnets.
    pub n_magnets: u32,
    /// Bit 0 slab, 1 circle, 2 overdamped, 3 brownian, 4 has a convergence point, 5 field
    /// interpolated over tiles.
    pub flags: u32,
    /// Low 32 bits of the seed.
    pub seed_lo: u32,
    /// High 32 bits of the seed.
    pub seed_hi: u32,
    /// Workgroups along x of the 2D robot dispatch.
    pub groups_x: u32,
    /// Items per (magnet, mode) list.
    pub list_stride: u32,
    /// Time step, s.
    pub dt: f32,
    /// Field work lists in all.
    pub n_lists: u32,
    /// Work items per workgroup of the field pipelines (lists are padded to a multiple).
    pub items_per_group: u32,
    /// Index of the dummy group that pads lists (beyond the last point).
    pub dummy_group: u32,
    /// First tile node in the points buffer (n_points without tiles).
    pub node_first: u32,
    /// Points: robots, the padding of their last group, tile nodes.
    pub n_points: u32,
    /// Batched runs (many designs, one dispatch): groups of 64 robots per design; 0: one
    /// design, every group's (`Design` record 0).
    pub groups_per_design: u32,
    /// Padding.
    pub pad1: u32,
}

/// One design of a run, as `Design` in shaders/swarm.wgsl: its magnets and its convergence
/// point (docs/sweeps.md, "Batched basins"). A run of one design has one record.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuDesign {
    /// Convergence point in plane coordinates, m; w = tolerance, m.
    pub cp: [f32; 4],
    /// First magnet, magnets, 1 if the design has a convergence point, unused.
    pub magnets: [u32; 4],
    /// Its tiling when interpolating: 1 / tile size per axis, 1/m (0 across a plane); unused.
    pub tile_scale: [f32; 4],
    /// Tiles along u, v, w; its first node after the run's `node_first`.
    pub tiles: [u32; 4],
    /// Batched runs with tiles: the far orders of its nodes' field; unused.
    pub orders: [u32; 4],
}

/// One robot population, as `Population` in shaders/swarm.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuPopulation {
    /// Fixed moment, A m^2; w = model (0 saturated, 1 fixed moment, 2 linear soft).
    pub moment: [f32; 4],
    /// Gravity + buoyancy, N; w = radius, m.
    pub weight: [f32; 4],
    /// Volume m^3, ms A/m, chi_eff / mu0, 1 / gamma.
    pub mag: [f32; 4],
    /// exp(-dt / tau), tau (1 - exp(-dt / tau)), sigma_v, noise_a.
    pub motion: [f32; 4],
    /// noise_b; rest unused.
    pub noise: [f32; 4],
}

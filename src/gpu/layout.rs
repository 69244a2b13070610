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
    /// Padding to 16 bytes.
    pub _pad: u32,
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

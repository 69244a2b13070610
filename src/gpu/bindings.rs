//! The bindings of every kernel, by name: one table per shader of (WGSL variable, binding,
//! access). Drivers build layouts and bind groups from these names
//! ([`super::pipeline::layout_entries`], [`super::pipeline::bind_group`]), and
//! `tests/gpu_layout.rs` checks every table against naga's reading of its shader, both ways.

/// How a kernel accesses a binding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// `var<uniform>`.
    Uniform,
    /// `var<storage, read>`.
    Read,
    /// `var<storage, read_write>`.
    ReadWrite,
}

/// One binding of group 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Binding {
    /// The WGSL variable.
    pub name: &'static str,
    /// Its `@binding`.
    pub index: u32,
    /// Its access.
    pub access: Access,
}

const fn b(name: &'static str, index: u32, access: Access) -> Binding {
    Binding {
        name,
        index,
        access,
    }
}

/// shaders/field.wgsl.
pub mod field {
    use super::{b, Access::*, Binding};
    /// `DispatchParams` of the dispatch.
    pub const PARAMS: u32 = 0;
    /// The magnet of the dispatch.
    pub const MAGNET: u32 = 1;
    /// The dispatch's work items.
    pub const ITEMS: u32 = 2;
    /// The points.
    pub const POINTS: u32 = 3;
    /// Field sums, accumulated over magnets.
    pub const OUT: u32 = 4;
    /// Interpolation node values.
    pub const NODES: u32 = 5;
    /// The table.
    pub const TABLE: [Binding; 6] = [
        b("params", PARAMS, Uniform),
        b("magnet", MAGNET, Uniform),
        b("items", ITEMS, Read),
        b("points", POINTS, Read),
        b("out", OUT, ReadWrite),
        b("nodes", NODES, ReadWrite),
    ];
}

/// shaders/derive.wgsl.
pub mod derive {
    use super::{b, Access::*, Binding};
    /// `DeriveParams`.
    pub const PARAMS: u32 = 0;
    /// The field kernel's values.
    pub const FIELD: u32 = 1;
    /// The derived values.
    pub const DERIVED: u32 = 2;
    /// The table.
    pub const TABLE: [Binding; 3] = [
        b("dp", PARAMS, Uniform),
        b("field", FIELD, Read),
        b("derived", DERIVED, ReadWrite),
    ];
}

/// shaders/swarm.wgsl.
pub mod swarm {
    use super::{b, Access::*, Binding};
    /// `SwarmParams`.
    pub const PARAMS: u32 = 0;
    /// Every magnet, packed.
    pub const MAGNETS: u32 = 1;
    /// The step clock.
    pub const CLOCK: u32 = 2;
    /// Indirect dispatch arguments.
    pub const ARGS: u32 = 3;
    /// Field work items.
    pub const ITEMS: u32 = 4;
    /// Where the field is evaluated (robots or tile nodes).
    pub const POINTS: u32 = 5;
    /// Positions (u, v, w, population).
    pub const QPOS: u32 = 6;
    /// Velocities (du, dv, dw, t_enter).
    pub const QVEL: u32 = 7;
    /// The field kernel's sums.
    pub const FIELD: u32 = 8;
    /// Population constants.
    pub const POPS: u32 = 9;
    /// Posts (u, v, radius).
    pub const POSTS: u32 = 10;
    /// The work-list table of the plan kernel.
    pub const LISTS: u32 = 11;
    /// (group, tile) items of the tile interpolation.
    pub const TILE_ITEMS: u32 = 12;
    /// Per design: its magnets and convergence point (one record unless batched).
    pub const DESIGNS: u32 = 13;
    /// The table.
    pub const TABLE: [Binding; 14] = [
        b("sp", PARAMS, Uniform),
        b("magnets", MAGNETS, Read),
        b("clock", CLOCK, ReadWrite),
        b("args", ARGS, ReadWrite),
        b("items", ITEMS, ReadWrite),
        b("points", POINTS, ReadWrite),
        b("qpos", QPOS, ReadWrite),
        b("qvel", QVEL, ReadWrite),
        b("field", FIELD, ReadWrite),
        b("pops", POPS, Read),
        b("posts", POSTS, Read),
        b("lists", LISTS, Read),
        b("tile_items", TILE_ITEMS, ReadWrite),
        b("designs", DESIGNS, Read),
    ];
    /// The bindings of the tile interpolation (`tile_apply_main`): it runs between indirect
    /// dispatches that read `args`, so its bind group leaves `args` out (a buffer bound for
    /// writing cannot be an indirect argument in the same dispatch).
    pub const TILE_APPLY: [u32; 4] = [PARAMS, QPOS, FIELD, TILE_ITEMS];
}

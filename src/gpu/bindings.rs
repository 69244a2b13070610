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

/// The binding constants of a shader, each with its index, WGSL variable and access, and
/// `TABLE`, their table in that order: each binding written once.
macro_rules! bindings {
    ($($(#[$doc:meta])* $name:ident = $index:literal, $var:literal, $access:ident;)*) => {
        $($(#[$doc])* pub const $name: u32 = $index;)*
        /// The table.
        pub const TABLE: [Binding; [$($index),*].len()] = [$(b($var, $name, $access)),*];
    };
}
use bindings;

/// shaders/field.wgsl.
pub mod field {
    use super::{b, Access::*, Binding};
    super::bindings! {
        /// `DispatchParams` of the dispatch.
        PARAMS = 0, "params", Uniform;
        /// The magnet of the dispatch.
        MAGNET = 1, "magnet", Uniform;
        /// The dispatch's work items.
        ITEMS = 2, "items", Read;
        /// The points.
        POINTS = 3, "points", Read;
        /// Field sums, accumulated over magnets.
        OUT = 4, "out", ReadWrite;
        /// Interpolation node values.
        NODES = 5, "nodes", ReadWrite;
    }
}

/// shaders/derive.wgsl.
pub mod derive {
    use super::{b, Access::*, Binding};
    super::bindings! {
        /// `DeriveParams`.
        PARAMS = 0, "dp", Uniform;
        /// The field kernel's values.
        FIELD = 1, "field", Read;
        /// The derived values.
        DERIVED = 2, "derived", ReadWrite;
    }
}

/// shaders/swarm.wgsl.
pub mod swarm {
    use super::{b, Access::*, Binding};
    super::bindings! {
        /// `SwarmParams`.
        PARAMS = 0, "sp", Uniform;
        /// Every magnet, packed.
        MAGNETS = 1, "magnets", Read;
        /// The step clock.
        CLOCK = 2, "clock", ReadWrite;
        /// Indirect dispatch arguments.
        ARGS = 3, "args", ReadWrite;
        /// Field work items.
        ITEMS = 4, "items", ReadWrite;
        /// Where the field is evaluated (robots or tile nodes).
        POINTS = 5, "points", ReadWrite;
        /// Positions (u, v, w, population).
        QPOS = 6, "qpos", ReadWrite;
        /// Velocities (du, dv, dw, t_enter).
        QVEL = 7, "qvel", ReadWrite;
        /// The field kernel's sums.
        FIELD = 8, "field", ReadWrite;
        /// Population constants.
        POPS = 9, "pops", Read;
        /// Posts (u, v, radius).
        POSTS = 10, "posts", Read;
        /// The work-list table of the plan kernel.
        LISTS = 11, "lists", Read;
        /// (group, tile) items of the tile interpolation.
        TILE_ITEMS = 12, "tile_items", ReadWrite;
        /// Per design: its magnets and convergence point (one record unless batched).
        DESIGNS = 13, "designs", Read;
    }
    /// The bindings of the tile interpolation (`tile_apply_main`): it runs between indirect
    /// dispatches that read `args`, so its bind group leaves `args` out (a buffer bound for
    /// writing cannot be an indirect argument in the same dispatch).
    pub const TILE_APPLY: [u32; 4] = [PARAMS, QPOS, FIELD, TILE_ITEMS];
}

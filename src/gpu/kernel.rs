//! The field kernel's specialisations, typed: what a dispatch computes ([`Kernel`]) and which
//! work list of a chunk's plan a group of points goes to ([`PlanList`]). The WGSL `MODE`
//! override and the entry point follow from a [`Kernel`]; the mode numbers themselves are
//! shared with WGSL through the prelude of [`super::shared`].

use super::shared::mode;
use crate::physics::far_field::FieldMode;
use crate::physics::interp::INTERP_NODES;

/// One specialised pipeline of shaders/field.wgsl.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Kernel {
    /// The closed form at every point of an item.
    Near,
    /// The Gauss-Legendre dipole sum of these orders at every point.
    Far([u32; 3]),
    /// Per point: the closed form within the switch, the dipole sum of these orders beyond.
    Mixed([u32; 3]),
    /// The interpolation nodes of a row (this many: 8, or 16 for long rows), by the dipole
    /// sum of these orders.
    FarNodes([u32; 3], u32),
    /// The interpolation nodes of a row (this many), by the closed form.
    NearNodes(u32),
    /// A row interpolated from its node values (this many).
    InterpApply(u32),
    /// The interpolation nodes of a tile of rows (this many along the rows, by 8 across),
    /// by the dipole sum of these orders.
    FarTileNodes([u32; 3], u32),
    /// The interpolation nodes of a tile of rows (this many along the rows), by the closed
    /// form.
    NearTileNodes(u32),
    /// Each tile's summed nodes interpolated across its rows to the rows' own nodes (this
    /// many a row, from tiles of that many along the rows).
    TileExpand(u32, u32),
}

impl Kernel {
    /// The WGSL entry point.
    pub fn entry(self) -> &'static str {
        match self {
            Self::Near | Self::Far(_) | Self::Mixed(_) => "field_main",
            Self::FarNodes(..) | Self::NearNodes(_) => "interp_nodes_main",
            Self::InterpApply(_) => "interp_apply_main",
            Self::FarTileNodes(..) | Self::NearTileNodes(_) => "tile_nodes_main",
            Self::TileExpand(..) => "tile_expand_main",
        }
    }

    /// The value of the `MODE` override (`MODE_*` of the prelude).
    pub fn mode(self) -> u32 {
        match self {
            Self::Near | Self::NearNodes(_) | Self::NearTileNodes(_) => mode::NEAR,
            Self::Far(_) | Self::FarNodes(..) | Self::FarTileNodes(..) => mode::FAR,
            Self::Mixed(_) => mode::MIXED,
            Self::InterpApply(_) | Self::TileExpand(..) => mode::INTERP,
        }
    }

    /// When a chunk runs the kernel: the tiles' nodes (0), their expansion to the rows' nodes
    /// (1), the rows' own nodes (2), the rows' interpolation (3), then the field added at the
    /// points themselves (4). The expansion and the interpolation store without reading (the
    /// first to write their rows' nodes and their points), so each runs before every kernel
    /// that adds where it writes (docs/gpu.md, "The row interpolation writes first").
    pub fn stage(self) -> u8 {
        match self {
            Self::FarTileNodes(..) | Self::NearTileNodes(_) => 0,
            Self::TileExpand(..) => 1,
            Self::FarNodes(..) | Self::NearNodes(_) => 2,
            Self::InterpApply(_) => 3,
            Self::Near | Self::Far(_) | Self::Mixed(_) => 4,
        }
    }

    /// The Gauss-Legendre orders (the `FAR_N*` overrides); zero where the kernel has none.
    pub fn orders(self) -> [u32; 3] {
        match self {
            Self::Far(n) | Self::Mixed(n) | Self::FarNodes(n, _) | Self::FarTileNodes(n, _) => n,
            Self::Near
            | Self::NearNodes(_)
            | Self::InterpApply(_)
            | Self::NearTileNodes(_)
            | Self::TileExpand(..) => [0, 0, 0],
        }
    }

    /// The Chebyshev nodes along a row (the `ROW_NODES` override): the row kernels' own,
    /// the tile expansion's rows, and a tile's along its rows for the tile nodes;
    /// [`INTERP_NODES`] for the others.
    pub fn row_nodes(self) -> u32 {
        match self {
            Self::FarNodes(_, k)
            | Self::NearNodes(k)
            | Self::InterpApply(k)
            | Self::TileExpand(k, _)
            | Self::FarTileNodes(_, k)
            | Self::NearTileNodes(k) => k,
            _ => INTERP_NODES as u32,
        }
    }

    /// A tile's Chebyshev nodes along its rows (the `TILE_U` override of the expansion):
    /// [`INTERP_NODES`] but for the expansion of tiles of long rows.
    pub fn tile_u(self) -> u32 {
        match self {
            Self::TileExpand(_, u) => u,
            _ => INTERP_NODES as u32,
        }
    }
}

/// A short name for tables (`bench field --breakdown`).
impl std::fmt::Display for Kernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let dipoles = |n: &[u32; 3]| format!("dipoles {}x{}x{}", n[0], n[1], n[2]);
        match self {
            Self::Near => write!(f, "near (closed form)"),
            Self::Far(n) => write!(f, "far ({})", dipoles(n)),
            Self::Mixed(n) => write!(f, "mixed (closed form | {})", dipoles(n)),
            Self::FarNodes(n, k) => write!(f, "row nodes {k} ({})", dipoles(n)),
            Self::NearNodes(k) => write!(f, "row nodes {k} (closed form)"),
            Self::InterpApply(k) => write!(f, "row interpolation ({k} nodes)"),
            Self::FarTileNodes(n, u) => write!(f, "tile nodes {u}x8 ({})", dipoles(n)),
            Self::NearTileNodes(u) => write!(f, "tile nodes {u}x8 (closed form)"),
            Self::TileExpand(k, u) => write!(f, "tile expansion ({u}x8 to rows of {k})"),
        }
    }
}

/// The work lists of a chunk's plan: each group of 64 points goes, per magnet, to one of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PlanList {
    /// The closed form.
    Near = 0,
    /// The dipole sum.
    Far = 1,
    /// Across the switch.
    Mixed = 2,
    /// A row far from the magnet, interpolated from dipole-sum nodes.
    FarInterp = 3,
    /// A row near the magnet, interpolated from closed-form nodes.
    NearInterp = 4,
    /// A tile of rows far from the magnet, interpolated from dipole-sum nodes (items name a
    /// tile of the chunk's plan, not a group).
    FarTile = 5,
    /// A tile of rows nearer than the switch, interpolated from closed-form nodes.
    NearTile = 6,
}

impl PlanList {
    /// How many lists there are.
    pub const COUNT: usize = 7;
    /// Every list, in index order.
    pub const ALL: [Self; Self::COUNT] = [
        Self::Near,
        Self::Far,
        Self::Mixed,
        Self::FarInterp,
        Self::NearInterp,
        Self::FarTile,
        Self::NearTile,
    ];

    /// The list of a plan entry, and its orders.
    pub fn of(m: FieldMode) -> (Self, [u32; 3]) {
        match m {
            FieldMode::Near => (Self::Near, [1, 1, 1]),
            FieldMode::Far(n) => (Self::Far, n),
            FieldMode::Mixed(n) => (Self::Mixed, n),
            FieldMode::FarInterp(n) => (Self::FarInterp, n),
            FieldMode::NearInterp => (Self::NearInterp, [0, 0, 0]),
        }
    }

    /// The dispatch of a list of these orders (and `row_nodes` nodes along a row, or along a
    /// tile's rows): the kernel itself, or for the interpolated lists the kernel of the nodes
    /// (the interpolation of the summed nodes is one [`Kernel::InterpApply`] per chunk and
    /// node count, after every magnet's nodes).
    pub fn kernel(self, n: [u32; 3], row_nodes: u32) -> Kernel {
        match self {
            Self::Near => Kernel::Near,
            Self::Far => Kernel::Far(n),
            Self::Mixed => Kernel::Mixed(n),
            Self::FarInterp => Kernel::FarNodes(n, row_nodes),
            Self::NearInterp => Kernel::NearNodes(row_nodes),
            Self::FarTile => Kernel::FarTileNodes(n, row_nodes),
            Self::NearTile => Kernel::NearTileNodes(row_nodes),
        }
    }

    /// Whether the list's groups are interpolated from node values.
    pub fn interpolated(self) -> bool {
        matches!(self, Self::FarInterp | Self::NearInterp)
    }

    /// Whether the list's items are tiles of rows (interpolated over the tile).
    pub fn tiled(self) -> bool {
        matches!(self, Self::FarTile | Self::NearTile)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernels_keep_the_modes_and_entries_of_the_shader() {
        // The numbering of field.wgsl's MODE (0 near, 1 far, 2 mixed, 3 interpolation) and the
        // node kernels' own evaluation mode (far nodes by the dipole sum, near by the closed
        // form).
        assert_eq!(Kernel::Near.mode(), 0);
        assert_eq!(Kernel::Far([3, 3, 2]).mode(), 1);
        assert_eq!(Kernel::Mixed([3, 3, 2]).mode(), 2);
        assert_eq!(Kernel::InterpApply(8).mode(), 3);
        assert_eq!(Kernel::FarNodes([2, 2, 2], 16).mode(), 1);
        assert_eq!(Kernel::NearNodes(8).mode(), 0);
        assert_eq!(Kernel::Near.orders(), [0, 0, 0]);
        assert_eq!(Kernel::InterpApply(16).orders(), [0, 0, 0]);
        assert_eq!(Kernel::FarNodes([4, 3, 2], 16).orders(), [4, 3, 2]);
        // The row kernels carry their node count, the tile kernels theirs along the rows
        // (and the expansion the rows' too); the others keep 8.
        assert_eq!(Kernel::FarNodes([4, 3, 2], 16).row_nodes(), 16);
        assert_eq!(Kernel::InterpApply(16).row_nodes(), 16);
        assert_eq!(Kernel::NearNodes(8).row_nodes(), 8);
        assert_eq!(Kernel::TileExpand(16, 8).row_nodes(), 16);
        assert_eq!(Kernel::TileExpand(16, 8).tile_u(), 8);
        assert_eq!(Kernel::TileExpand(16, 16).tile_u(), 16);
        assert_eq!(Kernel::NearTileNodes(16).row_nodes(), 16);
        assert_eq!(Kernel::NearTileNodes(16).tile_u(), 8);
        assert_eq!(Kernel::Far([3, 3, 2]).row_nodes(), 8);
        assert_eq!(
            PlanList::FarInterp.kernel([3, 3, 2], 16),
            Kernel::FarNodes([3, 3, 2], 16)
        );
        for k in [
            Kernel::Near,
            Kernel::Far([1, 1, 1]),
            Kernel::Mixed([1, 1, 1]),
        ] {
            assert_eq!(k.entry(), "field_main");
        }
        assert_eq!(Kernel::NearNodes(16).entry(), "interp_nodes_main");
        assert_eq!(Kernel::InterpApply(8).entry(), "interp_apply_main");
        assert_eq!(Kernel::FarTileNodes([2, 2, 2], 8).mode(), 1);
        assert_eq!(Kernel::NearTileNodes(8).mode(), 0);
        assert_eq!(Kernel::TileExpand(8, 8).mode(), 3);
        assert_eq!(Kernel::NearTileNodes(16).entry(), "tile_nodes_main");
        assert_eq!(Kernel::TileExpand(16, 16).entry(), "tile_expand_main");
        for (i, l) in PlanList::ALL.iter().enumerate() {
            assert_eq!(*l as usize, i);
        }
        let source = crate::gpu::shaders::field_source();
        for k in [
            Kernel::Near,
            Kernel::NearNodes(8),
            Kernel::InterpApply(16),
            Kernel::NearTileNodes(8),
            Kernel::TileExpand(8, 8),
        ] {
            assert!(source.contains(&format!("fn {}(", k.entry())), "{k:?}");
        }
    }

    #[test]
    fn a_kernel_that_stores_without_reading_runs_before_every_kernel_adding_there() {
        // The tile expansion writes rows' nodes, which the row node kernels then add to; the
        // row interpolation writes points, which the direct kernels then add to.
        let tile_nodes = [
            Kernel::FarTileNodes([2, 2, 2], 8),
            Kernel::NearTileNodes(16),
        ];
        let expand = [Kernel::TileExpand(8, 8), Kernel::TileExpand(16, 8)];
        let row_nodes = [Kernel::FarNodes([3, 3, 2], 16), Kernel::NearNodes(8)];
        let apply = [Kernel::InterpApply(8), Kernel::InterpApply(16)];
        let direct = [
            Kernel::Near,
            Kernel::Far([3, 3, 2]),
            Kernel::Mixed([1, 1, 1]),
        ];
        let max = |ks: &[Kernel]| ks.iter().map(|k| k.stage()).max().unwrap();
        let min = |ks: &[Kernel]| ks.iter().map(|k| k.stage()).min().unwrap();
        assert!(max(&tile_nodes) < min(&expand));
        assert!(max(&expand) < min(&row_nodes));
        assert!(max(&row_nodes) < min(&apply));
        assert!(max(&apply) < min(&direct));
    }
}

//! A chunk's dispatches: from the plan's per-magnet lists to one dispatch per magnet, list and
//! orders (each with a pipeline specialised to them), then the tiles' expansions and the rows'
//! interpolations for all magnets, in the order the kernels' writes need.

use crate::gpu::field_plan::ChunkPlan;
use crate::gpu::kernel::{Kernel, PlanList};
use crate::gpu::shared::GROUP;
use crate::physics::interp::{INTERP_NODES, LONG_ROW_NODES, ROW_NODE_COUNTS};

/// One dispatch: its kernel over the items of `item_lists[list]` for magnet `magnet`.
pub(super) struct Dispatch {
    pub magnet: usize,
    pub kernel: Kernel,
    pub list: usize,
    pub workgroups: u32,
}

/// A chunk's dispatches in the order they run, and the item lists they read.
#[derive(Default)]
pub(super) struct Dispatches {
    pub plan: Vec<Dispatch>,
    pub item_lists: Vec<Vec<[u32; 4]>>,
    /// Per group, whether some magnet interpolates its row.
    interpolated: Vec<bool>,
    /// Per tile, whether some magnet interpolates over it.
    tile_used: Vec<bool>,
}

impl Dispatches {
    /// The dispatches of `chunk` (`n` points), `items_per_group` items a workgroup for the
    /// kernels that take whole items.
    pub fn of(chunk: &ChunkPlan, n: usize, items_per_group: u32) -> Self {
        let mut d = Self {
            interpolated: vec![false; n.div_ceil(GROUP)],
            tile_used: vec![false; chunk.tiles.len()],
            ..Self::default()
        };
        for (m, per_mode) in chunk.lists.iter().enumerate() {
            for (list_kind, list) in PlanList::ALL.into_iter().zip(per_mode) {
                d.add_magnet_list(chunk, m, list_kind, list, items_per_group);
            }
        }
        d.add_tile_expansions(chunk);
        d.add_interpolations(chunk);
        // The tile expansion and the row interpolation write without reading, so each comes
        // before every dispatch that adds where it writes (stable: each magnet's dispatches
        // keep their order; docs/gpu.md, "The row interpolation writes first").
        d.plan.sort_by_key(|d| d.kernel.stage());
        d
    }

    fn push(&mut self, magnet: usize, kernel: Kernel, workgroups: u32, items: Vec<[u32; 4]>) {
        self.plan.push(Dispatch {
            magnet,
            kernel,
            list: self.item_lists.len(),
            workgroups,
        });
        self.item_lists.push(items);
    }

    /// Magnet `m`'s items of one list, one dispatch per orders and nodes along the rows (one
    /// pipeline each).
    fn add_magnet_list(
        &mut self,
        chunk: &ChunkPlan,
        m: usize,
        list_kind: PlanList,
        list: &[[u32; 4]],
        items_per_group: u32,
    ) {
        let mut by_orders: std::collections::BTreeMap<([u32; 3], u32), Vec<[u32; 4]>> =
            Default::default();
        for &it in list {
            let nodes = chunk.item_nodes(list_kind, it);
            by_orders
                .entry(([it[1], it[2], it[3]], nodes))
                .or_default()
                .push(it);
        }
        for ((orders, nodes), mut items) in by_orders {
            let len = items.len() as u32;
            if list_kind.interpolated() {
                for it in &items {
                    self.interpolated[it[0] as usize] = true;
                }
            }
            if list_kind.tiled() {
                // The shader's item: the tile itself, its rows and its slot (the orders are
                // the pipeline's constants).
                for it in &mut items {
                    self.tile_used[it[0] as usize] = true;
                    *it = chunk.tiles[it[0] as usize];
                }
            }
            let kernel = list_kind.kernel(orders, nodes);
            let workgroups = match kernel {
                Kernel::FarNodes(_, k) | Kernel::NearNodes(k) => (len * k).div_ceil(GROUP as u32),
                // One invocation per node: 8 x u a tile.
                Kernel::FarTileNodes(_, u) | Kernel::NearTileNodes(u) => {
                    (len * u * INTERP_NODES as u32).div_ceil(GROUP as u32)
                }
                _ => len.div_ceil(items_per_group),
            };
            self.push(m, kernel, workgroups, items);
        }
    }

    /// The tiles some magnet interpolated over, expanded to their rows' nodes once for all
    /// magnets, after every node dispatch: one expansion per node count of the rows and of the
    /// tiles along them (rows of 8 from tiles of 8, rows of 16 from tiles of 8 or 16).
    fn add_tile_expansions(&mut self, chunk: &ChunkPlan) {
        let (short, long) = (INTERP_NODES as u32, LONG_ROW_NODES as u32);
        for (nodes, u) in [(short, short), (long, short), (long, long)] {
            let expand: Vec<[u32; 4]> = chunk
                .tiles
                .iter()
                .zip(&self.tile_used)
                .zip(chunk.tile_nodes.iter().zip(&chunk.tile_u))
                .filter_map(|((tile, &used), (&k, &tu))| {
                    (used && k == nodes && tu == u).then_some(*tile)
                })
                .collect();
            for &[first, stride, rows, _] in &expand {
                for r in 0..rows {
                    self.interpolated[(first + r * stride) as usize] = true;
                }
            }
            if !expand.is_empty() {
                let workgroups = (expand.len() as u32 * nodes).div_ceil(GROUP as u32);
                self.push(0, Kernel::TileExpand(nodes, u), workgroups, expand);
            }
        }
    }

    /// One interpolation of the summed nodes per node count, for all magnets (any magnet's
    /// bindings: the interpolation reads only the nodes).
    fn add_interpolations(&mut self, chunk: &ChunkPlan) {
        for nodes in ROW_NODE_COUNTS.map(|k| k as u32) {
            let apply: Vec<[u32; 4]> = (0..self.interpolated.len() as u32)
                .filter(|&g| self.interpolated[g as usize] && chunk.row_nodes[g as usize] == nodes)
                .map(|g| [g, 0, 0, 0])
                .collect();
            if !apply.is_empty() {
                let workgroups = (apply.len() as u32).div_ceil(GROUP as u32);
                self.push(0, Kernel::InterpApply(nodes), workgroups, apply);
            }
        }
    }
}

//! How a fused tile kernel's invocation gets its robot's tile nodes at a dispatch's start
//! (`start_tiles` in shaders/swarm_step.wgsl; docs/gpu.md, "The field from the tiles"),
//! generated as WGSL for the device: `Lane` (the entry points' lane builtins), `lane_leaves`
//! and `copy_group_tile`.
//!
//! Every invocation keeps a private copy of the 72 (plane) or 288 (slab) node values of its
//! tile. Read per lane from the buffer, that copy is a gather on llvmpipe, one lane at a time
//! (at 10^6 robots and 20 steps a dispatch about 1.3 us a robot against 1.0 us for its steps,
//! docs/gpu.md). The slots are in Morton order of the robots' starts, so the lanes of a
//! subgroup mostly start in one tile: where the device has subgroups, each lane reads every
//! L-th node of its subgroup's first lane's tile (L the device's smallest subgroup) and
//! `subgroupBroadcast` hands each node to all lanes, L times fewer reads. Lanes starting in
//! another tile copy theirs in `tile_field` as before; where no other lane shares the first
//! lane's tile (steering worlds spread over the workspace), every lane copies its own at once,
//! as without subgroups. The values copied are the same either way, so the steps are the same
//! bit for bit (`swarm_fused_tiles::the_subgroup_copy_of_the_tiles_changes_no_bit`).

use crate::swarm::field_tiles::{SLAB_NODES, TILE_NODES};

use super::shared::GROUP;

/// The WGSL of the tile copy: with `lanes` (the device's smallest subgroup,
/// [`super::device::GpuContext::subgroup_lanes`]) the subgroup copy, else each lane its own.
pub fn tile_copy_source(lanes: Option<u32>) -> String {
    match lanes {
        None => PER_LANE.to_string(),
        Some(l) => subgroup_copy(l.clamp(1, GROUP as u32) as usize),
    }
}

const PER_LANE: &str = "
struct Lane {
    @builtin(local_invocation_index) index: u32,
};

// Whether the lane of slot idx leaves at once: a lane beyond the robots, which has no part
// in another lane's copy.
fn lane_leaves(idx: u32, lane: Lane) -> bool {
    return idx >= sp.n_robots;
}

// Without subgroups each lane copies the tile from node `base`, its own, and returns it.
fn copy_group_tile(na: ptr<function, array<vec4<f32>, 144>>,
                   nc: ptr<function, array<vec4<f32>, 144>>, base: u32, lane: Lane) -> u32 {
    load_tile(na, nc, base);
    return base;
}
";

/// The subgroup copy for subgroups of at least `lanes` lanes: written out, so that every
/// private index and every broadcast lane is a constant (a dynamic private index is a scalar
/// loop over the lanes on llvmpipe, and `subgroupBroadcast` takes a constant lane).
fn subgroup_copy(lanes: usize) -> String {
    let plane = TILE_NODES * TILE_NODES;
    format!(
        "
struct Lane {{
    @builtin(local_invocation_index) index: u32,
    @builtin(subgroup_invocation_id) sub: u32,
}};

// Whether the lane of slot idx leaves at once: where its whole subgroup is beyond the robots
// (a lane beyond them in a subgroup with robots reads its share of the copy).
fn lane_leaves(idx: u32, lane: Lane) -> bool {{
    return subgroupAll(idx >= sp.n_robots);
}}

// The first node of the tile the lane copies, the lane's own being from node `base`: its
// subgroup's first lane's where another lane starts in it too, each node read by one lane of
// every {lanes} and broadcast (a shared copy then reads less than the lanes' own copies); else
// its own, read by the lane. The choice is the same in every lane (a ballot).
fn copy_group_tile(na: ptr<function, array<vec4<f32>, 144>>,
                   nc: ptr<function, array<vec4<f32>, 144>>, base: u32, lane: Lane) -> u32 {{
    let first = subgroupBroadcast(base, 0u);
    let sharing = countOneBits(subgroupBallot(base == first));
    if (sharing.x + sharing.y + sharing.z + sharing.w < 2u) {{
        load_tile(na, nc, base);
        return base;
    }}
    if (TILE_LAYERS == 1u) {{
{}        return first;
    }}
{}    return first;
}}
",
        rounds(plane, lanes),
        rounds(plane * SLAB_NODES, lanes)
    )
}

/// The rounds of the copy of `nodes` nodes from node `first` by subgroups of `lanes`: in
/// round r lane s reads node r lanes + s (the last node past the end), then node r lanes + j
/// comes from lane j.
fn rounds(nodes: usize, lanes: usize) -> String {
    let mut out = String::new();
    for start in (0..nodes).step_by(lanes) {
        out.push_str(&format!(
            "        {{\n            let at = first + min({start}u + lane.sub, {}u);\n            \
             let a = field[2u * at];\n            let c = field[2u * at + 1u];\n",
            nodes - 1
        ));
        for k in start..(start + lanes).min(nodes) {
            let j = k - start;
            out.push_str(&format!(
                "            (*na)[{k}] = subgroupBroadcast(a, {j}u);\n            \
                 (*nc)[{k}] = subgroupBroadcast(c, {j}u);\n"
            ));
        }
        out.push_str("        }\n");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every node is copied once, from the lane that read it, whatever the subgroup size.
    #[test]
    fn every_node_comes_from_the_lane_that_read_it() {
        for lanes in [1, 4, 8, 16, 32, 64] {
            let text = rounds(144, lanes);
            for k in 0..144 {
                let line = format!("(*na)[{k}] = subgroupBroadcast(a, {}u);", k % lanes);
                assert_eq!(text.matches(&line).count(), 1, "node {k}, {lanes} lanes");
            }
            assert_eq!(text.matches("let at =").count(), 144usize.div_ceil(lanes));
        }
    }
}

// Field kernel: one magnet's B and Jacobian, added into the running sums at the points of the
// work items. Prepended at load time by cuboid.wgsl (see src/gpu/shaders.rs). Driver:
// src/gpu/field.rs.
//
// The mode (near, far, mixed) is a pipeline-overridable constant, so each pipeline carries only
// its own work and no lane pays for a branch it does not take (docs/gpu.md: a run-time mode
// switch cost 1.45x). The driver sorts the workgroups of every magnet into the three modes and
// issues one dispatch per magnet and mode; within a dispatch no two items share a point, and
// successive dispatches see each other's sums. Interpolated rows: every magnet's node dispatch
// adds its field at the row's nodes into the group's node slots, and one apply dispatch per
// chunk interpolates the sum (the interpolant is linear in the node values), so each point of
// a row is written once for all magnets instead of once per magnet (docs/gpu.md).

override MODE: u32 = 0u; // MODE_NEAR (closed form), MODE_FAR (dipole sum), MODE_MIXED (per
                         // point), MODE_INTERP (a row from its nodes); src/gpu/kernel.rs
// Pipelines specialised to fixed Gauss-Legendre orders (0: each item's own orders).
// Constant trip counts let the compiler unroll the node loops and fold the nodes and weights.
override FAR_NX: u32 = 0u;
override FAR_NY: u32 = 0u;
override FAR_NZ: u32 = 0u;

// keep in sync with DispatchParams in src/gpu/layout.rs
struct DispatchParams {
    n_points: u32,
    n_items: u32,
    groups_x: u32,
    tile_base: u32,
};

@group(0) @binding(0) var<uniform> params: DispatchParams;
@group(0) @binding(1) var<uniform> magnet: Magnet;
// One item per workgroup: (group of 64 points, Gauss-Legendre orders nx, ny, nz).
@group(0) @binding(2) var<storage, read> items: array<vec4<u32>>;
@group(0) @binding(3) var<storage, read> points: array<vec4<f32>>;
// Two vec4 per point: (bx, by, bz, jxx), (jxy, jxz, jyy, jyz); jzz = -(jxx + jyy). With B_ONLY
// one: (bx, by, bz, 0).
@group(0) @binding(4) var<storage, read_write> out: array<vec4<f32>>;
// Interpolated field: per group of the chunk, the sum over magnets of the field at its
// ROW_NODES Chebyshev nodes (2 vec4 each, as `out`; ROW_SLOT nodes' room per group), added by
// interp_nodes_main (one dispatch per magnet, orders and node count, cleared before the
// first) and read by interp_apply_main.
@group(0) @binding(5) var<storage, read_write> nodes: array<vec4<f32>>;

// Interpolated field: the group's 64 points are evenly spaced on a segment (a row of a
// grid); each magnet's field is evaluated at ROW_NODES (8, or 16 for long rows) Chebyshev
// nodes of the segment (interp_nodes_main, one invocation per node) and summed there, and
// the sum is interpolated at the 64 points (interp_apply_main, one invocation per group, so
// that each node value is read once per group). CPU twin: interp_field in
// src/physics/interp.rs, per magnet (the sum of the interpolants is the interpolant of the
// sum), which also holds the error bound the plan checks. Two dispatches rather than a workgroup barrier: llvmpipe runs barriers as
// coroutine switches. Keep in sync with chebyshev_nodes() and chebyshev_inv_denominators().
const INTERP_NODES: u32 = 8u;
var<private> CHEB_X: array<f32, 8> = array<f32, 8>(0.9807852804032304, 0.8314696123025452, 0.5555702330196023, 0.19509032201612833, -0.1950903220161282, -0.555570233019602, -0.8314696123025453, -0.9807852804032304);
var<private> CHEB_INV_DEN: array<f32, 8> = array<f32, 8>(3.121445152258054, -8.889123728313642, 13.30351379684073, -15.69256448645169, 15.692564486451694, -13.303513796840717, 8.889123728313624, -3.1214451522580533);

// Long rows (docs/gpu.md, "Long rows: 16 nodes"): a row too long for 8 nodes at a magnet's
// distance is interpolated from 16 (the pipelines of ROW_NODES = 16; a tile expands to rows
// of 16 from its 8 x 8 nodes or its 16 x 8). Every group's node slot has room for ROW_SLOT
// nodes. Keep in sync with long_row_nodes() and long_row_inv_denominators() in
// src/physics/interp.rs, and ROW_SLOT with LONG_ROW_NODES.
override ROW_NODES: u32 = 8u;
const ROW_SLOT: u32 = 16u;
var<private> CHEB16_X: array<f32, 16> = array<f32, 16>(0.9951847266721969, 0.9569403357322088, 0.881921264348355, 0.773010453362737, 0.6343932841636455, 0.4713967368259978, 0.29028467725446233, 0.09801714032956077, -0.09801714032956065, -0.29028467725446216, -0.4713967368259977, -0.6343932841636454, -0.773010453362737, -0.8819212643483549, -0.9569403357322088, -0.9951847266721968);
var<private> CHEB16_INV_DEN: array<f32, 16> = array<f32, 16>(200.73910339493958, -594.5030190171389, 965.4205170196443, -1299.2374459671466, 1583.1254084868867, -1806.1747493854323, 1959.813807579564, -2038.1383202246593, 2038.1383202246598, -1959.8138075795634, 1806.1747493854307, -1583.1254084868842, 1299.237445967146, -965.4205170196437, 594.5030190171392, -200.73910339494023);

// The k-th Chebyshev node of a row of ROW_NODES nodes, and its Lagrange denominator.
fn row_node_x(k: u32) -> f32 {
    if (ROW_NODES == 16u) {
        return CHEB16_X[k];
    }
    return CHEB_X[k];
}

fn row_node_inv_den(k: u32) -> f32 {
    if (ROW_NODES == 16u) {
        return CHEB16_INV_DEN[k];
    }
    return CHEB_INV_DEN[k];
}

// Work items per workgroup (consecutive items): more than one spreads the per-workgroup cost
// of the dispatch over more points.
override ITEMS_PER_GROUP: u32 = 1u;

// B only: `out` holds one vec4 per point, (bx, by, bz, 0), and the Jacobian is not computed
// (nothing reads it, so the compiler drops its arithmetic: the third-derivative sums of the
// closed form, the M sums of the dipole sum and the rotation back; docs/gpu.md, "B only").
// The node buffer keeps its layout; only the first vec4 of each node is written and read.
override B_ONLY: bool = false;

@compute @workgroup_size(WORKGROUP)
fn field_main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let first = (wg.x + wg.y * params.groups_x) * ITEMS_PER_GROUP;
    for (var k = 0u; k < ITEMS_PER_GROUP; k = k + 1u) {
        let item_index = first + k;
        if (item_index >= params.n_items) {
            return;
        }
        let item = items[item_index];
        let idx = item.x * WORKGROUP + li;
        if (idx < params.n_points) {
            let n = select(item.yzw, vec3<u32>(FAR_NX, FAR_NY, FAR_NZ), FAR_NX > 0u);
            let f = magnet_field(magnet, points[idx].xyz, vec4<u32>(MODE, n));
            if (B_ONLY) {
                out[idx] = out[idx] + vec4<f32>(f.b, 0.0);
            } else {
                out[2u * idx] = out[2u * idx] + vec4<f32>(f.b, f.jd.x);
                out[2u * idx + 1u] = out[2u * idx + 1u] + vec4<f32>(f.jo.x, f.jo.y, f.jd.y, f.jo.z);
            }
        }
    }
}

// Interpolated field, first dispatch: the field (MODE 1: dipole sum of orders FAR_NX..Z; MODE
// 0: closed form) at every item's ROW_NODES Chebyshev nodes, one invocation per node.
@compute @workgroup_size(WORKGROUP)
fn interp_nodes_main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let t = (wg.x + wg.y * params.groups_x) * WORKGROUP + li;
    let item_index = t / ROW_NODES;
    let k = t % ROW_NODES;
    if (item_index >= params.n_items) {
        return;
    }
    let item = items[item_index];
    let p0 = points[item.x * WORKGROUP].xyz;
    let p1 = points[item.x * WORKGROUP + (WORKGROUP - 1u)].xyz;
    let p = p0 + (p1 - p0) * (0.5 * (row_node_x(k) + 1.0));
    // MODE 1: the dipole sum of orders FAR_NX..Z; MODE 0: the closed form.
    let f = magnet_field(magnet, p, vec4<u32>(MODE, FAR_NX, FAR_NY, FAR_NZ));
    // The group's slots: no two items of a dispatch share a group (one item per group and
    // magnet), and successive dispatches see each other's sums.
    add_to_node(2u * ROW_SLOT * item.x + 2u * k, f);
}

// Adds a magnet's field to the node value at `at` (2 vec4: B and J's diagonal x, then the
// rest of J; B alone in the first where B_ONLY).
fn add_to_node(at: u32, f: Field) {
    if (B_ONLY) {
        nodes[at] = nodes[at] + vec4<f32>(f.b, 0.0);
    } else {
        nodes[at] = nodes[at] + vec4<f32>(f.b, f.jd.x);
        nodes[at + 1u] = nodes[at + 1u] + vec4<f32>(f.jo.x, f.jo.y, f.jd.y, f.jo.z);
    }
}

// Interpolated field, after every node and expansion dispatch of a chunk and before its
// direct ones (near, far, mixed): one invocation per group with interpolated magnets writes
// the interpolant of its summed node values at its 64 points. It is the first to write them
// (each group is in one interpolation list), so it stores without reading: on llvmpipe every
// lane's access to a storage buffer is a scalar load or store of its own, and the read was
// half of this kernel's (docs/gpu.md, "The row interpolation writes first").
@compute @workgroup_size(WORKGROUP)
fn interp_apply_main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let item_index = (wg.x + wg.y * params.groups_x) * WORKGROUP + li;
    if (item_index >= params.n_items) {
        return;
    }
    let item = items[item_index];
    let base = 2u * ROW_SLOT * item.x;
    var na: array<vec4<f32>, ROW_SLOT>;
    var nc: array<vec4<f32>, ROW_SLOT>;
    for (var k = 0u; k < ROW_NODES; k = k + 1u) {
        na[k] = nodes[base + 2u * k];
        if (!B_ONLY) {
            nc[k] = nodes[base + 2u * k + 1u];
        }
    }
    for (var i = 0u; i < WORKGROUP; i = i + 1u) {
        // Lagrange weights as l(x) / (x - x_k) / prod_{j != k} (x_k - x_j), l = prod (x - x_j):
        // x is never a node (the nodes are irrational, the points i/(WORKGROUP - 1) rational).
        let x = 2.0 * f32(i) / f32(WORKGROUP - 1u) - 1.0;
        var l = 1.0;
        for (var j = 0u; j < ROW_NODES; j = j + 1u) {
            l = l * (x - row_node_x(j));
        }
        var a = vec4<f32>(0.0);
        var c = vec4<f32>(0.0);
        for (var k = 0u; k < ROW_NODES; k = k + 1u) {
            let w = l * row_node_inv_den(k) / (x - row_node_x(k));
            a = a + w * na[k];
            c = c + w * nc[k];
        }
        let idx = item.x * WORKGROUP + i;
        if (B_ONLY) {
            out[idx] = a;
        } else {
            out[2u * idx] = a;
            out[2u * idx + 1u] = c;
        }
    }
}

// Tiles of rows (docs/gpu.md, "Tiles of rows"): up to TILE_ROWS rows of a grid stacked at an
// even step perpendicular to them, whose field a magnet far enough interpolates over the
// tile's rectangle from INTERP_NODES x INTERP_NODES Chebyshev nodes (16 x 8 where the rows
// are long) instead of 8 nodes per row. Items: (first group, group stride between rows,
// rows, tile slot). tile_nodes_main adds each magnet's field at the tile's nodes into the
// slot (one dispatch per magnet, orders and nodes along the rows; no two items of a dispatch
// share a slot); tile_expand_main, once per chunk after every tile node dispatch and before
// the row node dispatches, interpolates the summed slot across the rows at each row's own
// Chebyshev nodes and writes that into the row's node slots, which interp_apply_main then
// interpolates along the row. Both steps are linear in the node values, so the sum over
// magnets commutes with them. CPU twin: interp_tile_field in src/physics/interp.rs. A tile
// has at most physics::interp::TILE_ROWS = 32 rows (its item's third field).
// A tile has ROW_NODES (tile nodes) or TILE_U (expansion) nodes along its rows, 8 or 16 for
// long rows (docs/gpu.md, "Long rows: 16 nodes"), by INTERP_NODES across; every tile's slot
// has room for 16 x 8 (TILE_SLOT, LONG_ROW_NODES * INTERP_NODES).
override TILE_U: u32 = 8u;
const TILE_SLOT: u32 = 128u;

// The tile's first row runs from p0 to p1; its last row starts at q0.
fn tile_corners(item: vec4<u32>) -> array<vec3<f32>, 3> {
    let last = item.x + (item.z - 1u) * item.y;
    return array<vec3<f32>, 3>(
        points[item.x * WORKGROUP].xyz,
        points[item.x * WORKGROUP + (WORKGROUP - 1u)].xyz,
        points[last * WORKGROUP].xyz,
    );
}

// Tile nodes: one invocation per node, k along the rows (ROW_NODES of them) and j across
// them (INTERP_NODES).
@compute @workgroup_size(WORKGROUP)
fn tile_nodes_main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let t = (wg.x + wg.y * params.groups_x) * WORKGROUP + li;
    let per_tile = ROW_NODES * INTERP_NODES;
    let item_index = t / per_tile;
    if (item_index >= params.n_items) {
        return;
    }
    let node = t % per_tile;
    let k = node % ROW_NODES;
    let j = node / ROW_NODES;
    let item = items[item_index];
    let c = tile_corners(item);
    let p = c[0] + (c[1] - c[0]) * (0.5 * (row_node_x(k) + 1.0)) + (c[2] - c[0]) * (0.5 * (CHEB_X[j] + 1.0));
    // MODE 1: the dipole sum of orders FAR_NX..Z; MODE 0: the closed form.
    let f = magnet_field(magnet, p, vec4<u32>(MODE, FAR_NX, FAR_NY, FAR_NZ));
    add_to_node(params.tile_base + 2u * (TILE_SLOT * item.w + node), f);
}

// Lagrange weights of the 8 Chebyshev nodes at y in [-1, 1], as products (no division: y may
// be a node when a tile's rows are odd).
fn cheb_weights(y: f32) -> array<f32, INTERP_NODES> {
    var w: array<f32, INTERP_NODES>;
    for (var j = 0u; j < INTERP_NODES; j = j + 1u) {
        var wj = CHEB_INV_DEN[j];
        for (var i = 0u; i < INTERP_NODES; i = i + 1u) {
            if (i != j) {
                wj = wj * (y - CHEB_X[i]);
            }
        }
        w[j] = wj;
    }
    return w;
}

// Tile expansion: one invocation per tile and node q of its rows (ROW_NODES of them). It
// forms the tile's interpolant along the rows at q across its INTERP_NODES node rows (the
// tile's column q where the rows take the tile's TILE_U nodes as they are; where rows of 16
// take a tile of 8 (long rows, docs/gpu.md), the tile's interpolant along the row, degree 7,
// at the row's 16 nodes, which the row's own interpolation, degree 15, reproduces exactly),
// then interpolates that across the rows at each row's position and writes it into the
// row's node q. So each tile node is read once per invocation, not once per row (on
// llvmpipe every lane's storage access is a scalar load or store of its own: docs/gpu.md,
// "The row interpolation writes first"). The expansion runs after every tile node dispatch
// and before the row node dispatches, and is the first to write its rows' nodes (a group
// is in one tile at most), so it stores without reading.
@compute @workgroup_size(WORKGROUP)
fn tile_expand_main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let t = (wg.x + wg.y * params.groups_x) * WORKGROUP + li;
    let item_index = t / ROW_NODES;
    if (item_index >= params.n_items) {
        return;
    }
    let item = items[item_index];
    let q = t % ROW_NODES;
    let base = params.tile_base + 2u * TILE_SLOT * item.w;
    // The tile's interpolant along its rows at node q, on each of its node rows j.
    var ua: array<vec4<f32>, INTERP_NODES>;
    var uc: array<vec4<f32>, INTERP_NODES>;
    if (ROW_NODES == TILE_U) {
        for (var j = 0u; j < INTERP_NODES; j = j + 1u) {
            let at = base + 2u * (j * TILE_U + q);
            ua[j] = nodes[at];
            if (!B_ONLY) {
                uc[j] = nodes[at + 1u];
            }
        }
    } else {
        let v = cheb_weights(row_node_x(q));
        for (var j = 0u; j < INTERP_NODES; j = j + 1u) {
            var a = vec4<f32>(0.0);
            var c = vec4<f32>(0.0);
            for (var k = 0u; k < INTERP_NODES; k = k + 1u) {
                let at = base + 2u * (j * TILE_U + k);
                a = a + v[k] * nodes[at];
                if (!B_ONLY) {
                    c = c + v[k] * nodes[at + 1u];
                }
            }
            ua[j] = a;
            uc[j] = c;
        }
    }
    for (var r = 0u; r < item.z; r = r + 1u) {
        let w = cheb_weights(2.0 * f32(r) / f32(item.z - 1u) - 1.0);
        var a = vec4<f32>(0.0);
        var c = vec4<f32>(0.0);
        for (var j = 0u; j < INTERP_NODES; j = j + 1u) {
            a = a + w[j] * ua[j];
            c = c + w[j] * uc[j];
        }
        let row = 2u * ROW_SLOT * (item.x + r * item.y) + 2u * q;
        nodes[row] = a;
        if (!B_ONLY) {
            nodes[row + 1u] = c;
        }
    }
}

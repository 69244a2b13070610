// Swarm kernels: per step, (1) `reset_main` clears the indirect dispatch arguments and advances
// the step clock, (2) `plan_main` chooses per group of 64 robots and per magnet the field mode
// (near closed form, far dipole sum or mixed, with Gauss-Legendre orders) and appends the group
// to that list, (3) the field kernel (field.wgsl) runs once per magnet and mode through
// dispatch_workgroups_indirect, (4) `step_main` turns the summed B and Jacobian into a force
// and advances every robot by one step of eq. 20. Nothing goes back to the host between steps.
// With interpolation on (FLAG_TILES), the field is evaluated not at the robots but at the
// Chebyshev nodes of the workspace tiles (points after the robots' groups); the plan lists
// every (group, tile) pair its robots occupy, and `tile_apply_main` interpolates each pair's
// tile at its robots, between the field dispatches and the step (CPU twin:
// FieldTiles::interpolate in src/swarm/field_tiles.rs). A group spread wider than a block of
// 2 x 2 tiles gets its field directly instead.
// Prepended at load time by cuboid.wgsl (Magnet, ln_f32, NEAR_SWITCH; src/gpu/shaders.rs).
// CPU twins: plan_for_ball (src/physics/far_field.rs) and step_robot (src/swarm/step.rs).
// Driver: src/gpu/swarm.rs.

// keep in sync with SwarmParams in src/gpu/layout.rs
struct SwarmParams {
    origin: vec4<f32>,   // workspace plane origin, actuator frame, m
    eu: vec4<f32>,       // in-plane axes and normal (unit)
    ev: vec4<f32>,
    en: vec4<f32>,
    cp: vec4<f32>,       // convergence point in plane coordinates (u, v, w); w = tolerance, m
    bound: vec4<f32>,    // x: half size u or radius, y: half size v, z: friction mu, w: half gap
    tile_lo: vec4<f32>,  // low corner of the tiled box, plane coordinates, m
    tile_scale: vec4<f32>, // 1 / tile size per axis, 1/m (0 across a plane)
    tile_counts: vec4<u32>, // tiles along u, v, w; w: nodes per tile across the slab (1 or 3)
    n_robots: u32,
    n_obstacles: u32,
    n_magnets: u32,
    flags: u32,          // FLAG_* bits (src/gpu/shared.rs)
    seed_lo: u32,
    seed_hi: u32,
    groups_x: u32,
    list_stride: u32,    // items per work list
    dt: f32,
    n_lists: u32,        // work lists in all (near, mixed and far classes of every magnet)
    items_per_group: u32,// items per workgroup of the field pipelines; lists are padded to it
    dummy_group: u32,    // a group index beyond the last point, for padding items
    node_first: u32,     // first tile node in `points` (a multiple of 64; n_points without tiles)
    n_points: u32,       // robots, their group's padding and the tile nodes
    groups_per_design: u32, // batched: groups of 64 robots per design; 0: one design
    pad1: u32,
};

// keep in sync with GpuDesign in src/gpu/layout.rs. One record per design of the run (one
// unless batched: docs/sweeps.md, "Batched basins").
struct Design {
    cp: vec4<f32>,       // convergence point, plane coordinates; w = tolerance, m
    magnets: vec4<u32>,  // first magnet, magnets, 1 if there is a convergence point, unused
    tile_scale: vec4<f32>, // its tiling: 1 / tile size per axis, 1/m (0 across a plane)
    tiles: vec4<u32>,    // tiles along u, v, w; its first node after node_first
    orders: vec4<u32>,   // batched: far orders of its nodes' field (batch_nodes_main)
};

// keep in sync with GpuPopulation in src/gpu/layout.rs
struct Population {
    moment: vec4<f32>,   // fixed moment, A m^2; w = model (MODEL_*, src/gpu/shared.rs)
    weight: vec4<f32>,   // gravity + buoyancy, N; w = radius, m
    mag: vec4<f32>,      // volume m^3, ms A/m, chi_eff/mu0, inv_gamma m/(N s)
    motion: vec4<f32>,   // decay e, relax tau (1 - e) s, sigma_v m/s, noise_a m
    noise: vec4<f32>,    // noise_b m; yzw unused
};

@group(0) @binding(0) var<uniform> sp: SwarmParams;
@group(0) @binding(1) var<storage, read> magnets: array<Magnet>;
@group(0) @binding(2) var<storage, read_write> clock: array<u32>;      // [0] = steps started
// Per work list, dispatch arguments: x = items (atomic, during the plan), then workgroups
// (after finalize_main); y = z = 1. Entry n_lists: the tile interpolation's (group, tile) list.
@group(0) @binding(3) var<storage, read_write> args: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> items: array<vec4<u32>>;
// Actuator frame; w = robot index. After the robots' groups: the tile nodes (fixed).
@group(0) @binding(5) var<storage, read_write> points: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> qpos: array<vec4<f32>>;    // (u, v, w, population)
@group(0) @binding(7) var<storage, read_write> qvel: array<vec4<f32>>;    // (du, dv, dw, t_enter)
@group(0) @binding(8) var<storage, read_write> field: array<vec4<f32>>;   // field.wgsl's sums
@group(0) @binding(9) var<storage, read> pops: array<Population>;
@group(0) @binding(10) var<storage, read> posts: array<vec4<f32>>;        // (u, v, radius, 0)
// Work lists: [m] = (near list, mixed list, first far class, far classes) of magnet m; then
// far classes [n_magnets + c] = (nx, ny, nz, list), each magnet's in ascending cost. A far
// group goes to the first class of its magnet whose orders all reach the ones it needs.
@group(0) @binding(11) var<storage, read> lists: array<vec4<u32>>;
// Interpolating: the (group, tile, 0, 0) pairs for tile_apply_main, padded like the lists.
@group(0) @binding(12) var<storage, read_write> tile_items: array<vec4<u32>>;
// A group is interpolated when its robots lie in a block of 2 x 2 tiles (one item per
// occupied tile: MAX_GROUP_TILES = 4 in src/gpu/swarm.rs sizes the item list).
@group(0) @binding(13) var<storage, read> designs: array<Design>;

// The design of the robots in slot `idx`: a batched run stores design d's robots (padded to
// whole groups) at slots [d P, (d + 1) P), P = 64 groups_per_design.
fn design_of(idx: u32) -> Design {
    if (sp.groups_per_design == 0u) {
        return designs[0];
    }
    return designs[idx / (WORKGROUP * sp.groups_per_design)];
}

@compute @workgroup_size(WORKGROUP)
fn reset_main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i <= sp.n_lists) {
        atomicStore(&args[3u * i], 0u);
        atomicStore(&args[3u * i + 1u], 1u);
        atomicStore(&args[3u * i + 2u], 1u);
    }
    if (i == 0u) {
        clock[0] = clock[0] + 1u;
    }
}

// Relative truncation error estimate of an n-point Gauss-Legendre rule (far_field.rs).
fn gl_estimate(n: u32, ratio: f32) -> f32 {
    var c = array<f32, 6>(2.0, 1.333, 0.643, 0.258, 0.0974, 0.0323);
    var p = 1.0;
    for (var k = 0u; k < n; k = k + 1u) {
        p = p * ratio * ratio;
    }
    return c[n - 1u] * (2.0 * f32(n) + 3.0) / 3.0 * p;
}

fn gl_order(half: f32, distance: f32) -> u32 {
    let ratio = half / distance;
    for (var n = 1u; n < 6u; n = n + 1u) {
        if (gl_estimate(n, ratio) <= 1e-5) {
            return n;
        }
    }
    return 6u;
}

@compute @workgroup_size(WORKGROUP)
fn plan_main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nw: vec3<u32>) {
    let g = gid.x + gid.y * nw.x * WORKGROUP;
    let first = g * WORKGROUP;
    if (first >= sp.n_points) {
        return;
    }
    // The sums at points that are not robots (tile nodes, padding) start from zero each step;
    // robots' sums are cleared by step_main once read.
    let end = min(first + WORKGROUP, sp.n_points);
    for (var i = max(first, sp.n_robots); i < end; i = i + 1u) {
        field[2u * i] = vec4<f32>(0.0);
        field[2u * i + 1u] = vec4<f32>(0.0);
    }
    // Interpolating: only the tile nodes need the field; otherwise only the robots. For the
    // fused steps' node evaluation, only the nodes.
    let is_node = first >= sp.node_first;
    let interp = (sp.flags & FLAG_TILES) != 0u;
    if (is_node && !interp) {
        return;
    }
    if (!is_node && (sp.flags & FLAG_NODES_ONLY) != 0u) {
        return;
    }
    if (interp && !is_node) {
        // The tiles of the group's robots (robots in Morton order: usually one or two). If
        // they fit a 2 x 2 block of tiles, one (group, tile) item per occupied tile.
        let last_robot = min(first + WORKGROUP, sp.n_robots);
        var tmin = tile_cell(qpos[first].xyz);
        var tmax = tmin;
        for (var i = first + 1u; i < last_robot; i = i + 1u) {
            let t = tile_cell(qpos[i].xyz);
            tmin = min(tmin, t);
            tmax = max(tmax, t);
        }
        if (all(tmax - tmin <= vec3<u32>(1u))) {
            var mask = 0u;
            for (var i = first; i < last_robot; i = i + 1u) {
                let t = tile_cell(qpos[i].xyz) - tmin;
                mask = mask | (1u << (t.x + 2u * t.y + 4u * t.z));
            }
            var slot = atomicAdd(&args[3u * sp.n_lists], countOneBits(mask));
            let n = sp.tile_counts;
            for (var b = 0u; b < 8u; b = b + 1u) {
                if ((mask & (1u << b)) != 0u) {
                    let t = tmin + vec3<u32>(b & 1u, (b >> 1u) & 1u, b >> 2u);
                    tile_items[slot] = vec4<u32>(g, (t.z * n.y + t.y) * n.x + t.x, 0u, 0u);
                    slot = slot + 1u;
                }
            }
            return;
        }
        // Spread over many tiles: the field directly, as without interpolation.
    }
    let last = select(min(first + WORKGROUP, sp.n_robots), end, is_node);
    var lo = points[first].xyz;
    var hi = lo;
    for (var i = first + 1u; i < last; i = i + 1u) {
        let p = points[i].xyz;
        lo = min(lo, p);
        hi = max(hi, p);
    }
    let centre = 0.5 * (lo + hi);
    // Margin for float32 rounding here and in the per-point test.
    let radius = 0.5 * length(hi - lo) * (1.0 + 1e-5) + 1e-6 * length(centre);
    for (var m = 0u; m < sp.n_magnets; m = m + 1u) {
        let mg = magnets[m];
        let size = mg.rot_x.w;
        let sw = NEAR_SWITCH * size;
        let d = length(centre - mg.center.xyz);
        var mode = 2u;
        var dist = sw;
        if (d + radius < sw) {
            mode = 0u;
        } else if (d - radius > sw) {
            mode = 1u;
            dist = d - radius;
        }
        let head = lists[m];
        var list = select(head.y, head.x, mode == 0u);
        if (mode == 1u) {
            let h = mg.half.xyz * size;
            let need = vec3<u32>(gl_order(h.x, dist), gl_order(h.y, dist), gl_order(h.z, dist));
            // The last class (the orders at the switch) reaches every need beyond it.
            list = lists[sp.n_magnets + head.z + head.w - 1u].w;
            for (var c = 0u; c < head.w; c = c + 1u) {
                let cls = lists[sp.n_magnets + head.z + c];
                if (all(cls.xyz >= need)) {
                    list = cls.w;
                    break;
                }
            }
        }
        let slot = atomicAdd(&args[3u * list], 1u);
        items[list * sp.list_stride + slot] = vec4<u32>(g, 1u, 1u, 1u);
    }
}

// Pads every list to a whole number of workgroups with items of a group beyond the last
// point (their points are skipped) and turns the item count into the workgroup count.
@compute @workgroup_size(WORKGROUP)
fn finalize_main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let l = gid.x;
    if (l > sp.n_lists) {
        return;
    }
    let count = atomicLoad(&args[3u * l]);
    if (l == sp.n_lists) {
        // The (group, tile) list: one invocation per item.
        let groups = (count + (WORKGROUP - 1u)) / WORKGROUP;
        for (var i = count; i < groups * WORKGROUP; i = i + 1u) {
            tile_items[i] = vec4<u32>(sp.dummy_group, 0u, 0u, 0u);
        }
        atomicStore(&args[3u * l], groups);
        return;
    }
    let k = sp.items_per_group;
    let groups = (count + k - 1u) / k;
    for (var i = count; i < groups * k; i = i + 1u) {
        items[l * sp.list_stride + i] = vec4<u32>(sp.dummy_group, 1u, 1u, 1u);
    }
    atomicStore(&args[3u * l], groups);
}

// Chebyshev points of the tiles (TILE_NODES, SLAB_NODES in src/swarm/field_tiles.rs) and their
// Lagrange denominators (chebyshev_points / chebyshev_point_denominators in
// src/physics/interp.rs). Indexed with constants only, and the sums below written out: on
// llvmpipe a per-lane dynamic index into an array is a scalar loop over the lanes.
const TILE_NODES: u32 = 6u;
const TILE_X: array<f32, 6> = array<f32, 6>(0.9659258262890683, 0.7071067811865476, 0.25881904510252074, -0.25881904510252063, -0.7071067811865475, -0.9659258262890682);
const TILE_INV_DEN: array<f32, 6> = array<f32, 6>(1.3803682405467776, -3.771236166328254, 5.151604406875032, -5.151604406875032, 3.771236166328254, -1.3803682405467776);
const SLAB_X: array<f32, 4> = array<f32, 4>(0.9238795325112867, 0.38268343236508984, -0.3826834323650897, -0.9238795325112867);
const SLAB_INV_DEN: array<f32, 4> = array<f32, 4>(0.7653668647301797, -1.8477590650225737, 1.8477590650225735, -0.7653668647301796);

// Lagrange weights at x of the 6 tile points, as products (x may be a node): w_k =
// inv_k prod_{j != k} (x - x_j) from prefix and suffix products.
struct Weights6 {
    w0: f32, w1: f32, w2: f32, w3: f32, w4: f32, w5: f32,
};

fn tile_weights(x: f32) -> Weights6 {
    let d0 = x - TILE_X[0];
    let d1 = x - TILE_X[1];
    let d2 = x - TILE_X[2];
    let d3 = x - TILE_X[3];
    let d4 = x - TILE_X[4];
    let d5 = x - TILE_X[5];
    let p1 = d0 * d1;
    let p2 = p1 * d2;
    let p3 = p2 * d3;
    let p4 = p3 * d4;
    let s4 = d4 * d5;
    let s3 = d3 * s4;
    let s2 = d2 * s3;
    let s1 = d1 * s2;
    return Weights6(
        TILE_INV_DEN[0] * s1,
        TILE_INV_DEN[1] * d0 * s2,
        TILE_INV_DEN[2] * p1 * s3,
        TILE_INV_DEN[3] * p2 * s4,
        TILE_INV_DEN[4] * p3 * d5,
        TILE_INV_DEN[5] * p4,
    );
}

fn slab_weights(x: f32) -> vec4<f32> {
    let d0 = x - SLAB_X[0];
    let d1 = x - SLAB_X[1];
    let d2 = x - SLAB_X[2];
    let d3 = x - SLAB_X[3];
    return vec4<f32>(
        SLAB_INV_DEN[0] * d1 * d2 * d3,
        SLAB_INV_DEN[1] * d0 * d2 * d3,
        SLAB_INV_DEN[2] * d0 * d1 * d3,
        SLAB_INV_DEN[3] * d0 * d1 * d2,
    );
}

// The tile (u, v, w indices) holding plane point q, clamped into the tiled box, and q's
// coordinates in it (each in [-1, 1]). Twin of FieldTiles::locate.
fn tile_cell(q: vec3<f32>) -> vec3<u32> {
    return tile_cell_in(q, sp.tile_scale.xyz, sp.tile_counts.xyz);
}

// As tile_cell, in a tiling of tile sizes 1 / scale and `counts` tiles (a design's own).
fn tile_cell_in(q: vec3<f32>, scale: vec3<f32>, counts: vec3<u32>) -> vec3<u32> {
    let s = (q - sp.tile_lo.xyz) * scale;
    return min(vec3<u32>(max(floor(s), vec3<f32>(0.0))), counts - vec3<u32>(1u));
}

fn tile_of(q: vec3<f32>) -> u32 {
    let t = tile_cell(q);
    let n = sp.tile_counts;
    return (t.z * n.y + t.y) * n.x + t.x;
}

// Tile layers across the workspace (1 in a plane, SLAB_NODES = 4 in a slab): the pipeline is
// specialised to it.
override TILE_LAYERS: u32 = 1u;

// Running interpolation sums, in the layout of the field sums.
struct Sums {
    a: vec4<f32>,
    c: vec4<f32>,
};

// `acc` plus `scale` times the interpolant along u of the 6 nodes from node `at` of the
// private copies of a tile's node values (constant indices once inlined and unrolled).
fn add_row(na: ptr<function, array<vec4<f32>, 144>>, nc: ptr<function, array<vec4<f32>, 144>>,
           acc: Sums, at: u32, wu: Weights6, scale: f32) -> Sums {
    let a = wu.w0 * (*na)[at] + wu.w1 * (*na)[at + 1u] + wu.w2 * (*na)[at + 2u]
        + wu.w3 * (*na)[at + 3u] + wu.w4 * (*na)[at + 4u] + wu.w5 * (*na)[at + 5u];
    let c = wu.w0 * (*nc)[at] + wu.w1 * (*nc)[at + 1u] + wu.w2 * (*nc)[at + 2u]
        + wu.w3 * (*nc)[at + 3u] + wu.w4 * (*nc)[at + 4u] + wu.w5 * (*nc)[at + 5u];
    return Sums(acc.a + scale * a, acc.c + scale * c);
}

// One layer (6 x 6 nodes from node `at`) weighted by `scale`.
fn add_layer(na: ptr<function, array<vec4<f32>, 144>>, nc: ptr<function, array<vec4<f32>, 144>>,
             acc: Sums, at: u32, wu: Weights6, wv: Weights6, scale: f32) -> Sums {
    var s = add_row(na, nc, acc, at, wu, scale * wv.w0);
    s = add_row(na, nc, s, at + 6u, wu, scale * wv.w1);
    s = add_row(na, nc, s, at + 12u, wu, scale * wv.w2);
    s = add_row(na, nc, s, at + 18u, wu, scale * wv.w3);
    s = add_row(na, nc, s, at + 24u, wu, scale * wv.w4);
    return add_row(na, nc, s, at + 30u, wu, scale * wv.w5);
}

// Private copies of the node sums of the tile whose first node is `base` (a loop of
// TILE_NODES^2 TILE_LAYERS iterations).
fn load_tile(na: ptr<function, array<vec4<f32>, 144>>,
             nc: ptr<function, array<vec4<f32>, 144>>, base: u32) {
    let per_tile = TILE_NODES * TILE_NODES * TILE_LAYERS;
    for (var k = 0u; k < per_tile; k = k + 1u) {
        (*na)[k] = field[2u * (base + k)];
        (*nc)[k] = field[2u * (base + k) + 1u];
    }
}

// The field at plane point q interpolated from the private copies (na, nc) of the node sums
// of the tile of indices t (as f32) that holds it, in a tiling of tile sizes 1 / scale. Twin
// of FieldTiles::interpolate.
fn interpolate_tile(na: ptr<function, array<vec4<f32>, 144>>,
                    nc: ptr<function, array<vec4<f32>, 144>>, q: vec3<f32>, t: vec3<f32>,
                    scale: vec3<f32>) -> Sums {
    let s = (q - sp.tile_lo.xyz) * scale;
    let x = clamp(2.0 * (s - t) - 1.0, vec3<f32>(-1.0), vec3<f32>(1.0));
    let wu = tile_weights(x.x);
    let wv = tile_weights(x.y);
    let zero = Sums(vec4<f32>(0.0), vec4<f32>(0.0));
    if (TILE_LAYERS == 1u) {
        return add_layer(na, nc, zero, 0u, wu, wv, 1.0);
    }
    let ww = slab_weights(x.z);
    var f = add_layer(na, nc, zero, 0u, wu, wv, ww.x);
    f = add_layer(na, nc, f, 36u, wu, wv, ww.y);
    f = add_layer(na, nc, f, 72u, wu, wv, ww.z);
    return add_layer(na, nc, f, 108u, wu, wv, ww.w);
}

// Tile interpolation: one invocation per (group, tile) item reads the tile's node sums once
// and writes the interpolated field into the sums of the group's robots in that tile (they
// were cleared by the last step). Per robot this is arithmetic on private values only: on
// llvmpipe a read of node values per robot is a gather, and 72 of them cost more than the
// field itself. Twin of FieldTiles::interpolate.
@compute @workgroup_size(WORKGROUP)
fn tile_apply_main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let item = tile_items[gid.x];
    let first = item.x * WORKGROUP;
    if (first >= sp.n_robots) {
        return;
    }
    let tile = item.y;
    let n = sp.tile_counts;
    var na: array<vec4<f32>, 144>;
    var nc: array<vec4<f32>, 144>;
    load_tile(&na, &nc, sp.node_first + tile * TILE_NODES * TILE_NODES * TILE_LAYERS);
    let t = vec3<f32>(vec3<u32>(tile % n.x, (tile / n.x) % n.y, tile / (n.x * n.y)));
    for (var idx = first; idx < min(first + WORKGROUP, sp.n_robots); idx = idx + 1u) {
        let q = qpos[idx].xyz;
        if (tile_of(q) != tile) {
            continue;
        }
        let f = interpolate_tile(&na, &nc, q, t, sp.tile_scale.xyz);
        field[2u * idx] = f.a;
        field[2u * idx + 1u] = f.c;
    }
}

// Batched runs: the field of every robot from its own design's magnets, one invocation per
// robot and one dispatch per step for all designs (instead of a dispatch per magnet and mode:
// batching exists to spread the per-dispatch cost over many designs). Per point and magnet:
// the closed form inside NEAR_SWITCH sizes, else the dipole sum of orders BATCH_NX..Z, the
// pipeline's constants (the orders the nearest workspace point beyond the switch needs, for
// the most demanding magnet of the run: BatchLayout::far_orders). Constant orders let the
// compiler unroll the node loops; per-lane orders made every node a gather on llvmpipe. CPU
// twin: batched_field in src/swarm/batch.rs.
override BATCH_NX: u32 = 1u;
override BATCH_NY: u32 = 1u;
override BATCH_NZ: u32 = 1u;

@compute @workgroup_size(WORKGROUP)
fn batch_field_main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let idx = (wg.x + wg.y * sp.groups_x) * WORKGROUP + li;
    if (idx >= sp.n_robots) {
        return;
    }
    let f = direct_field(design_of(idx), points[idx].xyz);
    field[2u * idx] = field[2u * idx] + f.a;
    field[2u * idx + 1u] = field[2u * idx + 1u] + f.c;
}

@compute @workgroup_size(WORKGROUP)
fn step_main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let idx = (wg.x + wg.y * sp.groups_x) * WORKGROUP + li;
    if (idx >= sp.n_robots) {
        return;
    }
    let step = clock[0] - 1u;
    let fa = field[2u * idx];
    let fc = field[2u * idx + 1u];
    field[2u * idx] = vec4<f32>(0.0);
    field[2u * idx + 1u] = vec4<f32>(0.0);
    let robot = u32(points[idx].w); // the robot's own index: its noise does not depend on the slot
    let q = qpos[idx];
    let s = advance_robot(pops[u32(q.w)], design_of(idx), robot, step, q, qvel[idx], fa, fc);
    qpos[idx] = s.q;
    qvel[idx] = s.vel;
    points[idx] = vec4<f32>(plane_point(s.q.xyz), f32(robot));
}

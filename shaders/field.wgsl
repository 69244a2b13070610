// Field kernel: one magnet's B and Jacobian, added into the running sums at the points of the
// work items. Prepended at load time by cuboid.wgsl (see src/gpu/shaders.rs). Driver:
// src/gpu/field.rs.
//
// The mode (near, far, mixed) is a pipeline-overridable constant, so each pipeline carries only
// its own work and no lane pays for a branch it does not take (GPU_NOTES.md: a run-time mode
// switch cost 1.45x). The driver sorts the workgroups of every magnet into the three modes and
// issues one dispatch per magnet and mode; within a dispatch no two items share a point, and
// successive dispatches see each other's sums.

override MODE: u32 = 0u; // 0 near (closed form), 1 far (dipole sum), 2 mixed (per point)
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
    _pad: u32,
};

@group(0) @binding(0) var<uniform> params: DispatchParams;
@group(0) @binding(1) var<uniform> magnet: Magnet;
// One item per workgroup: (group of 64 points, Gauss-Legendre orders nx, ny, nz).
@group(0) @binding(2) var<storage, read> items: array<vec4<u32>>;
@group(0) @binding(3) var<storage, read> points: array<vec4<f32>>;
// Two vec4 per point: (bx, by, bz, jxx), (jxy, jxz, jyy, jyz); jzz = -(jxx + jyy).
@group(0) @binding(4) var<storage, read_write> out: array<vec4<f32>>;

// Work items per workgroup (consecutive items): more than one spreads the per-workgroup cost
// of the dispatch over more points.
override ITEMS_PER_GROUP: u32 = 1u;

@compute @workgroup_size(64)
fn field_main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let first = (wg.x + wg.y * params.groups_x) * ITEMS_PER_GROUP;
    for (var k = 0u; k < ITEMS_PER_GROUP; k = k + 1u) {
        let item_index = first + k;
        if (item_index >= params.n_items) {
            return;
        }
        let item = items[item_index];
        let idx = item.x * 64u + li;
        if (idx < params.n_points) {
            let n = select(item.yzw, vec3<u32>(FAR_NX, FAR_NY, FAR_NZ), FAR_NX > 0u);
            let f = magnet_field(magnet, points[idx].xyz, vec4<u32>(MODE, n));
            out[2u * idx] = out[2u * idx] + vec4<f32>(f.b, f.jd.x);
            out[2u * idx + 1u] = out[2u * idx + 1u] + vec4<f32>(f.jo.x, f.jo.y, f.jd.y, f.jo.z);
        }
    }
}

// Field kernel: B and the Jacobian of all magnets at a list of points.
// Prepended at load time by cuboid.wgsl (see src/gpu/shaders.rs). Driver: src/gpu/field.rs.
//
// One workgroup handles 64 consecutive points. The plan holds, for every (workgroup, magnet),
// whether that group is wholly near, wholly far or mixed, and the Gauss-Legendre orders; it is
// the same for all invocations of a workgroup, so choosing near or far work does not diverge.

// keep in sync with FieldParams in src/gpu/layout.rs
struct FieldParams {
    n_points: u32,
    n_magnets: u32,
    groups_x: u32,
    _pad: u32,
};

@group(0) @binding(0) var<uniform> params: FieldParams;
@group(0) @binding(1) var<storage, read> magnets: array<Magnet>;
@group(0) @binding(2) var<storage, read> plan: array<vec4<u32>>;
@group(0) @binding(3) var<storage, read> points: array<vec4<f32>>;
// Two vec4 per point: (bx, by, bz, jxx), (jxy, jxz, jyy, jyz); jzz = -(jxx + jyy).
@group(0) @binding(4) var<storage, read_write> out: array<vec4<f32>>;

@compute @workgroup_size(64)
fn field_main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let group = wg.x + wg.y * params.groups_x;
    let idx = group * 64u + li;
    let p = points[min(idx, params.n_points - 1u)].xyz;
    var b = vec3<f32>(0.0);
    var jd = vec3<f32>(0.0);
    var jo = vec3<f32>(0.0);
    for (var m = 0u; m < params.n_magnets; m = m + 1u) {
        let f = magnet_field(magnets[m], p, plan[group * params.n_magnets + m]);
        b = b + f.b;
        jd = jd + f.jd;
        jo = jo + f.jo;
    }
    if (idx < params.n_points) {
        out[2u * idx] = vec4<f32>(b, jd.x);
        out[2u * idx + 1u] = vec4<f32>(jo.x, jo.y, jd.y, jo.z);
    }
}

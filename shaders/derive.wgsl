// Derived quantities from B and the Jacobian: |B|, grad |B| = J^T B / |B| and the force on a
// robot (eq. 18, DESIGN.md section 4). CPU twin: src/physics/force.rs and FieldSample.
// Driver: src/gpu/derive.rs.

// keep in sync with DeriveParams in src/gpu/layout.rs
struct DeriveParams {
    moment: vec4<f32>,  // fixed moment m, A m^2 (model 1)
    n_points: u32,
    model: u32,         // 0 saturated aligned, 1 fixed moment, 2 linear soft
    volume: f32,        // robot volume, m^3
    ms: f32,            // saturation magnetisation, A/m
    chi_eff: f32,       // effective susceptibility of the sphere (model 2)
    inv_mu0: f32,
    groups_x: u32,
    _pad: u32,
};

@group(0) @binding(0) var<uniform> dp: DeriveParams;
@group(0) @binding(1) var<storage, read> field: array<vec4<f32>>;
// Two vec4 per point: (|B|, d|B|/dx, d|B|/dy, d|B|/dz), (Fx, Fy, Fz, 0).
@group(0) @binding(2) var<storage, read_write> derived: array<vec4<f32>>;

@compute @workgroup_size(64)
fn derive_main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let idx = (wg.x + wg.y * dp.groups_x) * 64u + li;
    if (idx >= dp.n_points) {
        return;
    }
    let a = field[2u * idx];
    let c = field[2u * idx + 1u];
    let b = a.xyz;
    let jzz = -(a.w + c.z);
    let jac = mat3x3<f32>(
        vec3<f32>(a.w, c.x, c.y),
        vec3<f32>(c.x, c.z, c.w),
        vec3<f32>(c.y, c.w, jzz),
    );
    let mag = length(b);
    let bhat = select(vec3<f32>(0.0), b / mag, mag > 0.0);
    // J is symmetric, so J^T v = J v.
    let grad = jac * bhat;
    var m = vec3<f32>(0.0);
    if (dp.model == 0u) {
        m = dp.ms * bhat;
    } else if (dp.model == 1u) {
        m = dp.moment.xyz / dp.volume;
    } else {
        let lin = dp.chi_eff * dp.inv_mu0 * b;
        let ml = length(lin);
        m = select(lin, lin * (dp.ms / ml), ml > dp.ms);
    }
    let force = dp.volume * (jac * m);
    derived[2u * idx] = vec4<f32>(mag, grad);
    derived[2u * idx + 1u] = vec4<f32>(force, 0.0);
}

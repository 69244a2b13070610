// Derived quantities from B and the Jacobian (the field kernel's output): |B|,
// grad |B| = J^T B / |B| and the force on a robot, F = Vm J^T M (eq. 18; docs/swarm.md).
// CPU twin: FieldSample::grad_magnitude and physics::force (src/physics/). Driver:
// src/gpu/derive.rs.

// keep in sync with DeriveParams in src/gpu/layout.rs
struct DeriveParams {
    moment: vec4<f32>,  // fixed moment m, A m^2 (model 1)
    n_points: u32,
    model: u32,         // MODEL_* (src/gpu/shared.rs)
    volume: f32,        // robot volume, m^3
    ms: f32,            // saturation magnetisation, A/m
    chi_over_mu0: f32,  // chi_eff / mu0 (model 2), A/(m T)
    groups_x: u32,
    _pad0: u32,
    _pad1: u32,
};

@group(0) @binding(0) var<uniform> dp: DeriveParams;
// Two vec4 per point: (bx, by, bz, jxx), (jxy, jxz, jyy, jyz).
@group(0) @binding(1) var<storage, read> field: array<vec4<f32>>;
// Two vec4 per point: (|B|, d|B|/dx, d|B|/dy, d|B|/dz), (Fx, Fy, Fz, 0).
@group(0) @binding(2) var<storage, read_write> derived: array<vec4<f32>>;

@compute @workgroup_size(WORKGROUP)
fn derive_main(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let idx = (wg.x + wg.y * dp.groups_x) * WORKGROUP + li;
    if (idx >= dp.n_points) {
        return;
    }
    let a = field[2u * idx];
    let c = field[2u * idx + 1u];
    let b = a.xyz;
    // Symmetric, so J^T v = J v.
    let jac = mat3x3<f32>(
        vec3<f32>(a.w, c.x, c.y),
        vec3<f32>(c.x, c.z, c.w),
        vec3<f32>(c.y, c.w, -(a.w + c.z)),
    );
    let mag = length(b);
    let bhat = select(vec3<f32>(0.0), b / mag, mag > 0.0);
    var m = dp.ms * bhat;
    if (dp.model == MODEL_FIXED_MOMENT) {
        m = dp.moment.xyz / dp.volume;
    } else if (dp.model == MODEL_LINEAR_SOFT) {
        let lin = dp.chi_over_mu0 * b;
        let ml = length(lin);
        m = select(lin, lin * (dp.ms / ml), ml > dp.ms);
    }
    derived[2u * idx] = vec4<f32>(mag, jac * bhat);
    derived[2u * idx + 1u] = vec4<f32>(dp.volume * (jac * m), 0.0);
}

// Float32 field B and Jacobian of homogeneously magnetized cuboids, shared by the field kernels.
// CPU twins: src/physics/cuboid.rs (closed form) and src/physics/far_field.rs (dipole sum, plan).
//
// All lengths here are in units of the magnet's size (largest edge), so that every product and
// logarithm stays in range whatever the magnet's scale; the driver divides the Jacobian by the
// size. B depends on shape only.
//
// Near the magnet (|q| < NEAR_SWITCH sizes) the closed form is used, rewritten for float32:
// reflection into the positive octant, exact rewrites of ln(w + R) and 1/(R + w) for w < 0,
// the three logarithmic corner sums folded into one logarithm of a ratio of products each, the
// arctangents combined in pairs as the argument of a complex product (a difference of two
// arctangents lies in (-pi, pi), so no branch is lost), and our own ln and atan2 (Cephes
// polynomials, ~1e-7 relative) because llvmpipe's are only good to ~3e-6 absolute.
// Farther away the field is a sum of point dipoles on Gauss-Legendre nodes (no cancellation).

const INV_4PI: f32 = 0.0795774715459476679;
const PI: f32 = 3.14159265358979323846;
const HALF_PI: f32 = 1.57079632679489661923;
const QUARTER_PI: f32 = 0.78539816339744830962;
// NEAR_SWITCH (sizes) comes from the prelude of src/gpu/shared.rs (NEAR_SWITCH_SIZES).

// keep in sync with GpuMagnet in src/gpu/layout.rs
struct Magnet {
    rot_x: vec4<f32>,   // columns of R (local -> parent); rot_x.w = size (largest edge), m
    rot_y: vec4<f32>,
    rot_z: vec4<f32>,
    center: vec4<f32>,  // position, m; w unused
    half: vec4<f32>,    // half edge lengths in units of size; w unused
    pol: vec4<f32>,     // polarization J in the local frame, T; w unused
};

// B and the symmetric Jacobian: diagonal (xx, yy, zz) and off-diagonal (xy, xz, yz).
struct Field {
    b: vec3<f32>,
    jd: vec3<f32>,
    jo: vec3<f32>,
};

fn field_zero() -> Field {
    return Field(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
}

fn field_nan() -> Field {
    let n = bitcast<f32>(0x7fc00000u);
    return Field(vec3<f32>(n), vec3<f32>(n), vec3<f32>(n));
}

// Natural logarithm for normal positive x (Cephes logf).
fn ln_f32(x: f32) -> f32 {
    let bits = bitcast<u32>(x);
    var e = i32((bits >> 23u) & 0xffu) - 127;
    var m = bitcast<f32>((bits & 0x007fffffu) | 0x3f800000u);
    let big = m > 1.41421356237;
    m = select(m, 0.5 * m, big);
    e = e + select(0, 1, big);
    let f = m - 1.0;
    let z = f * f;
    var y = 7.0376836292e-2;
    y = y * f - 1.1514610310e-1;
    y = y * f + 1.1676998740e-1;
    y = y * f - 1.2420140846e-1;
    y = y * f + 1.4249322787e-1;
    y = y * f - 1.6668057665e-1;
    y = y * f + 2.0000714765e-1;
    y = y * f - 2.4999993993e-1;
    y = y * f + 3.3333331174e-1;
    y = y * f * z;
    let fe = f32(e);
    y = y - 2.12194440e-4 * fe;
    y = y - 0.5 * z;
    return f + y + 0.693359375 * fe;
}

// atan(t) for t in [0, 1] (Cephes atanf, reduced at tan(pi/8)).
fn atan_unit(t: f32) -> f32 {
    let big = t > 0.414213562373;
    let x = select(t, (t - 1.0) / (t + 1.0), big);
    let z = x * x;
    let p = (((8.05374449538e-2 * z - 1.38776856032e-1) * z + 1.99777106478e-1) * z
        - 3.33329491539e-1) * z * x + x;
    return p + select(0.0, QUARTER_PI, big);
}

// atan2(y, x) in (-pi, pi]; 0 at the origin.
fn atan2_f32(y: f32, x: f32) -> f32 {
    let ax = abs(x);
    let ay = abs(y);
    let mx = max(ax, ay);
    let mn = min(ax, ay);
    let t = select(mn / mx, 0.0, mx == 0.0);
    var r = atan_unit(t);
    r = select(r, HALF_PI - r, ay > ax);
    r = select(r, PI - r, x < 0.0);
    return select(r, -r, y < 0.0);
}

// Per-corner quantities of the closed form, for corner offsets (x, y, z).
struct Corner {
    inv_r: f32,
    cx: vec2<f32>,  // atan(yz/(xR)) as the argument of (|x|R, sign(x) yz); (1, 0) at x = 0
    cy: vec2<f32>,
    cz: vec2<f32>,
    fx: vec2<f32>,  // x + R as numerator / denominator, exact for x < 0
    fy: vec2<f32>,
    fz: vec2<f32>,
    qx: f32,        // 1 / (R (R + x)), exact for x < 0
    qy: f32,
    qz: f32,
};

fn sgn(v: f32) -> f32 {
    return select(1.0, -1.0, v < 0.0);
}

fn corner(x: f32, y: f32, z: f32) -> Corner {
    let x2 = x * x;
    let y2 = y * y;
    let z2 = z * z;
    let r = sqrt(x2 + y2 + z2);
    let rho_x = y2 + z2;
    let rho_y = x2 + z2;
    let rho_z = x2 + y2;
    var c: Corner;
    c.inv_r = 1.0 / r;
    c.cx = select(vec2<f32>(abs(x) * r, sgn(x) * y * z), vec2<f32>(1.0, 0.0), x == 0.0);
    c.cy = select(vec2<f32>(abs(y) * r, sgn(y) * x * z), vec2<f32>(1.0, 0.0), y == 0.0);
    c.cz = select(vec2<f32>(abs(z) * r, sgn(z) * x * y), vec2<f32>(1.0, 0.0), z == 0.0);
    c.fx = select(vec2<f32>(x + r, 1.0), vec2<f32>(rho_x, r - x), x < 0.0);
    c.fy = select(vec2<f32>(y + r, 1.0), vec2<f32>(rho_y, r - y), y < 0.0);
    c.fz = select(vec2<f32>(z + r, 1.0), vec2<f32>(rho_z, r - z), z < 0.0);
    c.qx = select(1.0 / (r + x), (r - x) / rho_x, x < 0.0) * c.inv_r;
    c.qy = select(1.0 / (r + y), (r - y) / rho_y, y < 0.0) * c.inv_r;
    c.qz = select(1.0 / (r + z), (r - z) / rho_z, z < 0.0) * c.inv_r;
    return c;
}

// arg(a) - arg(b) as atan2 of a * conj(b).
fn arg_diff(a: vec2<f32>, b: vec2<f32>) -> f32 {
    return atan2_f32(a.y * b.x - a.x * b.y, a.x * b.x + a.y * b.y);
}

// Multiplies a ratio (num, den) by f^s for s = +-1.
fn ratio_mul(acc: vec2<f32>, f: vec2<f32>, s: f32) -> vec2<f32> {
    return acc * select(f.yx, f, s > 0.0);
}

// Closed-form field at local point q of a box with half-sizes h (both in units of size),
// polarization pol (T). Faces: mean of both sides; edges and corners: NaN.
fn near_field_local(q_in: vec3<f32>, h: vec3<f32>, pol: vec3<f32>) -> Field {
    let aq = abs(q_in);
    let outside = any(aq > h);
    let on = u32(aq.x == h.x) + u32(aq.y == h.y) + u32(aq.z == h.z);
    if (!outside && on >= 2u) {
        return field_nan();
    }
    let inside_w = select(select(0.5, 1.0, on == 0u), 0.0, outside);

    let s = select(vec3<f32>(1.0), vec3<f32>(-1.0), q_in < vec3<f32>(0.0));
    let q = q_in * s;
    let j = pol * s;

    var pxx = 0.0;
    var pyy = 0.0;
    var pzz = 0.0;
    var lxy = vec2<f32>(1.0, 1.0);
    var lxz = vec2<f32>(1.0, 1.0);
    var lyz = vec2<f32>(1.0, 1.0);
    var pxyz = 0.0;
    var pxxy = 0.0;
    var pxyy = 0.0;
    var pxxz = 0.0;
    var pxzz = 0.0;
    var pyyz = 0.0;
    var pyzz = 0.0;
    for (var k = 0u; k < 4u; k = k + 1u) {
        let sx = select(1.0, -1.0, (k & 1u) != 0u);
        let sy = select(1.0, -1.0, (k & 2u) != 0u);
        let x = q.x + sx * h.x;
        let y = q.y + sy * h.y;
        let sxy = sx * sy;
        let a = corner(x, y, q.z + h.z); // sign +sxy
        let b = corner(x, y, q.z - h.z); // sign -sxy
        pxx = pxx - sxy * arg_diff(a.cx, b.cx);
        pyy = pyy - sxy * arg_diff(a.cy, b.cy);
        pzz = pzz - sxy * arg_diff(a.cz, b.cz);
        lxy = ratio_mul(ratio_mul(lxy, a.fz, sxy), b.fz, -sxy);
        lxz = ratio_mul(ratio_mul(lxz, a.fy, sxy), b.fy, -sxy);
        lyz = ratio_mul(ratio_mul(lyz, a.fx, sxy), b.fx, -sxy);
        pxyz = pxyz + sxy * (a.inv_r - b.inv_r);
        pxxy = pxxy + sxy * x * (a.qz - b.qz);
        pxyy = pxyy + sxy * y * (a.qz - b.qz);
        pxxz = pxxz + sxy * x * (a.qy - b.qy);
        pxzz = pxzz + sxy * ((q.z + h.z) * a.qy - (q.z - h.z) * b.qy);
        pyyz = pyyz + sxy * y * (a.qx - b.qx);
        pyzz = pyzz + sxy * ((q.z + h.z) * a.qx - (q.z - h.z) * b.qx);
    }
    let pxy = ln_f32(lxy.x / lxy.y);
    let pxz = ln_f32(lxz.x / lxz.y);
    let pyz = ln_f32(lyz.x / lyz.y);
    let pxxx = -(pxyy + pxzz);
    let pyyy = -(pxxy + pyzz);
    let pzzz = -(pxxz + pyyz);

    var f: Field;
    let br = INV_4PI * vec3<f32>(
        pxx * j.x + pxy * j.y + pxz * j.z,
        pxy * j.x + pyy * j.y + pyz * j.z,
        pxz * j.x + pyz * j.y + pzz * j.z,
    ) + inside_w * j;
    // dB_i/dx_k = 1/(4 pi) sum_j P_ijk J_j
    let jxx = INV_4PI * (pxxx * j.x + pxxy * j.y + pxxz * j.z);
    let jyy = INV_4PI * (pxyy * j.x + pyyy * j.y + pyyz * j.z);
    let jzz = INV_4PI * (pxzz * j.x + pyzz * j.y + pzzz * j.z);
    let jxy = INV_4PI * (pxxy * j.x + pxyy * j.y + pxyz * j.z);
    let jxz = INV_4PI * (pxxz * j.x + pxyz * j.y + pxzz * j.z);
    let jyz = INV_4PI * (pxyz * j.x + pyyz * j.y + pyzz * j.z);
    f.b = br * s;
    f.jd = vec3<f32>(jxx, jyy, jzz);
    f.jo = vec3<f32>(jxy * s.x * s.y, jxz * s.x * s.z, jyz * s.y * s.z);
    return f;
}

// Gauss-Legendre nodes and weights for orders 1..6, concatenated; order n starts at n(n-1)/2.
// keep in sync with GL_NODES / GL_WEIGHTS in src/physics/far_field.rs
var<private> GL_NODES: array<f32, 21> = array<f32, 21>(
    0.0,
    -0.5773502691896258, 0.5773502691896258,
    -0.7745966692414834, 0.0, 0.7745966692414834,
    -0.8611363115940526, -0.3399810435848563, 0.3399810435848563, 0.8611363115940526,
    -0.906179845938664, -0.5384693101056831, 0.0, 0.5384693101056831, 0.906179845938664,
    -0.9324695142031521, -0.6612093864662645, -0.2386191860831969,
    0.2386191860831969, 0.6612093864662645, 0.9324695142031521,
);
var<private> GL_WEIGHTS: array<f32, 21> = array<f32, 21>(
    2.0,
    1.0, 1.0,
    0.5555555555555556, 0.8888888888888888, 0.5555555555555556,
    0.3478548451374538, 0.6521451548625461, 0.6521451548625461, 0.3478548451374538,
    0.2369268850561891, 0.4786286704993665, 0.5688888888888889, 0.4786286704993665,
    0.2369268850561891,
    0.1713244923791704, 0.3607615730481386, 0.467913934572691,
    0.467913934572691, 0.3607615730481386, 0.1713244923791704,
);

// Dipole-sum field at local point q (units of size) with orders n per axis.
// Per node (weight w, offset r from the node): B += w (3 (J.r) r / r^5 - J / r^3) and
// dB_i/dx_k += 3 w / r^5 (J_i r_k + J_k r_i + (J.r) d_ik - 5 (J.r) r_i r_k / r^2). Both are
// accumulated through the node sums s0 = sum w/r^3, a = sum 3w r/r^5, t = sum 3w (J.r)/r^5,
// v = sum 3w (J.r) r/r^5 and M = sum 15 w (J.r) r r^T / r^7, so that
// B = v - s0 J and J_ik = J_i a_k + a_i J_k + t d_ik - M_ik (about 45 operations per node
// instead of 75).
fn far_field_local(q: vec3<f32>, h: vec3<f32>, pol: vec3<f32>, n: vec3<u32>) -> Field {
    let scale = h.x * h.y * h.z * INV_4PI;
    let s0i = n * (n - vec3<u32>(1u)) / vec3<u32>(2u);
    var s0 = 0.0;
    var a = vec3<f32>(0.0);
    var t = 0.0;
    var v = vec3<f32>(0.0);
    var md = vec3<f32>(0.0);
    var mo = vec3<f32>(0.0);
    for (var i = 0u; i < n.x; i = i + 1u) {
        let xi = GL_NODES[s0i.x + i] * h.x;
        let wi = GL_WEIGHTS[s0i.x + i] * scale;
        for (var jj = 0u; jj < n.y; jj = jj + 1u) {
            let yj = GL_NODES[s0i.y + jj] * h.y;
            let wj = GL_WEIGHTS[s0i.y + jj] * wi;
            for (var k = 0u; k < n.z; k = k + 1u) {
                let zk = GL_NODES[s0i.z + k] * h.z;
                let w = GL_WEIGHTS[s0i.z + k] * wj;
                let r = q - vec3<f32>(xi, yj, zk);
                let inv_r = inverseSqrt(dot(r, r));
                let inv_r2 = inv_r * inv_r;
                let wr3 = w * inv_r2 * inv_r;
                let c = 3.0 * wr3 * inv_r2;
                let cj = c * dot(pol, r);
                s0 = s0 + wr3;
                a = a + c * r;
                t = t + cj;
                v = v + cj * r;
                // With the unit vector u, not r and 1/r^2: 5 cj / r^2 underflows float32 beyond
                // about 1e6 magnet sizes (docs/physics.md), u u stays of order one.
                let u = r * inv_r;
                let e = 5.0 * cj;
                md = md + e * (u * u);
                mo = mo + e * vec3<f32>(u.x * u.y, u.x * u.z, u.y * u.z);
            }
        }
    }
    let b = v - s0 * pol;
    let jd = 2.0 * pol * a + vec3<f32>(t) - md;
    let jo = vec3<f32>(
        pol.x * a.y + pol.y * a.x,
        pol.x * a.z + pol.z * a.x,
        pol.y * a.z + pol.z * a.y,
    ) - mo;
    return Field(b, jd, jo);
}

fn field_select(a: Field, b: Field, use_b: bool) -> Field {
    return Field(select(a.b, b.b, use_b), select(a.jd, b.jd, use_b), select(a.jo, b.jo, use_b));
}

// The field of magnet `mg` at parent-frame point p (m), by plan entry `mode`
// (x: 0 near, 1 far, 2 mixed; yzw: Gauss-Legendre orders), in the parent frame, T and T/m.
fn magnet_field(mg: Magnet, p: vec3<f32>, mode: vec4<u32>) -> Field {
    let size = mg.rot_x.w;
    let rot = mat3x3<f32>(mg.rot_x.xyz, mg.rot_y.xyz, mg.rot_z.xyz);
    let q = (transpose(rot) * (p - mg.center.xyz)) / size;
    var f: Field;
    if (mode.x == MODE_NEAR) {
        f = near_field_local(q, mg.half.xyz, mg.pol.xyz);
    } else if (mode.x == MODE_FAR) {
        f = far_field_local(q, mg.half.xyz, mg.pol.xyz, mode.yzw);
    } else {
        let fnear = near_field_local(q, mg.half.xyz, mg.pol.xyz);
        let ff = far_field_local(q, mg.half.xyz, mg.pol.xyz, mode.yzw);
        f = field_select(fnear, ff, dot(q, q) >= NEAR_SWITCH * NEAR_SWITCH);
    }
    // Back to the parent frame: B -> R B, J -> R J R^T / size.
    let jl = mat3x3<f32>(
        vec3<f32>(f.jd.x, f.jo.x, f.jo.y),
        vec3<f32>(f.jo.x, f.jd.y, f.jo.z),
        vec3<f32>(f.jo.y, f.jo.z, f.jd.z),
    );
    let jp = rot * jl * transpose(rot) * (1.0 / size);
    return Field(rot * f.b, vec3<f32>(jp[0].x, jp[1].y, jp[2].z), vec3<f32>(jp[1].x, jp[2].x, jp[2].y));
}

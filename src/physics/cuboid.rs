//! Closed-form field and field Jacobian of one homogeneously magnetized cuboid, in its own
//! frame (centre at the origin, edges along the axes), in f64.
//!
//! # Model
//! The magnet is replaced by its surface charges sigma = M . n (docs/physics.md; Yang 1990,
//! Engel-Herbert & Hesjedal 2005). With `Phi(r) = integral over the box of dV' / |r - r'|`,
//! the H field is `H_i = 1/(4 pi) sum_j M_j d_i d_j Phi`, so with the polarization J = mu0 M
//!
//! ```text
//! B_i      = 1/(4 pi) sum_j J_j  d_i d_j Phi        (+ J_i inside the magnet)
//! dB_i/dx_k = 1/(4 pi) sum_j J_j  d_i d_j d_k Phi
//! ```
//!
//! `Phi` is a signed sum over the 8 corners of one antiderivative `F(X, Y, Z)` with
//! `d_X d_Y d_Z F = 1/R`, evaluated at the corner offsets `X = x -+ a` etc. Its second
//! derivatives are `ln(Z + R)` (mixed) and `-atan(YZ / (XR))` (diagonal); the third
//! derivatives are `1/R`, `X / (R (R + Z))` and their permutations. The three pure third
//! derivatives follow from `d_k (laplacian Phi) = 0`, which holds inside and outside the box.
//!
//! # Numerical stability
//! `ln(Z + R)` and `1 / (R + Z)` lose all digits when `Z < 0` and `X^2 + Y^2 << Z^2`, which is
//! the case on the extension of an edge. The observer is therefore reflected into the positive
//! octant (the box is symmetric under each reflection; the polarization and the result are
//! reflected back, as magpylib does, Cichon 2019), where only corners of the near side can have
//! a negative offset, and such a corner is evaluated through `Z + R = (X^2 + Y^2) / (R - Z)`.
//! Both forms are exact rewrites; no branch changes the value, only its rounding.
//!
//! # Singular points (documented behaviour)
//! - **On a face** (one local coordinate exactly at the half-size, the other two strictly
//!   inside): the field is discontinuous there. We return the mean of the two one-sided
//!   limits, for H and for B alike (B = mu0 H + J / 2). Each `atan` term is taken as 0 at
//!   `X = 0`, which is exactly the mean of its two limits; the Jacobian is continuous there.
//! - **On an edge or corner** (two or three coordinates exactly at the half-size, the rest not
//!   outside): H diverges logarithmically and the Jacobian like 1/distance. No finite value is
//!   right, so every component of B and of the Jacobian is NaN, so that a silent wrong number
//!   cannot enter an analysis; callers (the CLI) count and report such points.
//! - On the extension of an edge (outside the magnet) the field is finite and smooth, and is
//!   computed without loss of precision.

use glam::{DMat3, DVec3};

use super::constants::INV_4PI;
use super::sample::FieldSample;

/// Corner sums of the second and third derivatives of `Phi`, the box's volume potential.
#[derive(Debug, Default, Clone, Copy)]
struct PotentialDerivatives {
    xx: f64,
    yy: f64,
    zz: f64,
    xy: f64,
    xz: f64,
    yz: f64,
    xyz: f64,
    xxy: f64,
    xyy: f64,
    xxz: f64,
    xzz: f64,
    yyz: f64,
    yzz: f64,
}

/// `w + R` as a fraction `(numerator, denominator)`, where `w` is one corner offset and `rho2`
/// the sum of squares of the other two. For `w < 0` it is `rho2 / (R - w)`, exact and free of
/// the cancellation of `w + R`.
#[inline]
fn w_plus_r(w: f64, rho2: f64, r: f64) -> (f64, f64) {
    if w >= 0.0 {
        (w + r, 1.0)
    } else {
        (rho2, r - w)
    }
}

/// Accumulates `sum_corners s ln(w + R)` as one logarithm of a ratio of products: fewer
/// logarithms, and a rounding error of a few eps instead of eps times each log's magnitude.
#[derive(Debug, Clone, Copy)]
struct LogSum {
    num: f64,
    den: f64,
}

impl LogSum {
    const ONE: Self = Self { num: 1.0, den: 1.0 };

    #[inline]
    fn add(&mut self, s: f64, (n, d): (f64, f64)) {
        if s > 0.0 {
            self.num *= n;
            self.den *= d;
        } else {
            self.num *= d;
            self.den *= n;
        }
    }

    #[inline]
    fn ln(self) -> f64 {
        (self.num / self.den).ln()
    }
}

/// `1 / (R (R + w))` by the same stable rewrite as [`w_plus_r`].
#[inline]
fn inv_r_r_plus_w(w: f64, rho2: f64, r: f64) -> f64 {
    if w >= 0.0 {
        1.0 / (r * (r + w))
    } else {
        (r - w) / (r * rho2)
    }
}

/// `atan(u v / (w R))`, taken as 0 at `w = 0` (the mean of its one-sided limits, see the module
/// documentation on faces).
#[inline]
fn atan_term(u: f64, v: f64, w: f64, r: f64) -> f64 {
    if w == 0.0 {
        0.0
    } else {
        w.signum() * (u * v).atan2(w.abs() * r)
    }
}

/// Corner sums for an observer `q` in the positive octant (`q >= 0` componentwise) of a box
/// with half-sizes `h`.
fn potential_derivatives(q: DVec3, h: DVec3) -> PotentialDerivatives {
    let mut d = PotentialDerivatives::default();
    let (mut lxy, mut lxz, mut lyz) = (LogSum::ONE, LogSum::ONE, LogSum::ONE);
    let xs = [(q.x + h.x, 1.0), (q.x - h.x, -1.0)];
    let ys = [(q.y + h.y, 1.0), (q.y - h.y, -1.0)];
    let zs = [(q.z + h.z, 1.0), (q.z - h.z, -1.0)];
    for &(x, sx) in &xs {
        for &(y, sy) in &ys {
            for &(z, sz) in &zs {
                let s = sx * sy * sz;
                let (x2, y2, z2) = (x * x, y * y, z * z);
                let r = (x2 + y2 + z2).sqrt();
                let (rho_x, rho_y, rho_z) = (y2 + z2, x2 + z2, x2 + y2);

                d.xx -= s * atan_term(y, z, x, r);
                d.yy -= s * atan_term(x, z, y, r);
                d.zz -= s * atan_term(x, y, z, r);
                lxy.add(s, w_plus_r(z, rho_z, r));
                lxz.add(s, w_plus_r(y, rho_y, r));
                lyz.add(s, w_plus_r(x, rho_x, r));

                let qx = inv_r_r_plus_w(x, rho_x, r);
                let qy = inv_r_r_plus_w(y, rho_y, r);
                let qz = inv_r_r_plus_w(z, rho_z, r);
                d.xyz += s / r;
                d.xxy += s * x * qz;
                d.xyy += s * y * qz;
                d.xxz += s * x * qy;
                d.xzz += s * z * qy;
                d.yyz += s * y * qx;
                d.yzz += s * z * qx;
            }
        }
    }
    d.xy = lxy.ln();
    d.xz = lxz.ln();
    d.yz = lyz.ln();
    d
}

/// Where a local point lies relative to the magnet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Region {
    /// Strictly outside.
    Outside,
    /// Strictly inside.
    Inside,
    /// On a face: exactly one coordinate at the half-size, the others strictly inside.
    Face,
    /// On an edge or a corner: the field is singular there.
    Edge,
}

/// Classifies a local point `p` against a box of half-sizes `h` by exact comparison.
pub fn region(p: DVec3, h: DVec3) -> Region {
    let q = p.abs();
    if q.x > h.x || q.y > h.y || q.z > h.z {
        return Region::Outside;
    }
    let on = (q.x == h.x) as u8 + (q.y == h.y) as u8 + (q.z == h.z) as u8;
    match on {
        0 => Region::Inside,
        1 => Region::Face,
        _ => Region::Edge,
    }
}

/// B (tesla) and its Jacobian (T/m) at local point `p` of a cuboid with full edge lengths
/// `dimension` (m) and polarization `polarization` (T), both in the magnet's frame.
///
/// See the module documentation for the model and the values returned at singular points.
pub fn cuboid_field_local(dimension: DVec3, polarization: DVec3, p: DVec3) -> FieldSample {
    let h = 0.5 * dimension;
    let inside_weight = match region(p, h) {
        Region::Outside => 0.0,
        Region::Inside => 1.0,
        Region::Face => 0.5,
        Region::Edge => return FieldSample::nan(),
    };

    // Reflect into the positive octant; `s` holds the reflection (+1 for x = 0).
    let s = DVec3::new(sign(p.x), sign(p.y), sign(p.z));
    let q = p * s;
    let j = polarization * s;
    let d = potential_derivatives(q, h);

    // Second-derivative matrix d_i d_j Phi (symmetric).
    let phi2 = DMat3::from_cols(
        DVec3::new(d.xx, d.xy, d.xz),
        DVec3::new(d.xy, d.yy, d.yz),
        DVec3::new(d.xz, d.yz, d.zz),
    );
    let b_reflected = INV_4PI * (phi2 * j) + inside_weight * j;

    // Third derivatives; the pure ones from d_k laplacian(Phi) = 0.
    let xxx = -(d.xyy + d.xzz);
    let yyy = -(d.xxy + d.yzz);
    let zzz = -(d.xxz + d.yyz);
    // Jacobian column k = d B / d x_k = 1/(4 pi) (d_k phi2) j.
    let dk_phi2 = [
        DMat3::from_cols(
            DVec3::new(xxx, d.xxy, d.xxz),
            DVec3::new(d.xxy, d.xyy, d.xyz),
            DVec3::new(d.xxz, d.xyz, d.xzz),
        ),
        DMat3::from_cols(
            DVec3::new(d.xxy, d.xyy, d.xyz),
            DVec3::new(d.xyy, yyy, d.yyz),
            DVec3::new(d.xyz, d.yyz, d.yzz),
        ),
        DMat3::from_cols(
            DVec3::new(d.xxz, d.xyz, d.xzz),
            DVec3::new(d.xyz, d.yyz, d.yzz),
            DVec3::new(d.xzz, d.yzz, zzz),
        ),
    ];
    let jac_reflected = DMat3::from_cols(
        INV_4PI * (dk_phi2[0] * j),
        INV_4PI * (dk_phi2[1] * j),
        INV_4PI * (dk_phi2[2] * j),
    );

    // Reflect back: B_i -> s_i B_i, J_ik -> s_i s_k J_ik.
    let b = b_reflected * s;
    let jacobian = DMat3::from_cols(
        jac_reflected.x_axis * s * s.x,
        jac_reflected.y_axis * s * s.y,
        jac_reflected.z_axis * s * s.z,
    );
    let sample = FieldSample { b, jacobian };
    if sample.is_finite() {
        sample
    } else {
        // Edges were caught above; this is reached only for non-finite or overflowing input.
        FieldSample::nan()
    }
}

#[inline]
fn sign(v: f64) -> f64 {
    if v < 0.0 {
        -1.0
    } else {
        1.0
    }
}

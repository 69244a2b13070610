//! Forward-mode automatic differentiation: a value with its derivatives with respect to `N`
//! parameters, carried through the arithmetic of a residual. The bundle adjustment's Jacobian
//! comes from it (exact to rounding), not from central differences, whose step is a compromise
//! between truncation and rounding and costs two residual evaluations per parameter.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// A value and its gradient with respect to `N` parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dual<const N: usize> {
    /// The value.
    pub v: f64,
    /// Its partial derivatives.
    pub d: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// A constant (zero derivatives).
    pub fn constant(v: f64) -> Self {
        Self { v, d: [0.0; N] }
    }

    /// Parameter `i` with value `v`.
    pub fn var(v: f64, i: usize) -> Self {
        let mut d = [0.0; N];
        d[i] = 1.0;
        Self { v, d }
    }

    /// `f(v)` with derivative `df` at `v` (the chain rule).
    fn chain(self, f: f64, df: f64) -> Self {
        let mut d = self.d;
        d.iter_mut().for_each(|x| *x *= df);
        Self { v: f, d }
    }

    /// Square root.
    pub fn sqrt(self) -> Self {
        let r = self.v.sqrt();
        self.chain(r, 0.5 / r)
    }

    /// Sine.
    pub fn sin(self) -> Self {
        self.chain(self.v.sin(), self.v.cos())
    }

    /// Cosine.
    pub fn cos(self) -> Self {
        self.chain(self.v.cos(), -self.v.sin())
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    fn add(mut self, o: Self) -> Self {
        self.v += o.v;
        self.d.iter_mut().zip(o.d).for_each(|(a, b)| *a += b);
        self
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    fn sub(mut self, o: Self) -> Self {
        self.v -= o.v;
        self.d.iter_mut().zip(o.d).for_each(|(a, b)| *a -= b);
        self
    }
}

impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        let mut d = [0.0; N];
        for (k, x) in d.iter_mut().enumerate() {
            *x = self.d[k] * o.v + self.v * o.d[k];
        }
        Self { v: self.v * o.v, d }
    }
}

impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.v;
        let v = self.v * inv;
        let mut d = [0.0; N];
        for (k, x) in d.iter_mut().enumerate() {
            *x = (self.d[k] - v * o.d[k]) * inv;
        }
        Self { v, d }
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    fn neg(self) -> Self {
        self.chain(-self.v, -1.0)
    }
}

impl<const N: usize> Add<f64> for Dual<N> {
    type Output = Self;
    fn add(mut self, o: f64) -> Self {
        self.v += o;
        self
    }
}

impl<const N: usize> Sub<f64> for Dual<N> {
    type Output = Self;
    fn sub(mut self, o: f64) -> Self {
        self.v -= o;
        self
    }
}

impl<const N: usize> Mul<f64> for Dual<N> {
    type Output = Self;
    fn mul(self, o: f64) -> Self {
        self.chain(self.v * o, o)
    }
}

/// A 3-vector of duals.
pub type DualVec3<const N: usize> = [Dual<N>; 3];

/// The rotation of `p` by the rotation vector `r` (axis times angle, rad; Rodrigues'
/// formula, as [`super::pose::from_pose6`]). Below an angle of 1e-6 rad the series
/// `sin t / t ~ 1 - t^2 / 6`, `(1 - cos t) / t^2 ~ 1/2 - t^2 / 24` replace the ratios, whose
/// quotients lose all digits there (and are 0/0 at zero).
pub fn rotate<const N: usize>(r: &DualVec3<N>, p: &DualVec3<N>) -> DualVec3<N> {
    let t2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    let (a, b) = if t2.v < 1e-12 {
        (
            Dual::constant(1.0) - t2 * (1.0 / 6.0),
            Dual::constant(0.5) - t2 * (1.0 / 24.0),
        )
    } else {
        let t = t2.sqrt();
        (t.sin() / t, (Dual::constant(1.0) - t.cos()) / t2)
    };
    let cross = |u: &DualVec3<N>, v: &DualVec3<N>| {
        [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ]
    };
    let rxp = cross(r, p);
    let rxrxp = cross(r, &rxp);
    [
        p[0] + a * rxp[0] + b * rxrxp[0],
        p[1] + a * rxp[1] + b * rxrxp[1],
        p[2] + a * rxp[2] + b * rxrxp[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    /// The rotation agrees with glam's, and its derivatives with central differences.
    #[test]
    fn rotation_and_its_derivatives() {
        let mut rng = crate::rng::SplitMix64::new(5);
        for case in 0..100 {
            let scale = if case % 4 == 0 { 1e-8 } else { 2.0 };
            let r0: [f64; 3] = std::array::from_fn(|_| scale * (rng.unit() - 0.5));
            let p: [f64; 3] = std::array::from_fn(|_| rng.unit() - 0.5);
            let r: DualVec3<3> = std::array::from_fn(|i| Dual::var(r0[i], i));
            let pd: DualVec3<3> = p.map(Dual::constant);
            let q = rotate(&r, &pd);
            let t = super::super::pose::from_pose6(&[r0[0], r0[1], r0[2], 0.0, 0.0, 0.0]);
            let want = t.transform_vector3(DVec3::from(p));
            for i in 0..3 {
                assert!((q[i].v - want[i]).abs() < 1e-14, "value {i}");
            }
            for k in 0..3 {
                let h = 1e-6;
                let (mut rp, mut rm) = (r0, r0);
                rp[k] += h;
                rm[k] -= h;
                let f = |r: [f64; 3]| {
                    super::super::pose::from_pose6(&[r[0], r[1], r[2], 0.0, 0.0, 0.0])
                        .transform_vector3(DVec3::from(p))
                };
                let fd = (f(rp) - f(rm)) / (2.0 * h);
                for i in 0..3 {
                    // Central differences with h = 1e-6 on values of order 1: error ~1e-10.
                    assert!(
                        (fd[i] - q[i].d[k]).abs() < 1e-8,
                        "d{i}/dr{k}: {} vs {}",
                        fd[i],
                        q[i].d[k]
                    );
                }
            }
        }
    }
}

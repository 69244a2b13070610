//! A plane in the actuator frame, parametrised by two orthonormal in-plane axes.

use glam::DVec3;

/// `origin + s u + t v` for in-plane coordinates (s, t), metres. `u` and `v` are orthonormal;
/// the normal is `u x v`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// A point of the plane, m.
    pub origin: DVec3,
    /// First in-plane axis (unit).
    pub u: DVec3,
    /// Second in-plane axis (unit, orthogonal to `u`).
    pub v: DVec3,
}

impl Plane {
    /// The plane through `origin` spanned by `u` and `v`, orthonormalised (Gram-Schmidt).
    /// Returns `None` when the axes are zero or parallel.
    pub fn new(origin: DVec3, u: DVec3, v: DVec3) -> Option<Self> {
        let u = u.try_normalize()?;
        let v = (v - u * u.dot(v)).try_normalize()?;
        Some(Self { origin, u, v })
    }

    /// The xz-plane at y = `y` (u = x, v = z): the workspace plane of the paper's actuator.
    pub fn xz(y: f64) -> Self {
        Self {
            origin: DVec3::new(0.0, y, 0.0),
            u: DVec3::X,
            v: DVec3::Z,
        }
    }

    /// The unit normal `u x v`.
    pub fn normal(&self) -> DVec3 {
        self.u.cross(self.v)
    }

    /// The point with in-plane coordinates (s, t).
    pub fn point(&self, s: f64, t: f64) -> DVec3 {
        self.origin + self.u * s + self.v * t
    }
}

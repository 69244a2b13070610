//! The field at one point: B and its Jacobian.

use glam::{DMat3, DVec3};

/// B (tesla) and its Jacobian `J[i][k] = dB_i / dx_k` (T/m) at one point.
///
/// The Jacobian is a `DMat3` whose column k is `dB/dx_k`, so `jacobian.col(k)[i]` (row i,
/// column k) is `dB_i/dx_k`, `jacobian * v` is the derivative of B along `v`, and
/// `jacobian.transpose() * m` is the force `grad(m . B)` on a fixed moment m.
/// Outside magnets the Jacobian is symmetric and traceless (curl B = 0, div B = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldSample {
    /// Flux density B, tesla.
    pub b: DVec3,
    /// `dB_i/dx_k`, T/m (column k is `dB/dx_k`).
    pub jacobian: DMat3,
}

impl FieldSample {
    /// No field.
    pub const ZERO: Self = Self {
        b: DVec3::ZERO,
        jacobian: DMat3::ZERO,
    };

    /// B alone, from a kernel that does not compute the Jacobian (the GPU's B-only kernel):
    /// the Jacobian is NaN, so that a reader that should not have used it shows it.
    pub fn b_only(b: DVec3) -> Self {
        Self {
            b,
            jacobian: DMat3::NAN,
        }
    }

    /// The value returned at singular points (edges and corners of a magnet).
    pub fn nan() -> Self {
        Self {
            b: DVec3::NAN,
            jacobian: DMat3::from_cols(DVec3::NAN, DVec3::NAN, DVec3::NAN),
        }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.b.is_finite() && self.jacobian.is_finite()
    }

    /// The Jacobian as `[[dBx/dx, dBx/dy, dBx/dz], [dBy/dx, ...], [dBz/dx, ...]]` (row i = B_i).
    pub fn jacobian_rows(&self) -> [[f64; 3]; 3] {
        let t = self.jacobian.transpose();
        [
            t.x_axis.to_array(),
            t.y_axis.to_array(),
            t.z_axis.to_array(),
        ]
    }

    /// The same field expressed in a parent frame, given the rotation `r` (local -> parent).
    /// B rotates as a vector, the Jacobian as a tensor: `R J R^T`.
    pub fn rotated(&self, r: DMat3) -> Self {
        Self {
            b: r * self.b,
            jacobian: r * self.jacobian * r.transpose(),
        }
    }

    /// |B|, tesla.
    pub fn magnitude(&self) -> f64 {
        self.b.length()
    }

    /// grad |B| = J^T B / |B| (T/m); zero where B = 0, where |B| is not differentiable.
    pub fn grad_magnitude(&self) -> DVec3 {
        let m = self.b.length();
        if m > 0.0 {
            self.jacobian.transpose() * self.b / m
        } else {
            DVec3::ZERO
        }
    }
}

impl std::ops::Add for FieldSample {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            b: self.b + o.b,
            jacobian: self.jacobian + o.jacobian,
        }
    }
}

impl std::ops::AddAssign for FieldSample {
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

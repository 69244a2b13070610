//! Sensor model of section 3: pinhole intrinsics K (eq. 3) with OpenCV's distortion model
//! (radial k1, k2, k3 over the rational k4, k5, k6; tangential p1, p2), the terms a calibration
//! estimates ([`DistortionTerms`]), and poses `a_T_b` (eq. 4) as rigid transforms mapping
//! coordinates in frame b to frame a.

use glam::{DAffine3, DVec2, DVec3};

/// Pinhole intrinsics, pixels: u = fx x' + cx, v = fy y' + cy on distorted normalised
/// coordinates (x', y').
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along u, px.
    pub fx: f64,
    /// Focal length along v, px.
    pub fy: f64,
    /// Principal point u, px.
    pub cx: f64,
    /// Principal point v, px.
    pub cy: f64,
}

/// Distortion coefficients, OpenCV's model: with r^2 = x^2 + y^2 on normalised coordinates,
/// the radial factor is (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6), and
/// p1, p2 add decentring. With k4 = k5 = k6 = 0 (the default) it is the Brown-Conrady model.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Distortion {
    /// Radial r^2.
    pub k1: f64,
    /// Radial r^4.
    pub k2: f64,
    /// Tangential.
    pub p1: f64,
    /// Tangential.
    pub p2: f64,
    /// Radial r^6.
    pub k3: f64,
    /// Rational denominator r^2.
    pub k4: f64,
    /// Rational denominator r^4.
    pub k5: f64,
    /// Rational denominator r^6.
    pub k6: f64,
}

impl Distortion {
    /// Distorts normalised coordinates. The radial factor's denominator is 1 exactly where
    /// k4 = k5 = k6 = 0, so the Brown-Conrady model's results are unchanged by the division.
    pub fn apply(&self, p: DVec2) -> DVec2 {
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = (1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3)))
            / (1.0 + r2 * (self.k4 + r2 * (self.k5 + r2 * self.k6)));
        DVec2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// Inverts [`Self::apply`]: fixed-point iteration first (20 iterations reach the rounding
    /// of the model for the mild distortion of lab optics, |k1| r^2 < 0.3), then, where that
    /// has not converged to 1e-14 (a wide lens, whose radial factor's slope is far from 1),
    /// Newton's method on a
    /// central-difference Jacobian. Where even Newton fails (a point beyond the fold of a
    /// strongly distorting model, which no undistorted point maps to) the last iterate is
    /// returned.
    pub fn remove(&self, d: DVec2) -> DVec2 {
        let mut p = d;
        for _ in 0..20 {
            let e = self.apply(p) - d;
            p -= e;
        }
        // The lab optics' case ends here, at the rounding of the model (a few 1e-17).
        if (self.apply(p) - d).length() <= 1e-14 {
            return p;
        }
        if !p.is_finite() {
            p = d;
        }
        for _ in 0..50 {
            let e = self.apply(p) - d;
            if e.length() <= 1e-15 {
                break;
            }
            let h = 1e-7;
            let jx = (self.apply(p + DVec2::X * h) - self.apply(p - DVec2::X * h)) / (2.0 * h);
            let jy = (self.apply(p + DVec2::Y * h) - self.apply(p - DVec2::Y * h)) / (2.0 * h);
            let det = jx.x * jy.y - jy.x * jx.y;
            if !det.is_finite() || det.abs() < 1e-12 {
                break;
            }
            p -= DVec2::new(jy.y * e.x - jy.x * e.y, -jx.y * e.x + jx.x * e.y) / det;
        }
        p
    }
}

/// Which distortion coefficients a calibration estimates; the others are held at zero. Named
/// in rig files as a list of terms, e.g. `distortion = ["k1", "k2", "p1", "p2", "k3"]`
/// (OpenCV's default five), or `["k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"]` (its rational
/// model, `CALIB_RATIONAL_MODEL`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DistortionTerms(u8);

impl DistortionTerms {
    /// The terms in the order of OpenCV's coefficient vector, which is also the order of the
    /// solvers' parameters after fx, fy, cx, cy.
    pub const NAMES: [&'static str; 8] = ["k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"];

    /// A camera's default: k1, k2, p1, p2 (k3 only matters near the corners of wide lenses).
    pub const CAMERA: Self = Self(0b1111);
    /// A microscope's default: k1 alone. It sees normalised coordinates of a few 1e-2, where
    /// r^4 terms and decentring are unobservable.
    pub const MICROSCOPE: Self = Self(0b1);

    /// No term estimated.
    pub const NONE: Self = Self(0);
    /// Every term: OpenCV's rational model.
    pub const ALL: Self = Self(0xff);

    /// The set named by `names` (each one of [`Self::NAMES`], none twice); the error says
    /// which name is wrong.
    pub fn from_names<'a>(names: impl IntoIterator<Item = &'a str>) -> Result<Self, String> {
        let mut bits = 0u8;
        for n in names {
            let i = Self::NAMES.iter().position(|k| *k == n).ok_or_else(|| {
                format!(
                    "`{n}` is not a distortion term; expected some of {}",
                    Self::NAMES.join(", ")
                )
            })?;
            if bits & (1 << i) != 0 {
                return Err(format!("`{n}` is named twice"));
            }
            bits |= 1 << i;
        }
        Ok(Self(bits))
    }

    /// The names of the terms estimated, in [`Self::NAMES`] order.
    pub fn names(&self) -> Vec<&'static str> {
        (0..8)
            .filter(|i| self.0 & (1 << i) != 0)
            .map(|i| Self::NAMES[i])
            .collect()
    }

    /// Whether term `i` of [`Self::NAMES`] is estimated.
    pub fn has(&self, i: usize) -> bool {
        self.0 & (1 << i) != 0
    }

    /// The coefficients of `d` in [`Self::NAMES`] order.
    pub fn coefficients(d: &Distortion) -> [f64; 8] {
        [d.k1, d.k2, d.p1, d.p2, d.k3, d.k4, d.k5, d.k6]
    }

    /// The distortion with the estimated terms taken from `c` ([`Self::NAMES`] order) and the
    /// others zero.
    pub fn distortion(&self, c: &[f64]) -> Distortion {
        let t = |i: usize| if self.has(i) { c[i] } else { 0.0 };
        Distortion {
            k1: t(0),
            k2: t(1),
            p1: t(2),
            p2: t(3),
            k3: t(4),
            k4: t(5),
            k5: t(6),
            k6: t(7),
        }
    }
}

/// A calibrated sensor: intrinsics, distortion, the distortion terms a calibration estimates,
/// and image size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    /// Intrinsics.
    pub k: Intrinsics,
    /// Distortion.
    pub dist: Distortion,
    /// The distortion terms a calibration of this sensor estimates.
    pub model: DistortionTerms,
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
}

impl Sensor {
    /// Projects a point given in the sensor frame (z forward); `None` behind the sensor.
    pub fn project(&self, p: DVec3) -> Option<DVec2> {
        if p.z <= 0.0 {
            return None;
        }
        let d = self.dist.apply(DVec2::new(p.x / p.z, p.y / p.z));
        Some(DVec2::new(
            self.k.fx * d.x + self.k.cx,
            self.k.fy * d.y + self.k.cy,
        ))
    }

    /// Projects a point of frame w with the pose `sensor_T_w`.
    pub fn project_from(&self, sensor_t_w: &DAffine3, p: DVec3) -> Option<DVec2> {
        self.project(sensor_t_w.transform_point3(p))
    }

    /// The normalised, undistorted ray coordinates (x/z, y/z) of a pixel.
    pub fn normalised(&self, px: DVec2) -> DVec2 {
        self.dist.remove(DVec2::new(
            (px.x - self.k.cx) / self.k.fx,
            (px.y - self.k.cy) / self.k.fy,
        ))
    }

    /// Where the radial distortion folds over inside the image, if it does: the undistorted
    /// radius (normalised) at which `r f(r)`, the distorted radius, stops increasing, or the
    /// rational model's denominator reaches zero, before `r f(r)` reaches the image's farthest
    /// corner. Beyond a fold, part of the image is the image of no point and the inverse
    /// ([`Distortion::remove`]) has no solution. The decentring terms are left out (their
    /// effect is two orders below the radial one in lab optics). Scanned in steps of 1e-3 up
    /// to r = 10 (84 degrees off axis); a model still increasing there is accepted.
    pub fn distortion_fold(&self) -> Option<f64> {
        let (w, h) = (self.width as f64, self.height as f64);
        let reach = [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)]
            .iter()
            .map(|(u, v)| ((u - self.k.cx) / self.k.fx).hypot((v - self.k.cy) / self.k.fy))
            .fold(0.0, f64::max);
        let d = &self.dist;
        let (mut last, step) = (0.0, 1e-3);
        for i in 1..=10_000 {
            let r = i as f64 * step;
            let r2 = r * r;
            let den = 1.0 + r2 * (d.k4 + r2 * (d.k5 + r2 * d.k6));
            let rd = r * (1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3))) / den;
            if den <= 0.0 || rd <= last {
                return Some(r);
            }
            if rd >= reach {
                return None;
            }
            last = rd;
        }
        None
    }

    /// Whether a pixel lies in the image.
    pub fn in_image(&self, px: DVec2) -> bool {
        px.x >= 0.0 && px.y >= 0.0 && px.x < self.width as f64 && px.y < self.height as f64
    }
}

//! Sensor model of section 3: pinhole intrinsics K (eq. 3) with radial-tangential distortion
//! (Brown-Conrady, as OpenCV: k1, k2, k3 radial, p1, p2 tangential), and poses `a_T_b` (eq. 4)
//! as rigid transforms mapping coordinates in frame b to frame a.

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

/// Radial-tangential distortion coefficients.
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
}

impl Distortion {
    /// Distorts normalised coordinates.
    pub fn apply(&self, p: DVec2) -> DVec2 {
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        DVec2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// Inverts [`Self::apply`] by fixed-point iteration (converges for the mild distortion of
    /// lab optics; 20 iterations reach ~1e-12 for |k1| r^2 < 0.3).
    pub fn remove(&self, d: DVec2) -> DVec2 {
        let mut p = d;
        for _ in 0..20 {
            let e = self.apply(p) - d;
            p -= e;
        }
        p
    }
}

/// A calibrated sensor: intrinsics, distortion and image size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    /// Intrinsics.
    pub k: Intrinsics,
    /// Distortion.
    pub dist: Distortion,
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

    /// Whether a pixel lies in the image.
    pub fn in_image(&self, px: DVec2) -> bool {
        px.x >= 0.0 && px.y >= 0.0 && px.x < self.width as f64 && px.y < self.height as f64
    }
}

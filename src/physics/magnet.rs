//! Permanent cuboid magnets with a pose, and the actuator that holds several of them.

use glam::{DMat3, DQuat, DVec3};

use super::constants::MU0;
use super::cuboid::{region, Region};
use super::far_field_f64::cuboid_field_reference_local;
use super::sample::FieldSample;

/// A homogeneously magnetized cuboid, in magpylib's conventions (docs/conventions.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CuboidMagnet {
    /// Full edge lengths along the magnet's local x, y, z, m.
    pub dimension: DVec3,
    /// Polarization J = mu0 M in the magnet's local frame, tesla.
    pub polarization: DVec3,
    /// Centre in the parent (actuator) frame, m.
    pub position: DVec3,
    /// Rotation local -> parent, unit quaternion.
    pub orientation: DQuat,
}

impl CuboidMagnet {
    /// A magnet with its edges along the parent axes.
    pub fn axis_aligned(dimension: DVec3, polarization: DVec3, position: DVec3) -> Self {
        Self {
            dimension,
            polarization,
            position,
            orientation: DQuat::IDENTITY,
        }
    }

    /// The parent-frame point `p` in the magnet's local frame.
    pub fn to_local(&self, p: DVec3) -> DVec3 {
        self.orientation.inverse() * (p - self.position)
    }

    /// The distance from the parent-frame point `p` to the magnet's surface, m (0 inside):
    /// a robot of radius r centred at `p` touches the magnet when it is below r.
    pub fn distance_to(&self, p: DVec3) -> f64 {
        let q = self.to_local(p);
        (q.abs() - 0.5 * self.dimension).max(DVec3::ZERO).length()
    }

    /// B and its Jacobian at parent-frame point `p`: the closed form near the magnet (see
    /// [`super::cuboid::cuboid_field_local`] for singular points), a dipole sum far from it
    /// ([`cuboid_field_reference_local`]: the closed form's cancellation error would grow
    /// like the cube of the distance).
    pub fn field(&self, p: DVec3) -> FieldSample {
        let local =
            cuboid_field_reference_local(self.dimension, self.polarization, self.to_local(p));
        local.rotated(DMat3::from_quat(self.orientation))
    }

    /// Distance from parent-frame point `p` to the magnet (0 inside), m.
    pub fn distance(&self, p: DVec3) -> f64 {
        (self.to_local(p).abs() - 0.5 * self.dimension)
            .max(DVec3::ZERO)
            .length()
    }

    /// Whether `p` lies inside the magnet or on its surface.
    pub fn contains(&self, p: DVec3) -> bool {
        region(self.to_local(p), 0.5 * self.dimension) != Region::Outside
    }

    /// Volume, m^3.
    pub fn volume(&self) -> f64 {
        self.dimension.x * self.dimension.y * self.dimension.z
    }

    /// Magnetic moment m = J V / mu0 in the parent frame, A m^2.
    pub fn moment(&self) -> DVec3 {
        self.orientation * self.polarization * (self.volume() / MU0)
    }

    /// The largest edge length, m: the "magnet size" in which distances are measured.
    pub fn size(&self) -> f64 {
        self.dimension.max_element()
    }

    /// Whether two magnets' volumes intersect (separating-axis test for oriented boxes;
    /// touching faces do not count).
    pub fn overlaps(&self, other: &CuboidMagnet) -> bool {
        let ra = DMat3::from_quat(self.orientation);
        let rb = DMat3::from_quat(other.orientation);
        let (ha, hb) = (0.5 * self.dimension, 0.5 * other.dimension);
        let axes_a = [ra.x_axis, ra.y_axis, ra.z_axis];
        let axes_b = [rb.x_axis, rb.y_axis, rb.z_axis];
        let t = other.position - self.position;
        let scale = self.size().max(other.size());
        let separated = |axis: DVec3| -> bool {
            let len = axis.length();
            if len < 1e-12 {
                return false; // parallel edges: not a valid axis
            }
            let n = axis / len;
            let pa = ha.x * axes_a[0].dot(n).abs()
                + ha.y * axes_a[1].dot(n).abs()
                + ha.z * axes_a[2].dot(n).abs();
            let pb = hb.x * axes_b[0].dot(n).abs()
                + hb.y * axes_b[1].dot(n).abs()
                + hb.z * axes_b[2].dot(n).abs();
            t.dot(n).abs() >= pa + pb - 1e-12 * scale
        };
        let mut candidates: Vec<DVec3> = Vec::with_capacity(15);
        candidates.extend_from_slice(&axes_a);
        candidates.extend_from_slice(&axes_b);
        for a in axes_a {
            for b in axes_b {
                candidates.push(a.cross(b));
            }
        }
        !candidates.into_iter().any(separated)
    }
}

/// A rigid set of magnets: the four-magnet actuator of the paper (section 2, Fig. 2), or any
/// other arrangement. Positions and orientations are in the actuator frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Actuator {
    /// The magnets, in the actuator frame.
    pub magnets: Vec<CuboidMagnet>,
}

impl Actuator {
    /// B and its Jacobian at `p` (actuator frame), by superposition over all magnets.
    pub fn field(&self, p: DVec3) -> FieldSample {
        self.magnets
            .iter()
            .fold(FieldSample::ZERO, |acc, m| acc + m.field(p))
    }

    /// B only, tesla.
    pub fn b(&self, p: DVec3) -> DVec3 {
        self.field(p).b
    }

    /// Whether `p` is inside (or on the surface of) any magnet.
    pub fn contains(&self, p: DVec3) -> bool {
        self.magnets.iter().any(|m| m.contains(p))
    }

    /// Whether `p` lies exactly on an edge or corner of a magnet (where the field is singular).
    pub fn on_edge(&self, p: DVec3) -> bool {
        self.magnets
            .iter()
            .any(|m| region(m.to_local(p), 0.5 * m.dimension) == Region::Edge)
    }

    /// Index pairs of magnets whose volumes intersect.
    pub fn overlapping_pairs(&self) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for i in 0..self.magnets.len() {
            for j in i + 1..self.magnets.len() {
                if self.magnets[i].overlaps(&self.magnets[j]) {
                    out.push((i, j));
                }
            }
        }
        out
    }
}

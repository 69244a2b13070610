//! Sampling grids: rectangles of a plane, in physical units.

use glam::DVec3;

use crate::analysis::Plane;

/// A `nu x nv` grid over the rectangle `u_range x v_range` of a plane. Samples sit at pixel
/// centres, `u = u0 + (i + 1/2) (u1 - u0) / nu`, so that a grid maps one-to-one onto image
/// pixels and never lands on the rectangle's border.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneGrid {
    /// The plane.
    pub plane: Plane,
    /// Range of the first in-plane coordinate, m.
    pub u_range: [f64; 2],
    /// Range of the second in-plane coordinate, m.
    pub v_range: [f64; 2],
    /// Samples along u.
    pub nu: usize,
    /// Samples along v.
    pub nv: usize,
}

impl PlaneGrid {
    /// A grid over the xz-plane y = 0 (u along x, v along z; the workspace plane of the
    /// paper's Fig. 2-4).
    pub fn xz(u_range: [f64; 2], v_range: [f64; 2], nu: usize, nv: usize) -> Self {
        Self {
            plane: Plane::xz(0.0),
            u_range,
            v_range,
            nu,
            nv,
        }
    }

    /// In-plane coordinates of sample (i, j).
    pub fn coords(&self, i: usize, j: usize) -> [f64; 2] {
        self.coords_at(i as f64, j as f64)
    }

    /// In-plane coordinates at fractional (or negative) sample indices: sample (i, j) is
    /// the centre of pixel (i, j), and the indices go on past the grid in steps of a pixel.
    pub fn coords_at(&self, i: f64, j: f64) -> [f64; 2] {
        let du = (self.u_range[1] - self.u_range[0]) / self.nu as f64;
        let dv = (self.v_range[1] - self.v_range[0]) / self.nv as f64;
        [
            self.u_range[0] + (i + 0.5) * du,
            self.v_range[0] + (j + 0.5) * dv,
        ]
    }

    /// The pixel-centre coordinates along each axis: `nu` values of u, `nv` of v (the axes of
    /// a map's arrays and figures).
    pub fn axes(&self) -> (Vec<f64>, Vec<f64>) {
        (
            (0..self.nu).map(|i| self.coords(i, 0)[0]).collect(),
            (0..self.nv).map(|j| self.coords(0, j)[1]).collect(),
        )
    }

    /// Position of sample (i, j) in the actuator frame.
    pub fn point(&self, i: usize, j: usize) -> DVec3 {
        let [s, t] = self.coords(i, j);
        self.plane.point(s, t)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.nu * self.nv
    }

    /// Whether the grid has no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// All sample positions, row by row (i fastest).
    pub fn points(&self) -> Vec<DVec3> {
        (0..self.nv)
            .flat_map(|j| (0..self.nu).map(move |i| (i, j)))
            .map(|(i, j)| self.point(i, j))
            .collect()
    }
}

/// A box sampled as a stack of xy-slices (`field --box`, one EXR layer per slice): slice `k`
/// is the xy-plane at `z[k]` over the box's x and y ranges, and the slices' z values sit at
/// pixel centres of the z range as the in-plane samples do. Points run slice by slice, each
/// slice row by row (x fastest): the order a box map evaluates them in.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxGrid {
    /// Slice 0 (every slice is this grid at another z).
    pub slice0: PlaneGrid,
    /// The z of every slice, m.
    pub z: Vec<f64>,
}

impl BoxGrid {
    /// `nx x ny x nz` samples over `[x0, x1] x [y0, y1] x [z0, z1]` (m), at pixel centres.
    pub fn new(x_range: [f64; 2], y_range: [f64; 2], z_range: [f64; 2], n: [usize; 3]) -> Self {
        let z = (0..n[2])
            .map(|k| z_range[0] + (k as f64 + 0.5) * (z_range[1] - z_range[0]) / n[2] as f64)
            .collect::<Vec<f64>>();
        let slice0 = PlaneGrid {
            plane: Plane {
                origin: DVec3::new(0.0, 0.0, z.first().copied().unwrap_or(z_range[0])),
                u: DVec3::X,
                v: DVec3::Y,
            },
            u_range: x_range,
            v_range: y_range,
            nu: n[0],
            nv: n[1],
        };
        Self { slice0, z }
    }

    /// Slice `k`: the xy-plane at `z[k]`.
    pub fn slice(&self, k: usize) -> PlaneGrid {
        let mut g = self.slice0;
        g.plane.origin.z = self.z[k];
        g
    }

    /// Number of samples (over all slices).
    pub fn len(&self) -> usize {
        self.slice0.len() * self.z.len()
    }

    /// Whether the box has no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Points `start .. start + n` of the box in its order (slice, then row, then x), into
    /// `out` (cleared first): a chunk of a box too large to hold at once.
    pub fn points_into(&self, start: usize, n: usize, out: &mut Vec<DVec3>) {
        let (nu, per_slice) = (self.slice0.nu, self.slice0.len());
        out.clear();
        out.extend((start..(start + n).min(self.len())).map(|p| {
            let (k, in_slice) = (p / per_slice, p % per_slice);
            self.slice(k).point(in_slice % nu, in_slice / nu)
        }));
    }
}

/// The benchmark grid: the default actuator's workspace plane y = 0, x in [-3, 3] cm,
/// z in [2, 10] cm, `nu x nv` samples (used by `magswarm bench field` and the criterion benches,
/// so that their numbers describe the same points).
pub fn bench_plane(nu: usize, nv: usize) -> PlaneGrid {
    PlaneGrid::xz([-0.03, 0.03], [0.02, 0.10], nu, nv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_is_its_slices_in_order() {
        let b = BoxGrid::new([-0.01, 0.01], [0.0, 0.02], [0.03, 0.07], [3, 2, 4]);
        assert_eq!(b.len(), 24);
        // Pixel centres of z: 4 slices of 1 cm from 3 cm.
        for (z, expect) in b.z.iter().zip([0.035, 0.045, 0.055, 0.065]) {
            assert!((z - expect).abs() < 1e-15, "{:?}", b.z);
        }
        let mut all = Vec::new();
        b.points_into(0, b.len(), &mut all);
        let by_slice: Vec<DVec3> = (0..4).flat_map(|k| b.slice(k).points()).collect();
        assert_eq!(all, by_slice);
        // Any chunk is the same points, and a chunk past the end stops at the last one.
        let mut part = vec![DVec3::ZERO; 3];
        b.points_into(5, 7, &mut part);
        assert_eq!(part, all[5..12]);
        b.points_into(20, 10, &mut part);
        assert_eq!(part, all[20..]);
        assert!(
            (all[7] - DVec3::new(0.0, 0.005, 0.045)).length() < 1e-15,
            "{}",
            all[7]
        );
    }

    #[test]
    fn axes_are_the_pixel_centres() {
        let g = bench_plane(4, 2);
        let (u, v) = g.axes();
        // Half a pixel in from each edge: 6 cm / 4 and 8 cm / 2 pixels.
        let expect_u = [-0.0225, -0.0075, 0.0075, 0.0225];
        for (a, b) in u.iter().zip(expect_u) {
            assert!((a - b).abs() < 1e-15, "{u:?}");
        }
        assert_eq!(u.len(), 4);
        assert!(
            (v[0] - 0.04).abs() < 1e-15 && (v[1] - 0.08).abs() < 1e-15,
            "{v:?}"
        );
        assert_eq!(g.point(3, 1), g.plane.point(u[3], v[1]));
    }
}

//! Convergence basins: one robot per cell of a grid over the workspace, and what became of
//! each: converged or not, when, where it ended; the fraction of the workspace that converges
//! and the largest disc around the convergence point that converges whole. The run itself is
//! any swarm engine's (`engine::simulate`); this module places the robots and reads the result.

use glam::DVec3;

use super::model::Workspace;
use super::run::to_actuator;
use super::starts::start_problem;
use super::step::RobotState;
use crate::grid::PlaneGrid;
use crate::physics::Actuator;

/// A grid of `n` samples along the longer side of the workspace's bounding rectangle (plane
/// coordinates, pixel centres).
pub fn workspace_grid(ws: &Workspace, n: usize) -> PlaneGrid {
    let [hu, hv] = ws.boundary.half_extent();
    let (nu, nv) = if hu >= hv {
        (n, ((n as f64) * hv / hu).round().max(2.0) as usize)
    } else {
        (((n as f64) * hu / hv).round().max(2.0) as usize, n)
    };
    PlaneGrid {
        plane: ws.plane,
        u_range: [-hu, hu],
        v_range: [-hv, hv],
        nu,
        nv,
    }
}

/// The cells of a basin grid that are valid starts for a robot of `radius`, and the starts.
#[derive(Debug, Clone)]
pub struct BasinCells {
    /// The grid over the workspace's bounding rectangle (plane coordinates, cell centres).
    pub grid: PlaneGrid,
    /// Index `j * nu + i` of every valid cell, in start order.
    pub cells: Vec<usize>,
    /// The start of each valid cell (its centre, actuator frame).
    pub starts: Vec<DVec3>,
}

impl BasinCells {
    /// The `nu x nv` cells of `ws` whose centre is a valid start ([`start_problem`]).
    pub fn new(ws: &Workspace, actuator: &Actuator, radius: f64, nu: usize, nv: usize) -> Self {
        let mut grid = workspace_grid(ws, 2);
        grid.nu = nu;
        grid.nv = nv;
        let mut cells = Vec::new();
        let mut starts = Vec::new();
        for j in 0..nv {
            for i in 0..nu {
                let [u, v] = grid.coords(i, j);
                let p = ws.from_plane(DVec3::new(u, v, 0.0));
                if start_problem(p, radius, ws, actuator).is_none() {
                    cells.push(j * nu + i);
                    starts.push(p);
                }
            }
        }
        Self {
            grid,
            cells,
            starts,
        }
    }

    /// The area of one cell, m^2.
    pub fn cell_area(&self) -> f64 {
        let g = &self.grid;
        (g.u_range[1] - g.u_range[0]) / g.nu as f64 * (g.v_range[1] - g.v_range[0]) / g.nv as f64
    }
}

/// What became of every cell.
#[derive(Debug, Clone)]
pub struct BasinOutcome {
    /// Per cell (`j * nu + i`): converged (0/1), t_converge (s), final x, y, z (m); NaN for
    /// cells outside the workspace and for times of robots that never converged.
    pub data: Vec<[f32; 5]>,
    /// Per cell: the time to converge (s), NaN where none (or no robot).
    pub t_converge: Vec<f64>,
    /// Valid cells.
    pub valid: usize,
    /// Cells whose robot converged.
    pub converged: usize,
    /// The largest disc around the convergence point (plane coordinates `cp_uv`) inside
    /// which every valid cell converged: the distance to the nearest valid cell centre that
    /// did not; infinite when every cell converged; `None` without a convergence point.
    pub disc_radius: Option<f64>,
}

impl BasinOutcome {
    /// Reads the final states (one per valid cell, in the cells' order).
    pub fn of(
        cells: &BasinCells,
        ws: &Workspace,
        last: &[RobotState],
        cp_uv: Option<[f64; 2]>,
    ) -> Self {
        let g = &cells.grid;
        let nan = f32::NAN;
        let mut data = vec![[nan; 5]; g.nu * g.nv];
        let mut t_converge = vec![f64::NAN; g.nu * g.nv];
        let mut failed = Vec::new();
        for (k, s) in cells.cells.iter().zip(last) {
            let (p, _) = to_actuator(ws, s);
            let conv = s.t_enter >= 0.0;
            data[*k] = [
                conv as u8 as f32,
                if conv { s.t_enter as f32 } else { nan },
                p.x as f32,
                p.y as f32,
                p.z as f32,
            ];
            if conv {
                t_converge[*k] = s.t_enter;
            } else {
                failed.push(*k);
            }
        }
        let converged = t_converge.iter().filter(|t| t.is_finite()).count();
        let disc_radius = cp_uv.map(|c| {
            failed
                .iter()
                .map(|k| {
                    let [u, v] = g.coords(k % g.nu, k / g.nu);
                    (u - c[0]).hypot(v - c[1])
                })
                .fold(f64::INFINITY, f64::min)
        });
        Self {
            data,
            t_converge,
            valid: cells.cells.len(),
            converged,
            disc_radius,
        }
    }

    /// Whether every valid cell converged.
    pub fn whole(&self) -> bool {
        self.converged == self.valid
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;

    #[test]
    fn cells_outcomes_and_the_converging_disc() {
        let scene = Scene::default_scene();
        let spec = scene.swarm.as_ref().unwrap();
        let ws = &spec.workspace;
        let cells = BasinCells::new(ws, &scene.actuator, 250e-6, 9, 6);
        // The 3 x 2 cm rectangle with a 250 um robot: every cell centre of a 9 x 6 grid is a
        // valid start (the outermost centres lie 1/12 of a side inside the boundary).
        assert_eq!(cells.cells.len(), 54);
        let area = cells.cell_area() * 54.0;
        let [hu, hv] = ws.boundary.half_extent();
        assert!((area - 4.0 * hu * hv).abs() < 1e-15);
        // Robots that "converged" at t = index, except two known cells.
        let fail = [8usize, 30]; // (8, 0) and (3, 3)
        let last: Vec<RobotState> = cells
            .starts
            .iter()
            .enumerate()
            .map(|(k, p)| RobotState {
                q: ws.to_plane(*p),
                vel: DVec3::ZERO,
                t_enter: if fail.contains(&k) { -1.0 } else { k as f64 },
            })
            .collect();
        let cp = [0.0, 0.0];
        let out = BasinOutcome::of(&cells, ws, &last, Some(cp));
        assert_eq!((out.valid, out.converged), (54, 52));
        assert!(!out.whole());
        // The nearest failed cell centre to the origin is (3, 3).
        let [u, v] = cells.grid.coords(3, 3);
        assert_eq!(out.disc_radius, Some(u.hypot(v)));
        assert!(out.t_converge[30].is_nan() && out.t_converge[31] == 31.0);
        assert_eq!(out.data[8][0], 0.0);
        assert_eq!(out.data[9][0], 1.0);
        // The final position is the start (the robots did not move), in the actuator frame.
        let p = cells.starts[9];
        assert!((out.data[9][2] as f64 - p.x).abs() < 1e-7);
        let none = BasinOutcome::of(&cells, ws, &last, None);
        assert_eq!(none.disc_radius, None);
    }
}

//! Analysis of fields: convergence points (later basins and design sweeps).

pub mod convergence;
pub mod plane;

pub use convergence::{
    find_convergence_points, refine_convergence_point, refine_grid_maxima, refine_scan,
    scan_points, ConvergencePoint,
};
pub use plane::Plane;

//! Steering (the paper's section 4 and experiments 5.2, Fig. 15-19): the actuator on the
//! robot arm moves the convergence point along a planned path, open loop (the time on each
//! goal predicted from eq. 20) or closed loop on the microscopes' view of the robot, through
//! the chain of frames of eq. 12-16, with perturbation magnets and a moving workspace.
//! docs/steering.md.

pub mod budget;
pub mod drift;
pub mod ensemble;
pub mod figure;
pub mod figure_error;
pub mod files;
pub mod frames;
pub mod gpu;
pub mod motion;
pub mod path;
pub mod run;
pub mod schedule;
pub mod spec;
pub mod stats;
pub mod track;
pub mod world;

pub use run::{SteerError, SteerSetup};

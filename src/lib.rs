//! magswarm: a headless simulator of permanent-magnet actuators and the magnetic microrobot
//! swarms they steer, after Zarrouk, Belharet & Tahri (2019), *Vision-based magnetic actuator
//! positioning for wireless control of microrobots*.
//!
//! Data flows one way: [`scene`] -> [`physics`] parameters -> field evaluation -> [`analysis`]
//! -> [`output`]. The physics and scene modules are plain f64 Rust, free of GPU types; they are
//! the reference that every faster path is tested against. SI units everywhere; magnets follow
//! magpylib's conventions.

#![warn(missing_docs)]

pub mod analysis;
pub mod eval;
pub mod fieldmap;
pub mod figures;
pub mod gpu;
pub mod grid;
pub mod io;
pub mod output;
pub mod physics;
pub mod rng;
pub mod scene;
pub mod swarm;
pub mod swarm_sim;
pub mod vision;

//! magswarm: a headless simulator of permanent-magnet actuators and the magnetic microrobot
//! swarms they steer, after Zarrouk, Belharet & Tahri (2019), *Vision-based magnetic actuator
//! positioning for wireless control of microrobots*.
//!
//! Data flows one way: [`scene`] -> [`physics`] parameters -> field evaluation -> [`analysis`]
//! -> [`output`]. [`engine`] is the one place that chooses between the f64 CPU path and the
//! float32 GPU kernels ([`gpu`]) for field evaluation and swarm runs. The physics and scene modules are plain f64 Rust, free of GPU types; they are
//! the reference that every faster path is tested against. SI units everywhere; magnets follow
//! magpylib's conventions.

#![warn(missing_docs)]

pub mod analysis;
pub mod choice;
pub mod engine;
pub mod eval;
pub mod fieldmap;
pub mod figures;
pub mod gpu;
pub mod grid;
pub mod io;
pub mod output;
pub mod physics;
pub mod plot;
pub mod rng;
pub mod scene;
pub mod steer;
pub mod swarm;
pub mod sweep;
pub mod vision;

// What a user of the crate reaches for first: the scene and its magnets, the field sample,
// the engines and the swarm run.
pub use engine::{simulate, Backend, Engine, Evaluator, FieldEngine, SwarmEngine, SwarmEngines};
pub use gpu::{GpuContext, GpuError};
pub use physics::{Actuator, CuboidMagnet, FieldSample, MagnetizationModel};
pub use scene::Scene;
pub use swarm::run::SwarmSetup;

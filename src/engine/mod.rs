//! The engine layer: the one place that says "CPU or GPU".
//!
//! - [`backend`]: the `--backend auto|gpu|cpu` choice and the [`Engine`] it resolves to (an open
//!   device or the f64 CPU path); the auto policy lives here, and so does every note it makes.
//! - [`field`]: B and the Jacobian at point sets and over grids on either engine
//!   ([`FieldEngine`], [`Evaluator`]).
//! - [`pipeline_cache`]: the devices' pipeline cache on disk, attached when a device opens.
//! - [`swarm`]: swarm runs on either engine ([`SwarmEngines`], [`SwarmEngine`], [`simulate`]),
//!   with the small-swarm rule and the fallback to the CPU path when a device refuses a job.
//! - [`steer`]: the engine of a steering ensemble ([`steer_engine`]), with the worlds from which
//!   `auto` takes a GPU.
//!
//! Functions take an [`Engine`] (or a device inside it); nothing here opens a device behind
//! the caller's back except [`Engine::resolve`], which is what it is for. Notes for the user
//! (a fallback, a policy choice) are returned, never printed: the CLI prints them.

pub mod backend;
pub mod bench;
pub mod field;
pub mod float32;
pub mod pipeline_cache;
pub mod steer;
pub mod swarm;

pub use crate::gpu::field::PlanGoal;
pub use backend::{choose_device, Backend, Engine};
pub use field::{ChunkField, Evaluator, FieldEngine, Wanted};
pub use steer::{steer_engine, SteerEngine};
pub use swarm::{run_basin, run_basins, simulate, BasinJob, BasinRun, SwarmEngine, SwarmEngines};

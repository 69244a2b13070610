//! Swarm dynamics (the paper's section 2.2, eq. 17-20): robots in a viscous fluid, pulled by
//! the actuator's field towards the convergence point, confined to a workspace. Plain f64:
//! the model, one step of the integrator (the twin of shaders/swarm.wgsl), the CPU engine, the
//! Dormand-Prince reference and the counter-based noise.

pub mod basin;
pub mod batch;
pub mod field_tiles;
pub mod model;
pub mod noise;
pub mod reference;
pub mod run;
pub mod starts;
pub mod step;

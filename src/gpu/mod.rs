//! The GPU path: wgpu device, WGSL kernels in `shaders/` and one driver per kernel, named alike.
//! It knows nothing of files; the CLI moves data in and out.

pub mod bindings;
pub mod derive;
pub mod device;
pub mod error;
pub mod field;
pub mod field_plan;
pub mod kernel;
pub mod layout;
pub mod pipeline;
pub mod readback;
pub mod shaders;
pub mod shared;
pub mod swarm;
pub mod swarm_pipeline;
pub mod swarm_plan;
pub mod swarm_profile;
pub mod tile_copy;

pub use device::{instance_from_env, list_adapters, AdapterSummary, CacheSeed, GpuContext};
pub use error::GpuError;
pub use field::{eval_points_gpu, FieldPipeline};

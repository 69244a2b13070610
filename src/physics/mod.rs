//! The f64 physics reference: plain Rust, no GPU types. Every other path is tested against it.

pub mod constants;
pub mod cuboid;
pub mod dipole;
pub mod far_field;
pub mod far_field_f64;
pub mod force;
pub mod interp;
pub mod magnet;
pub mod sample;

pub use constants::MU0;
pub use force::{force, MagnetizationModel};
pub use magnet::{Actuator, CuboidMagnet};
pub use sample::FieldSample;

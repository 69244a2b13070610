//! Everything that writes files: atomic writes, CSV tables (later EXR, PNG, manifests).

pub mod atomic;
pub mod budget;
pub mod checkpoint;
pub mod cleanup;
pub mod exr_map;
pub mod exr_zip;
pub mod field_csv;
pub mod lock;
pub mod staged;
pub mod swarm_files;
pub mod zip_repeats;

pub use atomic::{destination, ensure_not_an_input, write_atomic, Destination, OutputError};

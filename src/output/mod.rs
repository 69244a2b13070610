//! Everything that writes files: atomic writes, CSV tables (later EXR, PNG, manifests).

pub mod atomic;
pub mod field_csv;

pub use atomic::{write_atomic, OutputError};

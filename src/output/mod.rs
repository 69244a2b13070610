//! Everything that writes files: atomic writes, CSV tables (later EXR, PNG, manifests).

pub mod atomic;
pub mod canvas;
pub mod exr_map;
pub mod field_csv;
pub mod heatmap;
pub mod staged;

pub use atomic::{write_atomic, OutputError};

//! Input files other than scenes.

pub mod points_csv;

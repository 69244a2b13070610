//! Input files: the TOML reader every input file goes through (scenes, rigs, calibrations,
//! design spaces) and the points CSV of `eval`.

pub mod points_csv;
pub mod toml_input;

//! TOML input with errors that name the key the user must change: the path-tracking reader
//! ([`reader`]), the typed error ([`SceneError`], named for the scene files it was first
//! written for and used by every input file), and the orientations that scenes and rig files
//! share ([`orientation`]). It sits below the modules that read files (`scene`, `vision`,
//! `sweep`), so that none of them needs another's reader.

mod error;
pub mod orientation;
pub mod reader;

pub use error::SceneError;

/// Parses TOML text into a table; syntax errors carry `origin`, line and column.
pub fn parse_toml(text: &str, origin: &str) -> Result<toml::Table, SceneError> {
    text.parse()
        .map_err(|e: toml::de::Error| SceneError::Syntax {
            origin: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })
}

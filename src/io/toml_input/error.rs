//! Typed errors of scene loading. Every message names the key path the user must change.

use thiserror::Error;

/// Why a scene could not be loaded.
#[derive(Debug, Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("cannot read scene file `{path}`: {source}")]
    Io {
        /// The path given.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The text is not valid TOML (the message carries line and column).
    #[error("scene `{origin}` is not valid TOML: {message}")]
    Syntax {
        /// File name or `<embedded default>`.
        origin: String,
        /// The parser's message.
        message: String,
    },
    /// A key is missing, unknown, of the wrong type or out of range.
    #[error("scene key `{key}`: {message}")]
    Invalid {
        /// Dotted key path, with array indices, e.g. `actuator.magnet[2].dimension[0]`.
        key: String,
        /// What is wrong and what is expected.
        message: String,
    },
}

impl SceneError {
    /// An invalid-value error at `key`.
    pub fn invalid(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Invalid {
            key: key.into(),
            message: message.into(),
        }
    }

    /// The key path, for `Invalid` errors.
    pub fn key(&self) -> Option<&str> {
        match self {
            Self::Invalid { key, .. } => Some(key),
            _ => None,
        }
    }
}

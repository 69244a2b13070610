//! Typed errors of design sweeps. Every message names what the user must change: the design
//! file's key, the scene key a parameter binds, the flag, or the output folder.

use thiserror::Error;

use crate::output::OutputError;
use crate::scene::SceneError;

/// Why a sweep (or a merge of sweeps) could not run.
#[derive(Debug, Error)]
pub enum SweepError {
    /// The design file is unreadable, not TOML, or has a bad key or value. Not an error
    /// source: its text is part of this message (a chain would print it twice), with the
    /// design file's keys called design keys.
    #[error("design file `{origin}`: {}", design_text(.error))]
    Design {
        /// The design file's path.
        origin: String,
        /// What is wrong, with the design file's key path (read by the scene reader).
        error: SceneError,
    },
    /// A parameter binds a scene key that the base scene lacks or that is not a number.
    #[error("design file `{origin}`: `{key}`: {message}")]
    Binding {
        /// The design file's path.
        origin: String,
        /// The design file's key path of the binding, e.g. `parameter[0].bind[1].key`.
        key: String,
        /// What is wrong with the scene key path it names.
        message: String,
    },
    /// The base scene lacks what the sweep's metrics need.
    #[error("scene `{origin}`: {message}")]
    Scene {
        /// The scene's origin.
        origin: String,
        /// What is missing.
        message: String,
    },
    /// A command-line value is out of range.
    #[error("{flag}: {message}")]
    Flag {
        /// The flag, e.g. `--shard`.
        flag: String,
        /// What is wrong and what is expected.
        message: String,
    },
    /// An output folder holds another sweep, or shards to merge disagree.
    #[error("{path}: {message}")]
    Folder {
        /// The folder.
        path: String,
        /// What differs and what to do.
        message: String,
    },
    /// A file could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// Another run writes the folder.
    #[error(transparent)]
    Locked(#[from] crate::output::lock::LockError),
    /// A file could not be read.
    #[error("cannot read `{path}`: {message}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
    /// The engine failed while evaluating a design.
    #[error("design {design}: {message}")]
    Engine {
        /// The design's index.
        design: usize,
        /// The engine's message.
        message: String,
    },
}

/// A scene reader's error about a design file, in a design file's words.
fn design_text(e: &SceneError) -> String {
    match e {
        SceneError::Invalid { key, message } => format!("design key `{key}`: {message}"),
        SceneError::Syntax { message, .. } => format!("not valid TOML: {message}"),
        SceneError::Io { source, .. } => format!("cannot be read: {source}"),
    }
}

impl SweepError {
    /// A command-line error.
    pub fn flag(flag: &str, message: impl Into<String>) -> Self {
        Self::Flag {
            flag: flag.to_string(),
            message: message.into(),
        }
    }

    /// An output-folder error.
    pub fn folder(path: &std::path::Path, message: impl Into<String>) -> Self {
        Self::Folder {
            path: path.display().to_string(),
            message: message.into(),
        }
    }
}

//! Atomic file output: a failed run leaves no half-written file.
//!
//! Data goes to a hidden temporary file beside the target, is flushed and synced, and is then
//! renamed over the target (atomic on POSIX file systems). On any error the temporary file is
//! removed and the target is left as it was.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use thiserror::Error;

/// Why an output file could not be written.
#[derive(Debug, Error)]
pub enum OutputError {
    /// The folder that should hold the file does not exist.
    #[error("cannot write `{path}`: the folder `{dir}` does not exist")]
    MissingDir {
        /// Target path.
        path: String,
        /// Its parent folder.
        dir: String,
    },
    /// Any I/O failure while writing or renaming.
    #[error("cannot write `{path}`: {source}")]
    Io {
        /// Target path.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
}

fn temp_path(target: &Path) -> PathBuf {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    let tmp = format!(".{name}.tmp-{}", std::process::id());
    target.with_file_name(tmp)
}

/// Writes `target` atomically with the bytes produced by `fill`.
pub fn write_atomic<F>(target: &Path, fill: F) -> Result<(), OutputError>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let io_err = |source| OutputError::Io {
        path: target.display().to_string(),
        source,
    };
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(OutputError::MissingDir {
            path: target.display().to_string(),
            dir: dir.display().to_string(),
        });
    }
    let tmp = temp_path(target);
    let result = (|| {
        let file = File::create(&tmp)?;
        let mut w = BufWriter::new(file);
        fill(&mut w)?;
        w.flush()?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, target)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(io_err(e));
    }
    Ok(())
}

//! Atomic file output: a failed run leaves no half-written file, and nothing that is not a
//! regular file is ever replaced.
//!
//! A regular file (or a path that does not exist yet) is written to a hidden temporary file
//! beside it, flushed, synced and renamed over it (atomic on POSIX file systems); on any error
//! the temporary file is removed and the target is left as it was.
//!
//! Other targets are never renamed over (docs/output.md):
//! - a **symbolic link** is followed, and the file it points to is written atomically; the
//!   link stays a link;
//! - a **character device or FIFO** (`/dev/null`, `/dev/stdout`, a named pipe) is written in
//!   place, as a stream: replacing `/dev/null` with a regular file (as root) would break the
//!   whole machine, and a pipe's reader expects the bytes;
//! - a **block device, socket or folder** is refused with [`OutputError::NotAFile`].

use std::fs::{File, OpenOptions};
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
    /// The target exists and is something magswarm will not write to.
    #[error(
        "cannot write `{path}`: it is {kind}; name a regular file, a character device or a FIFO"
    )]
    NotAFile {
        /// Target path.
        path: String,
        /// What it is ("a folder", "a block device", ...).
        kind: &'static str,
    },
    /// The target is one of the run's own inputs.
    #[error(
        "refusing to write `{path}`: it is the input `{input}` of this run; choose another output"
    )]
    SameAsInput {
        /// Target path.
        path: String,
        /// The input it equals.
        input: String,
    },
    /// Any I/O failure while writing or renaming.
    #[error("cannot write `{path}`")]
    Io {
        /// Target path.
        path: String,
        /// The underlying error (printed by error chains: `{:#}` in the CLI).
        source: std::io::Error,
    },
}

/// Where the bytes of an output go, once links are followed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Destination {
    /// A regular file, or a path that does not exist yet: written atomically by rename.
    File(PathBuf),
    /// A character device or FIFO: written in place, as a stream.
    Stream(PathBuf),
}

impl Destination {
    /// The path the bytes go to.
    pub fn path(&self) -> &Path {
        match self {
            Self::File(p) | Self::Stream(p) => p,
        }
    }
}

/// Resolves `target`: follows symbolic links and classifies what is there. The kernel follows
/// the links first (so `/dev/stdout`, a link into `/proc/self/fd`, resolves to the terminal or
/// pipe); a dangling link is followed by hand (up to 40 links, as the kernel does) to the file
/// it would create.
pub fn destination(target: &Path) -> Result<Destination, OutputError> {
    use std::os::unix::fs::FileTypeExt;
    let io = |source| OutputError::Io {
        path: target.display().to_string(),
        source,
    };
    let not_a_file = |kind| OutputError::NotAFile {
        path: target.display().to_string(),
        kind,
    };
    match std::fs::metadata(target) {
        Ok(md) => {
            let ft = md.file_type();
            if ft.is_file() {
                std::fs::canonicalize(target)
                    .map(Destination::File)
                    .map_err(io)
            } else if ft.is_char_device() || ft.is_fifo() {
                Ok(Destination::Stream(target.to_path_buf()))
            } else if ft.is_dir() {
                Err(not_a_file("a folder"))
            } else if ft.is_block_device() {
                Err(not_a_file("a block device"))
            } else {
                Err(not_a_file("a socket or other special file"))
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // Nothing there, or a dangling link: the file the link chain ends in.
            let mut path = target.to_path_buf();
            for _ in 0..40 {
                match std::fs::read_link(&path) {
                    Ok(link) => {
                        path = match path.parent() {
                            Some(dir) if link.is_relative() => dir.join(link),
                            _ => link,
                        }
                    }
                    Err(_) => return Ok(Destination::File(path)),
                }
            }
            Err(io(std::io::Error::other(
                "too many levels of symbolic links",
            )))
        }
        Err(e) => Err(io(e)),
    }
}

/// Refuses an output that is the same file as one of `inputs` (same device and inode, so a
/// second name or a link to the input counts too). Inputs that do not exist are ignored.
pub fn ensure_not_an_input(target: &Path, inputs: &[&Path]) -> Result<(), OutputError> {
    use std::os::unix::fs::MetadataExt;
    let Ok(out) = std::fs::metadata(target) else {
        return Ok(());
    };
    for input in inputs {
        if let Ok(md) = std::fs::metadata(input) {
            if md.dev() == out.dev() && md.ino() == out.ino() {
                return Err(OutputError::SameAsInput {
                    path: target.display().to_string(),
                    input: input.display().to_string(),
                });
            }
        }
    }
    Ok(())
}

/// Whether writing `target` would replace an existing regular file (after following links).
pub fn replaces_a_file(target: &Path) -> bool {
    matches!(destination(target), Ok(Destination::File(p)) if p.exists())
}

fn temp_path(target: &Path) -> PathBuf {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    let tmp = format!(
        "{}{}",
        super::cleanup::temp_prefix(&name),
        std::process::id()
    );
    target.with_file_name(tmp)
}

/// Writes `target` with the bytes produced by `fill`: atomically for regular files, in place
/// for devices and FIFOs (see the module's documentation).
pub fn write_atomic<F>(target: &Path, fill: F) -> Result<(), OutputError>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let io_err = |source| OutputError::Io {
        path: target.display().to_string(),
        source,
    };
    let file_path = match destination(target)? {
        Destination::Stream(p) => {
            let file = OpenOptions::new().write(true).open(&p).map_err(io_err)?;
            let mut w = BufWriter::new(file);
            return fill(&mut w).and_then(|_| w.flush()).map_err(io_err);
        }
        Destination::File(p) => p,
    };
    let dir = match file_path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(OutputError::MissingDir {
            path: target.display().to_string(),
            dir: dir.display().to_string(),
        });
    }
    let tmp = temp_path(&file_path);
    if let Some(name) = file_path.file_name() {
        // Temporary copies of this output left by killed runs.
        super::cleanup::remove_stale(&dir, &super::cleanup::temp_prefix(&name.to_string_lossy()));
    }
    super::cleanup::register(&tmp);
    let result = (|| {
        let file = File::create(&tmp)?;
        let mut w = BufWriter::new(file);
        fill(&mut w)?;
        w.flush()?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, &file_path)
    })();
    super::cleanup::unregister(&tmp);
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(io_err(e));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::{symlink, FileTypeExt};

    #[test]
    fn a_symlink_is_followed_and_stays_a_link() {
        let d = tempfile::tempdir().unwrap();
        let real = d.path().join("real.csv");
        std::fs::write(&real, "old").unwrap();
        let link = d.path().join("link.csv");
        symlink("real.csv", &link).unwrap();
        write_atomic(&link, |w| w.write_all(b"new")).unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read_to_string(&real).unwrap(), "new");
        // A dangling link creates its target.
        let dangling = d.path().join("dangling.csv");
        symlink("made.csv", &dangling).unwrap();
        write_atomic(&dangling, |w| w.write_all(b"x")).unwrap();
        assert_eq!(
            std::fs::read_to_string(d.path().join("made.csv")).unwrap(),
            "x"
        );
    }

    #[test]
    fn a_fifo_and_a_device_are_written_in_place() {
        let d = tempfile::tempdir().unwrap();
        let fifo = d.path().join("pipe");
        assert!(std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success());
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read_to_string(fifo).unwrap())
        };
        write_atomic(&fifo, |w| w.write_all(b"through the pipe")).unwrap();
        assert_eq!(reader.join().unwrap(), "through the pipe");
        assert!(std::fs::symlink_metadata(&fifo)
            .unwrap()
            .file_type()
            .is_fifo());
        write_atomic(Path::new("/dev/null"), |w| w.write_all(b"gone")).unwrap();
        assert!(std::fs::symlink_metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device());
        assert_eq!(
            std::fs::read_dir(d.path()).unwrap().count(),
            1,
            "no temporary file left"
        );
    }

    #[test]
    fn folders_are_refused_and_inputs_protected() {
        let d = tempfile::tempdir().unwrap();
        let err = write_atomic(d.path(), |w| w.write_all(b"x")).unwrap_err();
        assert!(err.to_string().contains("a folder"), "{err}");
        let input = d.path().join("in.csv");
        std::fs::write(&input, "x,y,z\n").unwrap();
        let alias = d.path().join("alias.csv");
        std::fs::hard_link(&input, &alias).unwrap();
        let err = ensure_not_an_input(&alias, &[&input]).unwrap_err();
        assert!(err.to_string().contains("in.csv"), "{err}");
        ensure_not_an_input(&d.path().join("other.csv"), &[&input]).unwrap();
    }
}

//! One writer per output folder that a run fills incrementally (a sweep, a shard of one, an
//! optimisation, a resumable field map): an advisory lock (`flock`) on `DIR/.magswarm.lock`,
//! held for the whole run. A second writer is refused at once, naming the holder's process
//! and host; the kernel releases the lock of a process that dies, so a killed run's folder is
//! taken over by the next run, which says whose lock it was. docs/output.md, "One writer per
//! folder".
//!
//! The holder removes the lock file when it is done. A run that opened the old file just
//! before and locks it just after would then hold a lock on a file that no longer names the
//! folder, beside a run that creates a new one; so a lock counts only while the file locked is
//! still the one at the path (same device and inode), and is otherwise taken again.

use std::fs::File;
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use thiserror::Error;

/// The lock file's name inside a locked folder.
pub const LOCK_NAME: &str = ".magswarm.lock";

/// Who holds (or held) a folder's lock, as its lock file says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Holder {
    /// Process id.
    pub pid: u32,
    /// Host name.
    pub host: String,
}

impl Holder {
    fn parse(text: &str) -> Option<Self> {
        let mut pid = None;
        let mut host = None;
        for line in text.lines() {
            match line.split_once('=') {
                Some(("pid", v)) => pid = v.trim().parse().ok(),
                Some(("host", v)) => host = Some(v.trim().to_string()),
                _ => {}
            }
        }
        Some(Self {
            pid: pid?,
            host: host?,
        })
    }

    fn describe(&self) -> String {
        format!("process {} on host {}", self.pid, self.host)
    }
}

/// A folder that cannot be locked.
#[derive(Debug, Error)]
pub enum LockError {
    /// Another process holds the lock.
    #[error(
        "{dir} is being written by another magswarm run ({holder}, holding {lock}); wait for \
         it to finish or stop it, or choose another --out"
    )]
    Held {
        /// The folder.
        dir: String,
        /// The holder, as its lock file says ("an unknown process" while it writes it).
        holder: String,
        /// The lock file.
        lock: String,
    },
    /// The lock file cannot be opened or locked.
    #[error("cannot lock {path}: {source}")]
    Io {
        /// The lock file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
}

/// The host's name (`gethostname`), or "unknown".
pub fn host_name() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is writable for its whole length; gethostname NUL-terminates within it
    // or truncates, and the last byte stays 0.
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len() - 1) };
    if rc != 0 {
        return "unknown".into();
    }
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..end]).into_owned()
}

/// An exclusive lock on a folder, released when dropped (or when the process ends).
#[derive(Debug)]
pub struct FolderLock {
    file: File,
    path: PathBuf,
    previous: Option<Holder>,
}

impl FolderLock {
    /// Locks `dir` (which must exist), or says who holds it.
    pub fn acquire(dir: &Path) -> Result<Self, LockError> {
        let path = dir.join(LOCK_NAME);
        let io = |source| LockError::Io {
            path: path.display().to_string(),
            source,
        };
        for _ in 0..100 {
            let file = Self::lock_file(dir, &path)?;
            // The file locked must still be the folder's (see the module's comment).
            let (held, now) = (file.metadata(), std::fs::metadata(&path));
            let same = match (&held, &now) {
                (Ok(a), Ok(b)) => (a.dev(), a.ino()) == (b.dev(), b.ino()),
                _ => false,
            };
            if same {
                return Self::take(file, path);
            }
        }
        Err(io(std::io::Error::other(
            "the lock file keeps being replaced by other runs",
        )))
    }

    /// Opens (creating) the lock file and locks it, or says who holds it.
    fn lock_file(dir: &Path, path: &Path) -> Result<File, LockError> {
        let io = |source| LockError::Io {
            path: path.display().to_string(),
            source,
        };
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(io)?;
        let mut text = String::new();
        // A holder writes its name just after it locks and empties the file just before it
        // releases: an empty file of a held lock is retried (for up to 0.1 s) rather than
        // reported as held by nobody knows whom.
        for attempt in 0..50 {
            // SAFETY: a valid open descriptor; flock has no memory effects.
            let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
            if rc == 0 {
                break;
            }
            let err = std::io::Error::last_os_error();
            if err.raw_os_error() != Some(libc::EWOULDBLOCK) {
                return Err(io(err));
            }
            text.clear();
            let _ = file.rewind().and_then(|_| file.read_to_string(&mut text));
            let holder = Holder::parse(&text);
            if holder.is_some() || attempt == 49 {
                return Err(LockError::Held {
                    dir: dir.display().to_string(),
                    holder: holder.map_or("an unknown process".into(), |h| h.describe()),
                    lock: path.display().to_string(),
                });
            }
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        Ok(file)
    }

    /// The lock of `file` (locked, at `path`): notes its previous holder and writes this one.
    fn take(mut file: File, path: PathBuf) -> Result<Self, LockError> {
        let io = |source| LockError::Io {
            path: path.display().to_string(),
            source,
        };
        let mut text = String::new();
        file.read_to_string(&mut text).map_err(io)?;
        let previous = Holder::parse(&text);
        let me = format!(
            "pid={}\nhost={}\ncommand={}\n",
            std::process::id(),
            host_name(),
            std::env::args().collect::<Vec<_>>().join(" ")
        );
        file.set_len(0).map_err(io)?;
        file.rewind().map_err(io)?;
        file.write_all(me.as_bytes()).map_err(io)?;
        file.flush().map_err(io)?;
        Ok(Self {
            file,
            path,
            previous,
        })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// When the lock was left by a run that ended without releasing it (killed, or on
    /// another host whose lock the file system dropped): a note naming that run.
    pub fn takeover_note(&self) -> Option<String> {
        let p = self.previous.as_ref()?;
        let here = p.host == host_name();
        let state = if here && !super::cleanup::alive(p.pid) {
            "which is no longer running"
        } else if here {
            "which no longer holds it"
        } else {
            "whose lock had been released"
        };
        Some(format!(
            "{} was last written by {} ({state}); this run took the folder over",
            self.path.parent().unwrap_or(Path::new(".")).display(),
            p.describe()
        ))
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        // Removed while still locked (the file closes after this): see the module's comment.
        let _ = self.file.set_len(0);
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_naming_the_holder_and_a_released_one_is_taken_quietly() {
        let dir = tempfile::tempdir().unwrap();
        let first = FolderLock::acquire(dir.path()).unwrap();
        assert!(first.takeover_note().is_none());
        // flock locks belong to the open file: a second open, even in this process, is refused.
        let e = FolderLock::acquire(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains(&format!("process {}", std::process::id())),
            "{e}"
        );
        assert!(e.contains(&host_name()) && e.contains(LOCK_NAME), "{e}");
        drop(first);
        assert!(
            !dir.path().join(LOCK_NAME).exists(),
            "the lock file outlives its lock"
        );
        let again = FolderLock::acquire(dir.path()).unwrap();
        assert!(again.takeover_note().is_none());
    }

    #[test]
    fn a_dead_holder_s_lock_is_taken_over_with_a_note() {
        let dir = tempfile::tempdir().unwrap();
        // A pid beyond Linux's pid_max (2^22) never runs.
        let text = format!("pid=4999999\nhost={}\n", host_name());
        std::fs::write(dir.path().join(LOCK_NAME), text).unwrap();
        let lock = FolderLock::acquire(dir.path()).unwrap();
        let note = lock.takeover_note().unwrap();
        assert!(note.contains("process 4999999") && note.contains("no longer running"));
        let now = std::fs::read_to_string(lock.path()).unwrap();
        assert!(
            now.contains(&format!("pid={}", std::process::id())),
            "{now}"
        );
    }
}

//! What an interrupted run must remove, and the removal of what a killed run left behind.
//!
//! Every temporary file, staging folder and output folder a run creates is registered here
//! while it exists; [`remove_registered`] deletes them (the CLI calls it from its SIGINT and
//! SIGTERM handler before exiting with 130 or 143). A run killed outright (SIGKILL, power loss)
//! cannot clean up; the next run that writes into the same folder removes the leftovers of
//! processes that no longer exist ([`remove_stale`]). Names carry the writer's process id
//! (`.magswarm-partial-PID`, `.NAME.tmp-PID`) for that reason. See docs/output.md.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// How a registered path is removed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// A temporary file.
    File,
    /// A staging folder and everything in it.
    Tree,
    /// A folder the run created: removed only if empty.
    EmptyDir,
}

static REGISTERED: Mutex<Vec<(PathBuf, Kind)>> = Mutex::new(Vec::new());

fn push(p: &Path, kind: Kind) {
    if let Ok(mut r) = REGISTERED.lock() {
        r.push((p.to_path_buf(), kind));
    }
}

/// Registers a temporary file.
pub fn register(p: &Path) {
    push(p, Kind::File);
}

/// Registers a staging folder (removed with its contents).
pub fn register_tree(p: &Path) {
    push(p, Kind::Tree);
}

/// Registers a folder the run created (removed only if empty, after the trees and files).
pub fn register_created_dir(p: &Path) {
    push(p, Kind::EmptyDir);
}

/// Forgets `p` (it was committed or removed by its owner).
pub fn unregister(p: &Path) {
    if let Ok(mut r) = REGISTERED.lock() {
        if let Some(i) = r.iter().rposition(|(q, _)| q == p) {
            r.remove(i);
        }
    }
}

/// Removes everything registered: files and staging trees first, then the created folders
/// (innermost first, each only if empty). Returns how many paths were removed. The lock is
/// kept, so no new path can be registered afterwards by a thread still running.
pub fn remove_registered() -> usize {
    let Ok(mut r) = REGISTERED.lock() else {
        return 0;
    };
    let mut removed = 0;
    for pass in [Kind::File, Kind::Tree, Kind::EmptyDir] {
        for (p, kind) in r.iter().rev() {
            if *kind != pass {
                continue;
            }
            let ok = match kind {
                Kind::File => std::fs::remove_file(p).is_ok(),
                Kind::Tree => std::fs::remove_dir_all(p).is_ok(),
                Kind::EmptyDir => std::fs::remove_dir(p).is_ok(),
            };
            removed += usize::from(ok);
        }
    }
    r.clear();
    std::mem::forget(r);
    removed
}

static INTERRUPT_NOTE: Mutex<Option<String>> = Mutex::new(None);

/// Sets (or clears) what an interrupt must tell the user besides the removal, e.g. where a
/// resumable run keeps its finished work (`field --resume`).
pub fn set_interrupt_note(note: Option<String>) {
    if let Ok(mut n) = INTERRUPT_NOTE.lock() {
        *n = note;
    }
}

/// The note set by [`set_interrupt_note`].
pub fn interrupt_note() -> Option<String> {
    INTERRUPT_NOTE.lock().ok().and_then(|n| n.clone())
}

/// Whether process `pid` exists (Linux: `/proc/PID`). Elsewhere every process counts as
/// alive, so nothing is removed by mistake.
pub(crate) fn alive(pid: u32) -> bool {
    if !Path::new("/proc/self").exists() {
        return true;
    }
    pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists()
}

/// The prefix of a staging folder's name; the writer's process id follows.
pub const STAGING_PREFIX: &str = ".magswarm-partial-";

/// The prefix of the temporary files of the output `name`; the writer's process id follows.
pub fn temp_prefix(name: &str) -> String {
    format!(".{name}.tmp-")
}

/// The process id in a leftover's name `PREFIX` + `PID`.
fn leftover_pid(name: &str, prefix: &str) -> Option<u32> {
    name.strip_prefix(prefix)?.parse().ok()
}

/// Removes the entries of `dir` named `prefix` + a process id whose process no longer runs
/// (staging folders with [`STAGING_PREFIX`], one output's temporary files with
/// [`temp_prefix`]; nothing else is touched). Returns their names.
pub fn remove_stale(dir: &Path, prefix: &str) -> Vec<String> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = leftover_pid(&name, prefix) else {
            continue;
        };
        if alive(pid) {
            continue;
        }
        let p = e.path();
        let ok = if p.is_dir() {
            std::fs::remove_dir_all(&p).is_ok()
        } else {
            std::fs::remove_file(&p).is_ok()
        };
        if ok {
            out.push(name);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leftover_names_give_their_pid() {
        assert_eq!(
            leftover_pid(".magswarm-partial-1234", STAGING_PREFIX),
            Some(1234)
        );
        assert_eq!(
            leftover_pid(".out.csv.tmp-77", &temp_prefix("out.csv")),
            Some(77)
        );
        assert_eq!(leftover_pid("out.csv", STAGING_PREFIX), None);
        assert_eq!(leftover_pid(".magswarm-partial-x", STAGING_PREFIX), None);
    }

    #[test]
    fn stale_leftovers_of_dead_processes_are_removed_and_live_ones_kept() {
        let d = tempfile::tempdir().unwrap();
        // A pid beyond Linux's pid_max (2^22) cannot be running.
        let dead = d.path().join(".magswarm-partial-4194999");
        std::fs::create_dir(&dead).unwrap();
        std::fs::write(dead.join("field.exr"), "partial").unwrap();
        std::fs::write(d.path().join(".o.csv.tmp-4194998"), "partial").unwrap();
        std::fs::write(d.path().join(".other.tmp-4194998"), "not ours").unwrap();
        let mine = d
            .path()
            .join(format!(".magswarm-partial-{}", std::process::id()));
        std::fs::create_dir(&mine).unwrap();
        std::fs::write(d.path().join("kept.csv"), "x").unwrap();
        assert_eq!(
            remove_stale(d.path(), STAGING_PREFIX),
            [".magswarm-partial-4194999"]
        );
        assert_eq!(
            remove_stale(d.path(), &temp_prefix("o.csv")),
            [".o.csv.tmp-4194998"]
        );
        assert!(mine.exists() && d.path().join("kept.csv").exists());
        assert!(d.path().join(".other.tmp-4194998").exists());
    }
}

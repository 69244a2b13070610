//! Bounded work: before a run starts, the bytes it will write and the memory it will hold are
//! estimated and compared with the free disk space and the available memory, so that an
//! impossible request (`field --resolution 65536x65536`, `swarm --duration 1e9`) is refused at
//! once with a message, instead of filling the disk or being killed after hours.
//! See docs/output.md.

use std::path::Path;

use thiserror::Error;

/// A run that would not fit.
#[derive(Debug, Error)]
pub enum BudgetError {
    /// Not enough free disk space for the outputs.
    #[error("{what} would write about {} to {path}, which has {} free; {hint} (or pass --no-disk-check if the estimate is too pessimistic)", human(*needed), human(*free))]
    Disk {
        /// What would be written.
        what: String,
        /// Estimated bytes.
        needed: u64,
        /// Free bytes there.
        free: u64,
        /// Where.
        path: String,
        /// What to change.
        hint: String,
    },
    /// Not enough memory.
    #[error("{what} would hold about {} in memory, more than the {} available; {hint}", human(*needed), human(*available))]
    Memory {
        /// What would be held.
        what: String,
        /// Estimated bytes.
        needed: u64,
        /// Available bytes.
        available: u64,
        /// What to change.
        hint: String,
    },
}

/// Bytes as a human reads them (binary units).
pub fn human(bytes: u64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < units.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{bytes} B")
    } else {
        format!("{v:.1} {}", units[u])
    }
}

/// Free bytes on the file system that holds `path` (or its nearest existing ancestor); None
/// where it cannot be asked.
pub fn free_disk_bytes(path: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let existing = path
        .ancestors()
        .find(|a| a.exists())
        .unwrap_or(Path::new("."));
    let existing = if existing.as_os_str().is_empty() {
        Path::new(".")
    } else {
        existing
    };
    let c = std::ffi::CString::new(existing.as_os_str().as_bytes()).ok()?;
    let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: `c` is a valid NUL-terminated path and `s` a writable statvfs.
    let rc = unsafe { libc::statvfs(c.as_ptr(), &mut s) };
    (rc == 0).then(|| s.f_bavail as u64 * s.f_frsize as u64)
}

/// The `KEY:` line of a /proc file in kB, as bytes.
fn proc_kib(path: &str, key: &str) -> Option<u64> {
    let text = std::fs::read_to_string(path).ok()?;
    let line = text.lines().find(|l| l.starts_with(key))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Address space this process may still map under its `RLIMIT_AS` (`ulimit -v`): the limit
/// less what it maps now (`VmSize`); None without a limit.
fn address_space_left() -> Option<u64> {
    let mut r: libc::rlimit = unsafe { std::mem::zeroed() };
    // SAFETY: `r` is a writable rlimit.
    if unsafe { libc::getrlimit(libc::RLIMIT_AS, &mut r) } != 0 || r.rlim_cur == libc::RLIM_INFINITY
    {
        return None;
    }
    let mapped = proc_kib("/proc/self/status", "VmSize:")?;
    Some((r.rlim_cur as u64).saturating_sub(mapped))
}

/// Memory available to a new allocation: Linux's `MemAvailable` (/proc/meminfo), and no
/// more than the address space left under `ulimit -v`, where an allocation fails (and Rust
/// aborts) long before the machine runs short; None where neither can be read.
pub fn available_memory_bytes() -> Option<u64> {
    let free = proc_kib("/proc/meminfo", "MemAvailable:");
    match (free, address_space_left()) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// Refuses `needed` bytes of output under `dir` when the file system has less free.
pub fn check_disk(what: &str, dir: &Path, needed: u64, hint: &str) -> Result<(), BudgetError> {
    match free_disk_bytes(dir) {
        Some(free) if needed > free => Err(BudgetError::Disk {
            what: what.to_string(),
            needed,
            free,
            path: dir.display().to_string(),
            hint: hint.to_string(),
        }),
        _ => Ok(()),
    }
}

/// Refuses to hold `needed` bytes when less memory than that is available.
pub fn check_memory(what: &str, needed: u64, hint: &str) -> Result<(), BudgetError> {
    match available_memory_bytes() {
        Some(available) if needed > available => Err(BudgetError::Memory {
            what: what.to_string(),
            needed,
            available,
            hint: hint.to_string(),
        }),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_machine_answers_and_impossible_requests_are_refused() {
        let free = free_disk_bytes(Path::new("/tmp/does/not/exist")).expect("statvfs");
        assert!(free > 0);
        let avail = available_memory_bytes().expect("meminfo");
        assert!(avail > 1 << 20);
        let e = check_disk("a test", Path::new("/tmp"), u64::MAX, "write less").unwrap_err();
        assert!(e.to_string().contains("write less"), "{e}");
        let e = check_memory("a test", u64::MAX / 2, "hold less").unwrap_err();
        assert!(e.to_string().contains("EiB"), "{e}");
        check_memory("a test", 1, "").unwrap();
        assert_eq!(human(1536), "1.5 KiB");
    }
}

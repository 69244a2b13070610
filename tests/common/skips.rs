//! GPU tests skipped for want of an adapter, counted for the whole run: the harness's own
//! summary counts a skipped test as passed, so the first skip registers a handler that prints,
//! after that summary, how many were skipped and which (docs/testing.md).

use std::sync::Mutex;

static SKIPPED: Mutex<Vec<String>> = Mutex::new(Vec::new());

/// Records `test` as skipped; the count and the names are printed when the process exits.
pub fn record(test: &str) {
    let mut skipped = SKIPPED.lock().unwrap_or_else(|p| p.into_inner());
    if skipped.is_empty() {
        // SAFETY: `report` is a plain extern "C" function that lives for the whole process.
        unsafe {
            libc::atexit(report);
        }
    }
    skipped.push(test.to_string());
}

/// The line printed at exit, for `names` skipped.
pub fn summary(names: &[String]) -> String {
    format!(
        "*** {} GPU test(s) SKIPPED, no GPU adapter (MAGSWARM_REQUIRE_GPU=1 fails them instead): {} ***",
        names.len(),
        names.join(", ")
    )
}

extern "C" fn report() {
    use std::io::Write;
    let skipped = SKIPPED.lock().unwrap_or_else(|p| p.into_inner());
    let _ = writeln!(std::io::stderr(), "\n{}", summary(&skipped));
}

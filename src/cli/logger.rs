//! The CLI's logger: the library reports its notes and warnings through the `log` facade and
//! prints nothing itself; this writes them to stderr as `note: ...` (info), `warning: ...` and
//! `error: ...`. `-q` keeps warnings and errors only, `-v` adds debug records and the warnings
//! of the libraries magswarm runs on (wgpu, naga), which are otherwise silent.

use log::{Level, LevelFilter, Log, Metadata, Record};

struct StderrLogger {
    /// The most detailed level shown for magswarm's own records.
    own: LevelFilter,
    /// The same for every other crate's.
    others: LevelFilter,
}

impl StderrLogger {
    fn limit(&self, target: &str) -> LevelFilter {
        if target == "magswarm" || target.starts_with("magswarm::") {
            self.own
        } else {
            self.others
        }
    }
}

impl Log for StderrLogger {
    fn enabled(&self, metadata: &Metadata) -> bool {
        metadata.level() <= self.limit(metadata.target())
    }

    fn log(&self, record: &Record) {
        if !self.enabled(record.metadata()) {
            return;
        }
        let prefix = match record.level() {
            Level::Error => "error",
            Level::Warn => "warning",
            Level::Info => "note",
            Level::Debug | Level::Trace => "debug",
        };
        let from = if record.target().starts_with("magswarm") {
            String::new()
        } else {
            format!(" ({})", record.target())
        };
        eprintln!("{prefix}{from}: {}", record.args());
    }

    fn flush(&self) {}
}

/// Installs the logger for the process: `verbosity` -1 (`-q`), 0 (the default) or 1 and up
/// (`-v`).
pub fn install(verbosity: i8) {
    let (own, others) = match verbosity {
        i8::MIN..=-1 => (LevelFilter::Warn, LevelFilter::Off),
        0 => (LevelFilter::Info, LevelFilter::Off),
        _ => (LevelFilter::Debug, LevelFilter::Warn),
    };
    let logger = Box::new(StderrLogger { own, others });
    if log::set_boxed_logger(logger).is_ok() {
        log::set_max_level(own.max(others));
    }
}

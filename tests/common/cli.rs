//! A command line of the magswarm binary written as one string: the tests' many invocations
//! read as the command a user would type, and paths or values holding a space are added one
//! by one so that nothing is split that should not be.

use std::ffi::{OsStr, OsString};
use std::process::{Command, Output};

/// A command line being built: `cli("field --backend cpu").out(&out).run()`.
pub struct Cli {
    args: Vec<OsString>,
    env: Vec<(OsString, OsString)>,
}

/// A command line starting with `words`, split at whitespace (flags and plain values only:
/// a path or a value with a space goes through [`Cli::arg`]).
pub fn cli(words: &str) -> Cli {
    Cli {
        args: Vec::new(),
        env: Vec::new(),
    }
    .words(words)
}

impl Cli {
    /// Appends `words`, split at whitespace.
    pub fn words(mut self, words: &str) -> Self {
        self.args
            .extend(words.split_whitespace().map(OsString::from));
        self
    }

    /// Appends one argument as it is.
    pub fn arg(mut self, a: impl AsRef<OsStr>) -> Self {
        self.args.push(a.as_ref().to_owned());
        self
    }

    /// Appends a flag and its value: `.points(&csv)`.
    pub fn flag(self, flag: &str, value: impl AsRef<OsStr>) -> Self {
        self.arg(flag).arg(value)
    }

    /// Appends the output folder or file: `.out(&dir)` is `--out DIR`.
    pub fn out(self, path: impl AsRef<OsStr>) -> Self {
        self.flag("--out", path)
    }

    /// Appends the scene file: `.scene(&file)` is `--scene FILE`.
    pub fn scene(self, path: impl AsRef<OsStr>) -> Self {
        self.flag("--scene", path)
    }

    /// Appends a points file (`eval`'s points, `calibrate`'s point lists): `.points(&csv)`
    /// is `--points CSV`.
    pub fn points(self, path: impl AsRef<OsStr>) -> Self {
        self.flag("--points", path)
    }

    /// Sets an environment variable of the child.
    pub fn env(mut self, key: &str, value: impl AsRef<OsStr>) -> Self {
        self.env.push((key.into(), value.as_ref().to_owned()));
        self
    }

    /// The arguments, for a test that checks the line itself.
    pub fn args(&self) -> &[OsString] {
        &self.args
    }

    /// Runs the binary, its output captured.
    pub fn run(self) -> Output {
        Command::new(env!("CARGO_BIN_EXE_magswarm"))
            .args(&self.args)
            .envs(self.env)
            .output()
            .expect("run magswarm")
    }

    /// Runs the binary, measuring its peak resident memory and wall time
    /// ([`super::magswarm_measured`]; the environment of this line is not set there).
    pub fn measured(self) -> super::Measured {
        assert!(self.env.is_empty(), "a measured run takes no environment");
        super::magswarm_measured(&self.args)
    }

    /// Runs the binary and asserts that it succeeded, showing its stderr if not.
    pub fn ok(self) -> Output {
        let line = self.describe();
        let o = self.run();
        assert!(
            o.status.success(),
            "magswarm {line} failed: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        o
    }

    /// Runs the binary, asserts that it failed, and returns its stderr.
    pub fn fails(self) -> String {
        let line = self.describe();
        let o = self.run();
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(!o.status.success(), "magswarm {line} succeeded: {err}");
        err
    }

    fn describe(&self) -> String {
        let words: Vec<_> = self.args.iter().map(|a| a.to_string_lossy()).collect();
        words.join(" ")
    }
}

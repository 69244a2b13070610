//! An output folder whose files appear only when the run succeeds: files are written into a
//! hidden staging folder inside it and moved into place by [`StagedDir::commit`]; a run that
//! fails (or panics) leaves the folder as it was. An interrupted run (SIGINT, SIGTERM) removes
//! its staging folder through [`super::cleanup`]; one that was killed outright leaves it, and
//! the next run into the same folder removes it. See docs/output.md.

use std::path::{Path, PathBuf};

use super::atomic::OutputError;

/// A staging area for the files of one output folder.
#[derive(Debug)]
pub struct StagedDir {
    dir: PathBuf,
    tmp: PathBuf,
    files: Vec<String>,
    committed: bool,
    /// The folders `create` made (`dir` first, then parents), removed again if the run fails.
    created: Vec<PathBuf>,
    /// Files the run reads: no output may replace one of them.
    inputs: Vec<PathBuf>,
}

impl StagedDir {
    /// Creates `dir` (and its parents) if needed, and a staging folder inside it.
    pub fn create(dir: &Path) -> Result<Self, OutputError> {
        let io = |source| OutputError::Io {
            path: dir.display().to_string(),
            source,
        };
        let created: Vec<PathBuf> = dir
            .ancestors()
            .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
            .map(Path::to_path_buf)
            .collect();
        std::fs::create_dir_all(dir).map_err(io)?;
        for d in created.iter().rev() {
            super::cleanup::register_created_dir(d);
        }
        for stale in super::cleanup::remove_stale(dir, super::cleanup::STAGING_PREFIX) {
            log::info!(
                "removed `{stale}` in {}, left by a run that was killed",
                dir.display()
            );
        }
        let tmp = dir.join(format!(
            "{}{}",
            super::cleanup::STAGING_PREFIX,
            std::process::id()
        ));
        super::cleanup::register_tree(&tmp);
        std::fs::create_dir_all(&tmp).map_err(io)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            tmp,
            files: Vec::new(),
            committed: false,
            created,
            inputs: Vec::new(),
        })
    }

    /// Records a file the run reads, so that [`Self::commit`] refuses to replace it.
    pub fn protect(&mut self, input: &Path) {
        self.inputs.push(input.to_path_buf());
    }

    /// The final paths of the files so far that already exist (and will be replaced).
    pub fn existing_targets(&self) -> Vec<PathBuf> {
        self.files
            .iter()
            .map(|n| self.dir.join(n))
            .filter(|p| super::atomic::replaces_a_file(p))
            .collect()
    }

    /// Where to write the file `name` before commit; the name is recorded.
    pub fn file(&mut self, name: &str) -> PathBuf {
        self.files.push(name.to_string());
        self.tmp.join(name)
    }

    /// Writes `manifest.json` (pretty JSON) into the staging folder.
    pub fn write_manifest(&mut self, manifest: &serde_json::Value) -> Result<(), OutputError> {
        let path = self.file("manifest.json");
        let text = serde_json::to_string_pretty(manifest).unwrap_or_default();
        super::atomic::write_atomic(&path, |w| w.write_all(text.as_bytes()))
    }

    /// The names of the files so far.
    pub fn names(&self) -> &[String] {
        &self.files
    }

    /// Moves every file into the output folder; returns their final paths.
    pub fn commit(mut self) -> Result<Vec<PathBuf>, OutputError> {
        let mut out = Vec::new();
        let inputs: Vec<&Path> = self.inputs.iter().map(PathBuf::as_path).collect();
        for name in &self.files {
            let target = self.dir.join(name);
            super::atomic::ensure_not_an_input(&target, &inputs)?;
            let staged_is_dir = self.tmp.join(name).is_dir();
            if let Ok(md) = std::fs::symlink_metadata(&target) {
                if !(md.file_type().is_file() || staged_is_dir && md.is_dir()) {
                    // A link, device or folder in the output folder is not replaced by rename.
                    return Err(OutputError::NotAFile {
                        path: target.display().to_string(),
                        kind: "not a regular file (a link, device, FIFO or folder)",
                    });
                }
            }
        }
        for name in &self.files {
            let target = self.dir.join(name);
            if self.tmp.join(name).is_dir() && target.is_dir() {
                // A folder of outputs (calibrate's `images`) from an earlier run.
                std::fs::remove_dir_all(&target).map_err(|source| OutputError::Io {
                    path: target.display().to_string(),
                    source,
                })?;
            }
            std::fs::rename(self.tmp.join(name), &target).map_err(|source| OutputError::Io {
                path: target.display().to_string(),
                source,
            })?;
            out.push(target);
        }
        self.committed = true;
        let _ = std::fs::remove_dir_all(&self.tmp);
        self.forget_registrations();
        Ok(out)
    }
}

impl StagedDir {
    fn forget_registrations(&self) {
        super::cleanup::unregister(&self.tmp);
        for d in &self.created {
            super::cleanup::unregister(d);
        }
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.tmp);
            // Folders this run made, innermost first; `remove_dir` keeps any that is not empty.
            for d in &self.created {
                let _ = std::fs::remove_dir(d);
            }
            self.forget_registrations();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_run_leaves_no_folder_it_made_and_keeps_one_that_was_there() {
        let root = tempfile::tempdir().unwrap();
        let fresh = root.path().join("a/b/out");
        drop(StagedDir::create(&fresh).unwrap());
        assert!(!root.path().join("a").exists(), "made folders remain");
        let existing = root.path().join("kept");
        std::fs::create_dir(&existing).unwrap();
        std::fs::write(existing.join("old.txt"), "x").unwrap();
        let mut s = StagedDir::create(&existing).unwrap();
        std::fs::write(s.file("new.txt"), "y").unwrap();
        drop(s);
        assert!(existing.join("old.txt").exists());
        assert!(!existing.join("new.txt").exists());
        // A committed run keeps its folder.
        let mut s = StagedDir::create(&fresh).unwrap();
        std::fs::write(s.file("f.txt"), "z").unwrap();
        s.commit().unwrap();
        assert!(fresh.join("f.txt").exists());
    }
}

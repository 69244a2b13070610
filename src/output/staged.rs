//! An output folder whose files appear only when the run succeeds: files are written into a
//! hidden staging folder inside it and moved into place by [`StagedDir::commit`]; a run that
//! fails (or panics) leaves the folder as it was.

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
        let tmp = dir.join(format!(".magswarm-partial-{}", std::process::id()));
        std::fs::create_dir_all(&tmp).map_err(io)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            tmp,
            files: Vec::new(),
            committed: false,
            created,
        })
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
        for name in &self.files {
            let target = self.dir.join(name);
            std::fs::rename(self.tmp.join(name), &target).map_err(|source| OutputError::Io {
                path: target.display().to_string(),
                source,
            })?;
            out.push(target);
        }
        self.committed = true;
        let _ = std::fs::remove_dir_all(&self.tmp);
        Ok(out)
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

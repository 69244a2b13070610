//! Resumable field maps: the finished chunks of a map, kept on disk so that an interrupted or
//! killed run continues where it stopped.
//!
//! `magswarm field --resume` evaluates the grid chunk by chunk (a block of whole rows of one
//! layer, see [`crate::fieldmap::PlaneRows`]) and stores every finished chunk as raw float32 in
//! `OUT/.magswarm-resume-field/`, each file written atomically (a killed run never leaves half a
//! chunk). The folder holds a key: every parameter the values depend on (version, magnets,
//! grid, quantities, robot, engine and adapter, chunk size). A rerun with `--resume` and the same
//! key reads the stored chunks instead of evaluating them, so the EXR and PNG it writes are the
//! same bytes as an uninterrupted run's; a different key discards the folder (and says so).
//! The folder is removed once the map is committed. Unlike the staging folder, SIGINT and SIGTERM
//! leave it: it is what the user resumes from. See docs/output.md.
//!
//! Chunk file: `L{layer}-{first row}-{last row}.f32`: the magic `MSWCHK1\n`, the number of
//! values and of magnitudes (u64 little endian each), then the channel values (row-major, as
//! the EXR writer takes them) and |B| of every point, float32 little endian. A file of the wrong
//! length or magic is ignored and evaluated again.

use std::path::{Path, PathBuf};

use super::atomic::{write_atomic, OutputError};
use super::lock::FolderLock;

/// The name of the checkpoint folder inside an output folder.
pub const DIR_NAME: &str = ".magswarm-resume-field";

const MAGIC: &[u8; 8] = b"MSWCHK1\n";
const KEY_FILE: &str = "key.txt";

/// What [`Checkpoint::open`] found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Found {
    /// No checkpoint folder: a fresh one was made.
    Nothing,
    /// A checkpoint of these parameters with this many chunk files.
    Matching(usize),
    /// A checkpoint of other parameters: its chunks (this many) were discarded.
    Discarded(usize),
}

/// The finished chunks of one field map.
#[derive(Debug)]
pub struct Checkpoint {
    dir: PathBuf,
    reused: usize,
    stored: usize,
    /// Held while the map runs (output::lock).
    _lock: FolderLock,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.display().to_string(),
        source,
    }
}

fn chunk_files(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "f32"))
        .collect()
}

/// The checkpoint folder of the output folder `out`, if one exists.
pub fn existing(out: &Path) -> Option<PathBuf> {
    let d = out.join(DIR_NAME);
    d.is_dir().then_some(d)
}

/// One stored chunk (or one slice of a box's chunk) asked of [`Checkpoint::load_all`]: rows
/// `first..=last` of `layer`, with `n_values` channel values and `n_mags` magnitudes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Part {
    /// The EXR layer (a box's slice; 0 for a plane).
    pub layer: usize,
    /// First row.
    pub first: usize,
    /// Last row (inclusive).
    pub last: usize,
    /// Channel values.
    pub n_values: usize,
    /// Magnitudes.
    pub n_mags: usize,
}

impl Checkpoint {
    /// Opens (or creates) the checkpoint of `out` for the parameters `key`. A checkpoint of
    /// another key is emptied; one held by another running process is an error.
    pub fn open(out: &Path, key: &str) -> Result<(Self, Found), OutputError> {
        let dir = out.join(DIR_NAME);
        let key_path = dir.join(KEY_FILE);
        let existed = dir.is_dir();
        std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
        // One writer per map: a second run into the same --out with --resume is refused.
        let lock = FolderLock::acquire(&dir).map_err(|e| OutputError::Io {
            path: dir.display().to_string(),
            source: std::io::Error::other(e.to_string()),
        })?;
        let found = if existed {
            let chunks = chunk_files(&dir);
            match std::fs::read_to_string(&key_path) {
                Ok(k) if k == key => Found::Matching(chunks.len()),
                _ => {
                    for c in &chunks {
                        std::fs::remove_file(c).map_err(io_err(c))?;
                    }
                    Found::Discarded(chunks.len())
                }
            }
        } else {
            Found::Nothing
        };
        write_atomic(&key_path, |w| w.write_all(key.as_bytes()))?;
        Ok((
            Self {
                dir,
                reused: 0,
                stored: 0,
                _lock: lock,
            },
            found,
        ))
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Chunks read back so far.
    pub fn reused(&self) -> usize {
        self.reused
    }

    /// Chunks evaluated and stored so far.
    pub fn stored(&self) -> usize {
        self.stored
    }

    fn path(&self, layer: usize, first: usize, last: usize) -> PathBuf {
        self.dir
            .join(format!("L{layer:05}-{first:06}-{last:06}.f32"))
    }

    /// The stored chunk of rows `first..=last` of `layer`, when it exists and has exactly
    /// `n_values` channel values and `n_mags` magnitudes.
    pub fn load(
        &mut self,
        layer: usize,
        first: usize,
        last: usize,
        n_values: usize,
        n_mags: usize,
    ) -> Option<(Vec<f32>, Vec<f32>)> {
        self.load_all(&[Part {
            layer,
            first,
            last,
            n_values,
            n_mags,
        }])
    }

    /// The stored parts one after another (values, then magnitudes), when every one of them is
    /// stored as asked; counted as read back only then (a box's chunk of several slices,
    /// each stored alone: `fieldmap::BoxRows`).
    pub fn load_all(&mut self, parts: &[Part]) -> Option<(Vec<f32>, Vec<f32>)> {
        let (mut values, mut mags) = (Vec::new(), Vec::new());
        for p in parts {
            let bytes = std::fs::read(self.path(p.layer, p.first, p.last)).ok()?;
            if bytes.len() != 24 + 4 * (p.n_values + p.n_mags) || &bytes[..8] != MAGIC {
                return None;
            }
            let u = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap_or([0; 8]));
            if u(8) != p.n_values as u64 || u(16) != p.n_mags as u64 {
                return None;
            }
            let floats = bytes[24..]
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]));
            let at = values.len();
            values.extend(floats);
            mags.extend(values.drain(at + p.n_values..));
        }
        self.reused += parts.len();
        Some((values, mags))
    }

    /// Stores the chunk of rows `first..=last` of `layer` (atomically).
    pub fn store(
        &mut self,
        layer: usize,
        first: usize,
        last: usize,
        values: &[f32],
        mags: &[f32],
    ) -> Result<(), OutputError> {
        let mut bytes = Vec::with_capacity(24 + 4 * (values.len() + mags.len()));
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&(values.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&(mags.len() as u64).to_le_bytes());
        for v in values.iter().chain(mags) {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        write_atomic(&self.path(layer, first, last), |w| w.write_all(&bytes))?;
        self.stored += 1;
        Ok(())
    }

    /// Removes the folder (the map it served has been committed).
    pub fn finish(self) -> Result<(), OutputError> {
        std::fs::remove_dir_all(&self.dir).map_err(io_err(&self.dir))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_round_trip_and_a_new_key_discards_them() {
        let d = tempfile::tempdir().unwrap();
        let (mut c, found) = Checkpoint::open(d.path(), "key A").unwrap();
        assert_eq!(found, Found::Nothing);
        let values = [1.0f32, -2.5, f32::NAN, 3e-30];
        c.store(0, 10, 11, &values, &[0.5, 0.25]).unwrap();
        assert!(c.load(0, 10, 11, 4, 3).is_none(), "wrong length accepted");
        assert!(c.load(0, 12, 13, 4, 2).is_none(), "absent chunk found");
        let (v, m) = c.load(0, 10, 11, 4, 2).unwrap();
        assert_eq!(
            v.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            values.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(m, [0.5, 0.25]);
        drop(c);
        let (_, found) = Checkpoint::open(d.path(), "key A").unwrap();
        assert_eq!(found, Found::Matching(1));
        let (mut c, found) = Checkpoint::open(d.path(), "key B").unwrap();
        assert_eq!(found, Found::Discarded(1));
        assert!(c.load(0, 10, 11, 4, 2).is_none());
        // A truncated chunk (not possible through `store`, which renames) is ignored.
        c.store(1, 0, 0, &values, &[]).unwrap();
        let p = c.path(1, 0, 0);
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 1]).unwrap();
        assert!(c.load(1, 0, 0, 4, 0).is_none());
        c.finish().unwrap();
        assert!(existing(d.path()).is_none());
    }

    #[test]
    fn parts_load_together_or_not_at_all() {
        let d = tempfile::tempdir().unwrap();
        let (mut c, _) = Checkpoint::open(d.path(), "key").unwrap();
        c.store(3, 0, 1, &[1.0, 2.0, 3.0, 4.0], &[0.1, 0.2])
            .unwrap();
        c.store(4, 0, 1, &[5.0, 6.0, 7.0, 8.0], &[0.3, 0.4])
            .unwrap();
        let part = |layer| Part {
            layer,
            first: 0,
            last: 1,
            n_values: 4,
            n_mags: 2,
        };
        let (v, m) = c.load_all(&[part(3), part(4)]).unwrap();
        assert_eq!(v, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
        assert_eq!(m, [0.1, 0.2, 0.3, 0.4]);
        assert_eq!(c.reused(), 2);
        // One part missing (or of another size): nothing is returned, and nothing counted.
        assert!(c.load_all(&[part(3), part(5)]).is_none());
        let mut short = part(4);
        short.n_mags = 1;
        assert!(c.load_all(&[part(3), short]).is_none());
        assert_eq!(c.reused(), 2);
    }

    #[test]
    fn a_checkpoint_held_by_a_running_process_is_refused() {
        let d = tempfile::tempdir().unwrap();
        let (held, _) = Checkpoint::open(d.path(), "k").unwrap();
        let err = Checkpoint::open(d.path(), "k").unwrap_err();
        let text = std::error::Error::source(&err).map_or(String::new(), |s| s.to_string());
        assert!(text.contains("another magswarm run"), "{text}");
        assert!(
            text.contains(&format!("process {}", std::process::id())),
            "{text}"
        );
        drop(held);
        assert!(Checkpoint::open(d.path(), "k").is_ok());
    }
}

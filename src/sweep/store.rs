//! A sweep's folder on disk, written so that a killed sweep loses at most the designs in
//! flight and a rerun computes only what is missing (docs/sweeps.md):
//!
//! ```text
//! DIR/sweep.json            what the sweep is (design and scene text, method, samples, seed,
//!                           engine, columns, shard): a rerun into DIR must match it
//! DIR/designs/000042.json   one finished design's row, written atomically when it finishes
//! DIR/scenes/000042.toml    its scene (--save-scenes)
//! DIR/results.csv           every finished row, by design index (rewritten atomically)
//! DIR/manifest.json         version, engine, timings, designs computed and reused
//! DIR/.magswarm.lock        held by the one run writing the folder (output::lock)
//! ```
//!
//! Every row carries the hash of its folder's `sweep.json` (`sweep`), so a row of another
//! sweep found in a folder (copied in, or written by a run that did not hold the lock) is
//! refused instead of being taken as done.
//!
//! A sharded sweep (`--shard i/n`) writes into `DIR/shard-i-of-n/`, so the tasks of one
//! Slurm array share `--out`; `merge` joins the shards' rows and reports missing designs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::{json, Value};

use super::metrics::{Row, Status};
use super::SweepError;
use crate::output::lock::{FolderLock, LOCK_NAME};
use crate::output::write_atomic;

/// One task's part of a sweep: the designs `i` with `i % count == index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 0-based task index.
    pub index: usize,
    /// Number of tasks.
    pub count: usize,
}

impl Shard {
    /// Parses `i/n` (0-based i < n).
    pub fn parse(text: &str) -> Result<Self, SweepError> {
        let bad = |m: &str| SweepError::flag("--shard", format!("is \"{text}\"; {m}"));
        let (i, n) = text
            .split_once('/')
            .ok_or_else(|| bad("expected i/n, the 0-based task index and the task count"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| bad("i is not a whole number"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| bad("n is not a whole number"))?;
        Self::new(index, count).map_err(|m| bad(&m))
    }

    fn new(index: usize, count: usize) -> Result<Self, String> {
        if count == 0 {
            return Err("the task count must be at least 1".into());
        }
        if index >= count {
            return Err(format!(
                "task index {index} is not below the task count {count} (indices are 0-based)"
            ));
        }
        Ok(Self { index, count })
    }

    /// The shard of a Slurm array task: `SLURM_ARRAY_TASK_ID` less `SLURM_ARRAY_TASK_MIN`,
    /// out of `SLURM_ARRAY_TASK_COUNT`; None outside an array job.
    pub fn from_slurm(get: impl Fn(&str) -> Option<String>) -> Result<Option<Self>, SweepError> {
        let (Some(id), Some(count)) = (get("SLURM_ARRAY_TASK_ID"), get("SLURM_ARRAY_TASK_COUNT"))
        else {
            return Ok(None);
        };
        let num = |name: &str, v: &str| {
            v.trim()
                .parse::<usize>()
                .map_err(|_| SweepError::flag(name, format!("is \"{v}\"; expected a whole number")))
        };
        let id = num("SLURM_ARRAY_TASK_ID", &id)?;
        let count = num("SLURM_ARRAY_TASK_COUNT", &count)?;
        let min = match get("SLURM_ARRAY_TASK_MIN") {
            Some(m) => num("SLURM_ARRAY_TASK_MIN", &m)?,
            None => 0,
        };
        let index = id.checked_sub(min).ok_or_else(|| {
            SweepError::flag(
                "SLURM_ARRAY_TASK_ID",
                format!("{id} is below SLURM_ARRAY_TASK_MIN {min}"),
            )
        })?;
        Self::new(index, count).map(Some).map_err(|m| {
            SweepError::flag(
                "SLURM_ARRAY_TASK_ID",
                format!(
                    "{m}; submit the array as --array=0-{} (one task per shard, no step)",
                    count - 1
                ),
            )
        })
    }

    /// Whether design `i` is this shard's.
    pub fn holds(&self, i: usize) -> bool {
        i % self.count == self.index
    }

    /// The folder name of this shard inside `--out`.
    pub fn folder(&self) -> String {
        format!("shard-{}-of-{}", self.index, self.count)
    }
}

/// Formats a table value: integers as integers, others in shortest round-trip exponent form.
pub fn format_number(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e9 {
        format!("{}", v as i64)
    } else {
        format!("{v:e}")
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The CSV text of `rows` under `columns` (the table's header).
pub fn csv_text(columns: &[String], rows: &[&Row]) -> String {
    let mut out = columns.join(",");
    out.push('\n');
    for r in rows {
        let mut f: Vec<String> = vec![r.design.to_string(), r.status.name().to_string()];
        f.extend(
            r.values
                .iter()
                .map(|v| v.map_or(String::new(), format_number)),
        );
        f.push(r.objective.map_or(String::new(), format_number));
        f.push(csv_field(&r.detail));
        out.push_str(&f.join(","));
        out.push('\n');
    }
    out
}

/// The hash that ties a row to its sweep: 64-bit FNV-1a of the identity's JSON text (its
/// keys sorted, so the same identity always gives the same text), in hex.
pub fn identity_hash(identity: &Value) -> String {
    let text = identity.to_string();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

fn row_json(row: &Row, value_columns: &[String], sweep: &str) -> Value {
    let values: serde_json::Map<String, Value> = value_columns
        .iter()
        .zip(&row.values)
        .map(|(c, v)| (c.clone(), v.map_or(Value::Null, |x| json!(x))))
        .collect();
    json!({
        "design": row.design,
        "status": row.status.name(),
        "values": values,
        "objective": row.objective,
        "detail": row.detail,
        "sweep": sweep,
    })
}

fn status_of(name: &str) -> Option<Status> {
    [
        Status::Ok,
        Status::NoConvergencePoint,
        Status::InvalidScene,
        Status::Overlap,
        Status::Envelope,
        Status::Clearance,
    ]
    .into_iter()
    .find(|s| s.name() == name)
}

fn row_from_json(v: &Value, value_columns: &[String]) -> Option<Row> {
    let values = v.get("values")?.as_object()?;
    Some(Row {
        design: v.get("design")?.as_u64()? as usize,
        status: status_of(v.get("status")?.as_str()?)?,
        values: value_columns
            .iter()
            .map(|c| values.get(c).and_then(Value::as_f64))
            .collect::<Vec<_>>(),
        objective: v.get("objective").and_then(Value::as_f64),
        detail: v.get("detail")?.as_str()?.to_string(),
    })
}

fn read_json(path: &Path) -> Result<Value, SweepError> {
    let text = std::fs::read_to_string(path).map_err(|e| SweepError::Read {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    serde_json::from_str(&text).map_err(|e| SweepError::Read {
        path: path.display().to_string(),
        message: format!("not a sweep record ({e})"),
    })
}

fn write_text(path: &Path, text: &str) -> Result<(), SweepError> {
    write_atomic(path, |w| w.write_all(text.as_bytes()))?;
    Ok(())
}

/// The identity of a sweep without its shard: what two folders must share to be merged.
pub fn without_shard(identity: &Value) -> Value {
    let mut v = identity.clone();
    if let Some(o) = v.as_object_mut() {
        o.remove("shard");
    }
    v
}

/// Names the first thing where two identities differ, most telling first.
fn first_difference(a: &Value, b: &Value) -> String {
    const ORDER: [(&str, &str); 9] = [
        ("design_text", "the design file"),
        ("scene_text", "the base scene"),
        ("method", "--method"),
        ("samples", "--samples"),
        ("seed", "--seed"),
        ("engine", "the engine"),
        ("designs", "the design count"),
        ("columns", "the columns"),
        ("format", "the folder's format"),
    ];
    for (k, what) in ORDER {
        let (va, vb) = (a.get(k), b.get(k));
        if va != vb {
            let show = |v: Option<&Value>| match v {
                Some(v) if v.to_string().len() <= 80 => v.to_string(),
                Some(_) => "other text".to_string(),
                None => "absent".to_string(),
            };
            return format!("{what} differs: {} there, {} here", show(va), show(vb));
        }
    }
    "their records differ".into()
}

/// The folder of one sweep (or shard), open for writing rows: locked for this run.
pub struct SweepDir {
    root: PathBuf,
    value_columns: Vec<String>,
    hash: String,
    lock: FolderLock,
}

/// Whether `root` exists with entries but is neither a sweep folder nor a locked magswarm
/// folder (a folder whose lock file exists is one a magswarm run created: its first run may
/// still be writing `sweep.json`). Judged from one listing: a run creates the lock file first
/// and removes it once `sweep.json` is there, so a listing of its folder names one of them,
/// whereas testing each name and then for any entry can miss both and then see the lock.
fn foreign_folder(root: &Path) -> bool {
    let listing = match root.read_dir() {
        Ok(listing) => listing,
        Err(e) => return e.kind() != std::io::ErrorKind::NotFound,
    };
    let names: Vec<_> = listing.filter_map(|e| Some(e.ok()?.file_name())).collect();
    !names.is_empty() && !names.iter().any(|n| n == "sweep.json" || n == LOCK_NAME)
}

impl SweepDir {
    /// Opens (creating) `root` for the sweep `identity`, locks it for this run, and reads the
    /// rows already finished there. A folder that holds another sweep, or that another run
    /// is writing, is an error naming what differs or who writes it.
    pub fn open(
        root: &Path,
        identity: &Value,
        value_columns: Vec<String>,
    ) -> Result<(Self, BTreeMap<usize, Row>), SweepError> {
        if foreign_folder(root) {
            return Err(SweepError::folder(
                root,
                "exists and is not a sweep folder (no sweep.json); choose another --out",
            ));
        }
        std::fs::create_dir_all(root).map_err(|e| SweepError::Read {
            path: root.display().to_string(),
            message: format!("cannot create the folder: {e}"),
        })?;
        // Everything below happens under the lock: what the folder holds cannot change.
        let lock = FolderLock::acquire(root)?;
        let id_path = root.join("sweep.json");
        if id_path.exists() {
            let there = read_json(&id_path)?;
            if &there != identity {
                return Err(SweepError::folder(
                    root,
                    format!(
                        "holds another sweep ({}); resume it with the same scene, design, --method, --samples, --seed and engine, or choose another --out",
                        first_difference(&there, identity)
                    ),
                ));
            }
        } else {
            write_text(
                &id_path,
                &serde_json::to_string_pretty(identity).unwrap_or_default(),
            )?;
        }
        std::fs::create_dir_all(root.join("designs")).map_err(|e| SweepError::Read {
            path: root.display().to_string(),
            message: format!("cannot create the folder: {e}"),
        })?;
        let dir = Self {
            root: root.to_path_buf(),
            value_columns,
            hash: identity_hash(identity),
            lock,
        };
        let rows = dir.finished()?;
        Ok((dir, rows))
    }

    /// A note when this run took over the folder of a run that ended without releasing it.
    pub fn takeover_note(&self) -> Option<String> {
        self.lock.takeover_note()
    }

    /// The folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    fn design_path(&self, i: usize) -> PathBuf {
        self.root.join("designs").join(format!("{i:06}.json"))
    }

    /// The rows already written here.
    pub fn finished(&self) -> Result<BTreeMap<usize, Row>, SweepError> {
        read_rows(&self.root, &self.value_columns, &self.hash)
    }

    /// Writes a finished design's row (atomically).
    pub fn save_row(&self, row: &Row) -> Result<(), SweepError> {
        let text = serde_json::to_string(&row_json(row, &self.value_columns, &self.hash))
            .unwrap_or_default();
        write_text(&self.design_path(row.design), &text)
    }

    /// Writes design `i`'s scene (atomically).
    pub fn save_scene(&self, i: usize, text: &str) -> Result<(), SweepError> {
        let dir = self.root.join("scenes");
        std::fs::create_dir_all(&dir).map_err(|e| SweepError::Read {
            path: dir.display().to_string(),
            message: format!("cannot create the folder: {e}"),
        })?;
        write_text(&dir.join(format!("{i:06}.toml")), text)
    }

    /// Writes `results.csv` from `rows` (atomically).
    pub fn write_table(
        &self,
        columns: &[String],
        rows: &BTreeMap<usize, Row>,
    ) -> Result<(), SweepError> {
        let rows: Vec<&Row> = rows.values().collect();
        write_text(&self.root.join("results.csv"), &csv_text(columns, &rows))
    }

    /// Writes `manifest.json` (atomically).
    pub fn write_manifest(&self, manifest: &Value) -> Result<(), SweepError> {
        write_text(
            &self.root.join("manifest.json"),
            &serde_json::to_string_pretty(manifest).unwrap_or_default(),
        )
    }
}

fn read_rows(
    root: &Path,
    value_columns: &[String],
    hash: &str,
) -> Result<BTreeMap<usize, Row>, SweepError> {
    let mut rows = BTreeMap::new();
    let dir = root.join("designs");
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Ok(rows);
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        // Only finished rows: `NNNNNN.json`; temporary copies of killed writes are skipped.
        let Some(stem) = name.strip_suffix(".json") else {
            continue;
        };
        if stem.is_empty() || !stem.bytes().all(|b| b.is_ascii_digit()) {
            continue;
        }
        let v = read_json(&e.path())?;
        if v.get("sweep").and_then(Value::as_str) != Some(hash) {
            return Err(SweepError::folder(
                root,
                format!(
                    "holds {}, a row of another sweep (its `sweep` hash is not {hash}, the hash \
                     of this folder's sweep.json); the folder mixes the rows of two sweeps: \
                     remove that row, or start again in another --out",
                    e.path().display()
                ),
            ));
        }
        let row = row_from_json(&v, value_columns).ok_or_else(|| SweepError::Read {
            path: e.path().display().to_string(),
            message: "not a row of this sweep".into(),
        })?;
        rows.insert(row.design, row);
    }
    Ok(rows)
}

/// The sweep folders named by `inputs`: each a sweep folder, or a folder holding
/// `shard-i-of-n` sweep folders.
pub fn sweep_folders(inputs: &[PathBuf]) -> Result<Vec<PathBuf>, SweepError> {
    let mut out = Vec::new();
    for d in inputs {
        if d.join("sweep.json").is_file() {
            out.push(d.clone());
            continue;
        }
        let mut shards: Vec<PathBuf> = std::fs::read_dir(d)
            .map_err(|e| SweepError::Read {
                path: d.display().to_string(),
                message: e.to_string(),
            })?
            .flatten()
            .map(|e| e.path())
            .filter(|p| {
                p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("shard-"))
                    && p.join("sweep.json").is_file()
            })
            .collect();
        if shards.is_empty() {
            return Err(SweepError::folder(
                d,
                "is neither a sweep folder (no sweep.json) nor a folder of shard-i-of-n sweep folders",
            ));
        }
        shards.sort();
        out.extend(shards);
    }
    Ok(out)
}

/// `p` made absolute with its existing part resolved (links, `..`), so that two spellings of
/// one folder compare equal; a part that does not exist yet is appended as written.
fn resolved(p: &Path) -> PathBuf {
    let abs = if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir().unwrap_or_default().join(p)
    };
    let mut rest = Vec::new();
    let mut head = abs.as_path();
    loop {
        if let Ok(c) = head.canonicalize() {
            return rest.iter().rev().fold(c, |acc, n| acc.join(n));
        }
        match (head.parent(), head.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                head = parent;
            }
            _ => return abs,
        }
    }
}

/// Refuses a merge's `--out` that is one of its inputs, lies inside one, or contains one:
/// writing there would replace a shard's `results.csv` and `sweep.json` (it could no longer
/// be resumed) or hide the shards from later merges.
pub fn check_merge_out(out: &Path, inputs: &[PathBuf]) -> Result<(), SweepError> {
    let o = resolved(out);
    for d in inputs {
        let r = resolved(d);
        let relation = if o == r {
            "is"
        } else if o.starts_with(&r) {
            "is inside"
        } else if r.starts_with(&o) {
            "contains"
        } else {
            continue;
        };
        return Err(SweepError::flag(
            "--out",
            format!(
                "{} {relation} the input folder {}; a merge writes a new folder of its own \
                 (e.g. {}-merged) and leaves the shards as they are",
                out.display(),
                d.display(),
                d.display()
            ),
        ));
    }
    Ok(())
}

/// The merge of several folders of one sweep.
pub struct Merged {
    /// The shared identity (without shard).
    pub identity: Value,
    /// Every row found, by design.
    pub rows: BTreeMap<usize, Row>,
    /// Designs of the sweep that no folder holds.
    pub missing: Vec<usize>,
    /// The folders read.
    pub folders: Vec<PathBuf>,
}

/// Joins the rows of `folders` (one sweep's shards or reruns): they must be folders of the
/// same sweep; a design found twice must have the same row.
pub fn merge(folders: &[PathBuf]) -> Result<Merged, SweepError> {
    let Some(first) = folders.first() else {
        return Err(SweepError::flag(
            "sweep merge",
            "name at least one sweep folder",
        ));
    };
    let identity = without_shard(&read_json(&first.join("sweep.json"))?);
    let columns: Vec<String> = identity
        .get("value_columns")
        .and_then(Value::as_array)
        .map(|a| {
            a.iter()
                .filter_map(|c| c.as_str().map(str::to_string))
                .collect()
        })
        .ok_or_else(|| SweepError::Read {
            path: first.join("sweep.json").display().to_string(),
            message: "has no value_columns; not a sweep record".into(),
        })?;
    let designs = identity.get("designs").and_then(Value::as_u64).unwrap_or(0) as usize;
    let mut rows: BTreeMap<usize, Row> = BTreeMap::new();
    let mut from: BTreeMap<usize, PathBuf> = BTreeMap::new();
    for f in folders {
        let full = read_json(&f.join("sweep.json"))?;
        let hash = identity_hash(&full);
        let id = without_shard(&full);
        if id != identity {
            return Err(SweepError::folder(
                f,
                format!(
                    "is not a shard of the same sweep as {} ({}); merge only folders of one sweep",
                    first.display(),
                    first_difference(&identity, &id)
                ),
            ));
        }
        for (i, r) in read_rows(f, &columns, &hash)? {
            if let Some(prev) = rows.get(&i) {
                if *prev != r {
                    return Err(SweepError::folder(
                        f,
                        format!(
                            "design {i} differs from the one in {}; the folders hold different results for one design",
                            from[&i].display()
                        ),
                    ));
                }
                continue;
            }
            from.insert(i, f.clone());
            rows.insert(i, r);
        }
    }
    let missing = (0..designs).filter(|i| !rows.contains_key(i)).collect();
    Ok(Merged {
        identity,
        rows,
        missing,
        folders: folders.to_vec(),
    })
}

#[cfg(test)]
mod tests;

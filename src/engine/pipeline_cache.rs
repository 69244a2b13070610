//! The pipeline cache on disk (docs/gpu.md, "Fixed costs of a run"): where a Vulkan driver
//! keeps what it compiled from the kernels, the next run on the same adapter, driver and
//! shaders hands it back instead of compiling again.
//!
//! One file per (adapter, driver, shaders): `MAGSWARM_CACHE_DIR`, else
//! `$XDG_CACHE_HOME/magswarm`, else `~/.cache/magswarm`, named by wgpu's key for the adapter
//! (vendor and device) and a hash of the driver's name and version, magswarm's version and
//! every shader's source, so that a new driver or a changed kernel starts a new file instead
//! of offering stale data. The file wraps the data in a checksum of its own (wgpu checks the
//! data's header but not its body, and a driver handed a damaged body could crash), so a
//! damaged file never reaches the driver; wgpu and the driver then check that the data is
//! theirs. A file refused either way is ignored with a note and rewritten. The file is written
//! atomically (a
//! temporary file renamed over it) when the device closes; a failure to write it is ignored:
//! the cache only saves time. `MAGSWARM_NO_PIPELINE_CACHE=1` or the CLI's
//! `--no-pipeline-cache` ([`disable`]) turns it off.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::gpu::{CacheSeed, GpuContext};

static DISABLED: AtomicBool = AtomicBool::new(false);

/// Turns the pipeline cache off for the devices this process opens from now on.
pub fn disable() {
    DISABLED.store(true, Ordering::Relaxed);
}

/// Whether devices opened now get the cache.
pub fn enabled() -> bool {
    !DISABLED.load(Ordering::Relaxed)
        && std::env::var_os("MAGSWARM_NO_PIPELINE_CACHE").is_none_or(|v| v.is_empty())
}

/// The folder of the cache files, if the environment names one.
fn folder() -> Option<PathBuf> {
    let var = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    var("MAGSWARM_CACHE_DIR")
        .or_else(|| var("XDG_CACHE_HOME").map(|d| d.join("magswarm")))
        .or_else(|| var("HOME").map(|d| d.join(".cache").join("magswarm")))
}

/// The first bytes of a cache file, then the payload's FNV-1a hash (8 bytes, little-endian).
const MAGIC: &[u8; 8] = b"MSWPC\x001\n";

/// The file's bytes for the driver's `data`.
fn wrap(data: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&fnv(data).to_le_bytes());
    out.extend_from_slice(data);
    out
}

/// The driver's data in a file's bytes, if they are intact.
fn unwrap(file: &[u8]) -> Option<&[u8]> {
    let body = file.strip_prefix(MAGIC.as_slice())?;
    let (hash, data) = body.split_at_checked(8)?;
    (hash == fnv(data).to_le_bytes()).then_some(data)
}

/// 64-bit FNV-1a of `bytes`.
fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// 64-bit FNV-1a of `parts`, each followed by a zero byte.
fn hash(parts: &[&str]) -> u64 {
    let mut bytes = Vec::new();
    for p in parts {
        bytes.extend_from_slice(p.as_bytes());
        bytes.push(0);
    }
    fnv(&bytes)
}

/// The cache file of `ctx`'s adapter, driver and the shaders of this build (None: the backend
/// keeps no pipeline caches, or no folder is known).
pub fn cache_file(ctx: &GpuContext) -> Option<PathBuf> {
    let info = ctx.adapter.get_info();
    let key = wgpu::util::pipeline_cache_key(&info)?;
    let sources = crate::gpu::shaders::all_sources();
    let mut parts = vec![
        info.name.as_str(),
        info.driver.as_str(),
        info.driver_info.as_str(),
        env!("CARGO_PKG_VERSION"),
    ];
    parts.extend(sources.iter().map(|(_, s)| s.as_str()));
    Some(folder()?.join(format!("{key}_{:016x}.bin", hash(&parts))))
}

/// Attaches the cache file's pipeline cache to `ctx` (when [`enabled`]), to be written back
/// when the device closes. Returns a note for the user when the file was there but refused.
pub fn attach(ctx: &mut GpuContext) -> Option<String> {
    if !enabled() {
        return None;
    }
    let path = cache_file(ctx)?;
    let file = std::fs::read(&path).ok();
    let intact = file.as_deref().and_then(unwrap);
    let target = path.clone();
    let keep = Box::new(move |bytes: Vec<u8>| {
        let _ = write_atomic(&target, &wrap(&bytes));
    });
    let seed = ctx.attach_pipeline_cache(intact, keep)?;
    let why = match (&file, intact, seed) {
        (Some(_), None, _) => "is damaged",
        (_, _, CacheSeed::Ignored) => "was not made by this driver and this build",
        _ => return None,
    };
    Some(format!(
        "the pipeline cache {} {why}; ignored (it is rewritten when this run ends; \
         --no-pipeline-cache leaves it alone)",
        path.display()
    ))
}

/// Writes `bytes` to `path` through a temporary file in the same folder renamed over it, so
/// that a reader sees the old file or the new one, never half of one.
fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(std::path::Path::new("."));
    std::fs::create_dir_all(dir)?;
    let tmp = dir.join(format!(
        ".{}.{}.tmp",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("cache"),
        std::process::id()
    ));
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_file_name_changes_with_every_part_of_its_key() {
        let base = hash(&["llvmpipe", "Mesa 22.3.6", "0.1.0", "fn main() {}"]);
        assert_ne!(
            base,
            hash(&["llvmpipe", "Mesa 22.3.7", "0.1.0", "fn main() {}"])
        );
        assert_ne!(
            base,
            hash(&["llvmpipe", "Mesa 22.3.6", "0.1.0", "fn main() { }"])
        );
        // The parts are separated: moving a character from one to the next changes the hash.
        assert_ne!(hash(&["ab", "c"]), hash(&["a", "bc"]));
    }

    #[test]
    fn a_damaged_file_never_reaches_the_driver() {
        let data = b"the driver's bytes".to_vec();
        let file = wrap(&data);
        assert_eq!(unwrap(&file), Some(data.as_slice()));
        for k in 0..file.len() {
            let mut bad = file.clone();
            bad[k] ^= 0x10;
            assert_eq!(unwrap(&bad), None, "byte {k} flipped");
        }
        assert_eq!(unwrap(&file[..file.len() - 1]), None, "truncated");
        assert_eq!(unwrap(b""), None);
        assert_eq!(unwrap(&[0u8; 64]), None);
    }

    #[test]
    fn writes_replace_the_file_whole() {
        let dir = std::env::temp_dir().join(format!("magswarm-cache-test-{}", std::process::id()));
        let f = dir.join("sub").join("x.bin");
        write_atomic(&f, b"first").unwrap();
        write_atomic(&f, b"second, longer").unwrap();
        assert_eq!(std::fs::read(&f).unwrap(), b"second, longer");
        let left: Vec<_> = std::fs::read_dir(f.parent().unwrap()).unwrap().collect();
        assert_eq!(left.len(), 1, "no temporary file left");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

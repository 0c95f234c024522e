//! Files of the stage cache: stage keys, datasets as safetensors, JSON records, all written
//! atomically.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;

use super::{RunnerError, RunnerResult};
use mac_rl::data::{Dataset, write_atomic};

/// Version of the cache layout; part of every stage key, so a layout change never reuses
/// incompatible files.
pub const CACHE_FORMAT: u32 = 1;

/// 64-bit FNV-1a of `bytes`: small, stable across platforms and releases.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Fingerprint of a saved SAC folder (its metadata and weights; replay buffers are left out):
/// part of the key of every stage that loads a policy file, so replacing the file recomputes.
pub fn policy_fingerprint(dir: &Path) -> RunnerResult<String> {
    let entries = std::fs::read_dir(dir).map_err(|e| file_err(dir, e))?;
    let mut files: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.is_file()
                && p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| !n.starts_with("sac-replay"))
        })
        .collect();
    files.sort();
    let mut bytes = Vec::new();
    for f in &files {
        bytes.extend(
            f.file_name()
                .map(|n| n.as_encoded_bytes())
                .unwrap_or_default(),
        );
        bytes.extend(std::fs::read(f).map_err(|e| file_err(f, e))?);
    }
    Ok(format!("{:016x}", fnv1a(&bytes)))
}

/// A stage key: the hash of the canonical JSON of everything the stage depends on, as 16 hex
/// digits.
pub fn stage_key<T: Serialize>(parts: &T) -> RunnerResult<String> {
    let json = serde_json::to_vec(&(CACHE_FORMAT, parts))
        .map_err(|e| RunnerError::Config(format!("hashing a stage configuration: {e}")))?;
    Ok(format!("{:016x}", fnv1a(&json)))
}

/// A seed derived from a base seed and labels (splitmix64 over the parts), so runs that differ in
/// task or seed get independent streams.
pub fn derive_seed(base: u64, parts: &[u64]) -> u64 {
    let mut x = base;
    for p in parts {
        x = splitmix(x ^ splitmix(*p));
    }
    x
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn file_err(path: &Path, message: impl std::fmt::Display) -> RunnerError {
    RunnerError::File {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

/// Writes `value` as pretty JSON, atomically.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> RunnerResult<()> {
    let bytes = serde_json::to_vec_pretty(value).map_err(|e| file_err(path, e))?;
    write_atomic(path, &bytes).map_err(|e| file_err(path, e))
}

/// Reads a JSON file; `None` if it does not exist, an error naming the file if it is malformed.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> RunnerResult<Option<T>> {
    match std::fs::read(path) {
        Ok(bytes) => serde_json::from_slice(&bytes)
            .map(Some)
            .map_err(|e| file_err(path, format!("malformed: {e}"))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(file_err(path, e)),
    }
}

/// Writes text atomically.
pub fn write_text(path: &Path, text: &str) -> RunnerResult<()> {
    write_atomic(path, text.as_bytes()).map_err(|e| file_err(path, e))
}

/// Creates a folder and its parents.
pub fn ensure_dir(path: &Path) -> RunnerResult<()> {
    std::fs::create_dir_all(path).map_err(|e| file_err(path, e))
}

/// An advisory lock on a stage or an episode, held until it is dropped: the operating
/// system's file lock (`flock`, through [`std::fs::File::lock`]) on a `.lock` file, so a
/// process that dies releases it, and a stale lock file locks nothing.
#[derive(Debug)]
pub struct WorkLock {
    _file: std::fs::File,
}

/// Takes the lock of `what` (a stage folder: its `.lock` inside; an episode file: the file's
/// name with `.lock`), waiting for another process that holds it, after saying so with
/// `note`. Two `mac-bench` processes on one run folder thus never compute the same stage or
/// episode at once; after the wait, the caller checks again whether the other finished it.
/// Where the file system refuses locks, `note` says so and the work goes on unlocked.
pub fn lock_work(what: &Path, note: impl Fn(&str)) -> RunnerResult<WorkLock> {
    let path = if what.extension().is_some_and(|e| e == "json") {
        what.with_extension("lock")
    } else {
        ensure_dir(what)?;
        what.join(".lock")
    };
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| file_err(&path, e))?;
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            note(&format!(
                "{}: another process is computing it; waiting for it",
                what.display()
            ));
            file.lock().map_err(|e| file_err(&path, e))?;
        }
        // A file system without working locks (some network mounts) must not stop a run: say
        // so and go on as before locks existed.
        Err(std::fs::TryLockError::Error(e)) => note(&format!(
            "{}: cannot lock ({e}); going on without the lock",
            path.display()
        )),
    }
    Ok(WorkLock { _file: file })
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Saves a dataset as safetensors (`states`, `actions`, `next_states`), atomically.
pub fn save_dataset(path: &Path, data: &Dataset) -> RunnerResult<()> {
    use safetensors::tensor::{Dtype, TensorView};
    let n = data.len();
    let parts = [
        ("states", f32_bytes(&data.states), data.state_dim),
        ("actions", f32_bytes(&data.actions), data.action_dim),
        ("next_states", f32_bytes(&data.next_states), data.state_dim),
    ];
    let views = parts
        .iter()
        .map(|(name, bytes, dim)| {
            TensorView::new(Dtype::F32, vec![n, *dim], bytes)
                .map(|v| (name.to_string(), v))
                .map_err(|e| file_err(path, e))
        })
        .collect::<RunnerResult<Vec<_>>>()?;
    let info = HashMap::from([("mac-rl".to_string(), "dataset".to_string())]);
    let bytes = safetensors::tensor::serialize(views, Some(info)).map_err(|e| file_err(path, e))?;
    write_atomic(path, &bytes).map_err(|e| file_err(path, e))
}

/// Loads a dataset saved by [`save_dataset`], checking its dimensions.
pub fn load_dataset(path: &Path, state_dim: usize, action_dim: usize) -> RunnerResult<Dataset> {
    let bytes = std::fs::read(path).map_err(|e| file_err(path, e))?;
    let st = safetensors::SafeTensors::deserialize(&bytes)
        .map_err(|e| file_err(path, format!("not a dataset file: {e}")))?;
    let get = |name: &str, dim: usize| -> RunnerResult<Vec<f32>> {
        let t = st
            .tensor(name)
            .map_err(|e| file_err(path, format!("tensor `{name}`: {e}")))?;
        if t.dtype() != safetensors::Dtype::F32 || t.shape().len() != 2 || t.shape()[1] != dim {
            return Err(file_err(
                path,
                format!(
                    "tensor `{name}` has shape {:?} / {:?}, expected (n, {dim}) f32",
                    t.shape(),
                    t.dtype()
                ),
            ));
        }
        Ok(t.data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    };
    let data = Dataset {
        state_dim,
        action_dim,
        states: get("states", state_dim)?,
        actions: get("actions", action_dim)?,
        next_states: get("next_states", state_dim)?,
    };
    if data.actions.len() / action_dim != data.len() || data.next_states.len() != data.states.len()
    {
        return Err(file_err(path, "tensors have different row counts"));
    }
    Ok(data)
}

/// The folder layout of one run.
#[derive(Debug, Clone)]
pub struct Layout {
    /// The run folder.
    pub out: PathBuf,
    /// The stage cache.
    pub cache: PathBuf,
}

impl Layout {
    /// Stage folder `cache/<family>/<stage>-<key>`.
    pub fn stage(&self, family: &str, stage: &str, key: &str) -> PathBuf {
        self.cache.join(family).join(format!("{stage}-{key}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_stable_and_sensitive() {
        // A fixed value guards against accidental changes of the key function, which would
        // silently invalidate every cache.
        assert_eq!(fnv1a(b"mac"), 0x080f_6619_176d_43a8);
        let a = stage_key(&("x", 1)).unwrap();
        assert_eq!(a, stage_key(&("x", 1)).unwrap());
        assert_ne!(a, stage_key(&("x", 2)).unwrap());
        assert_ne!(derive_seed(1, &[2, 3]), derive_seed(1, &[3, 2]));
    }

    #[test]
    fn dataset_round_trip_and_errors() {
        let dir = std::env::temp_dir().join(format!("mac-rl-store-{}", std::process::id()));
        let path = dir.join("d.safetensors");
        let mut d = Dataset::new(2, 1);
        d.push(&[1.0, 2.0], &[0.5], &[3.0, 4.0]);
        d.push(&[5.0, 6.0], &[-0.5], &[7.0, 8.0]);
        save_dataset(&path, &d).unwrap();
        assert_eq!(load_dataset(&path, 2, 1).unwrap(), d);
        let err = load_dataset(&path, 3, 1).unwrap_err().to_string();
        assert!(
            err.contains("d.safetensors") && err.contains("states"),
            "{err}"
        );
        std::fs::write(&path, b"garbage").unwrap();
        assert!(load_dataset(&path, 2, 1).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }
}

//! The SAC folder: `sac.json` plus safetensors data files, written atomically, checked on load.

use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand_chacha::ChaCha12Rng;
use serde::{Deserialize, Serialize};

use super::{
    History, SALT_TRAIN, Sac, SacConfig, SacError, SacNets, derive_seed, file_err, splitmix,
};
use crate::data::write_atomic;
use crate::env::BoxSpace;
use crate::nn::tensors::{Named, TensorMap, deserialize, serialize, take};
use crate::nn::{Adam, AdamState, NnError};
use crate::policy::replay::{ReplayBuffer, ReplayParts};

/// Name of the metadata file inside a SAC folder.
pub const META_FILE: &str = "sac.json";
/// Version of the folder layout this build writes (it reads 1 to 3; 2 adds the Adam moments, 3
/// the position of the training generator).
pub const FORMAT: u32 = 3;
pub(super) const WEIGHTS_PREFIX: &str = "sac-weights-";
const REPLAY_PREFIX: &str = "sac-replay-";

/// Reference to a data file in `sac.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct FileRef {
    pub(super) file: String,
    pub(super) bytes: u64,
    pub(super) checksum: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ReplayRef {
    #[serde(flatten)]
    file: FileRef,
    head: usize,
    capacity: usize,
    len: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SacMeta {
    pub(super) format: u32,
    pub(super) observation_dim: usize,
    pub(super) action_dim: usize,
    pub(super) action_low: Vec<f64>,
    pub(super) action_high: Vec<f64>,
    pub(super) config: SacConfig,
    pub(super) step: usize,
    pub(super) resets: usize,
    pub(super) updates: usize,
    pub(super) weights: FileRef,
    pub(super) replay: Option<ReplayRef>,
    pub(super) history: History,
    /// Adam step counts (format 2; the moments are tensors of the weights file).
    #[serde(default)]
    pub(super) adam_steps: Option<AdamSteps>,
    /// Position of the training generator in its stream, in 32-bit words, as a decimal string
    /// (it is a 68-bit number; format 3). Without it the stream restarts from a seed derived
    /// from the step, and a resumed run is not the uninterrupted one.
    #[serde(default)]
    pub(super) rng_word_pos: Option<String>,
}

/// Step counts of the four Adam optimisers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct AdamSteps {
    actor: u64,
    q1: u64,
    q2: u64,
    alpha: u64,
}

fn optimisers(n: &SacNets) -> [(&'static str, &Adam); 4] {
    [
        ("actor", &n.actor_opt),
        ("q1", &n.q1_opt),
        ("q2", &n.q2_opt),
        ("alpha", &n.alpha_opt),
    ]
}

fn optimisers_mut(n: &mut SacNets) -> [(&'static str, &mut Adam); 4] {
    [
        ("actor", &mut n.actor_opt),
        ("q1", &mut n.q1_opt),
        ("q2", &mut n.q2_opt),
        ("alpha", &mut n.alpha_opt),
    ]
}

/// A 64-bit checksum: every step is a bijection of the state for a fixed input word, so any
/// change confined to one 8-byte word is always detected.
fn checksum(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xCBF2_9CE4_8422_2325 ^ bytes.len() as u64;
    let mut chunks = bytes.chunks_exact(8);
    for c in &mut chunks {
        let mut w = [0u8; 8];
        w.copy_from_slice(c);
        h = (h.rotate_left(5) ^ u64::from_le_bytes(w)).wrapping_mul(0x517C_C1B7_2722_0A95);
    }
    let rest = chunks.remainder();
    if !rest.is_empty() {
        let mut w = [0u8; 8];
        w[..rest.len()].copy_from_slice(rest);
        h = (h.rotate_left(5) ^ u64::from_le_bytes(w)).wrapping_mul(0x517C_C1B7_2722_0A95);
    }
    splitmix(h)
}

impl Sac {
    /// Saves the learner (weights, counters, learning curve and the replay buffer) to `dir`.
    pub fn save(&self, dir: &Path) -> Result<(), SacError> {
        self.save_with(dir, true)
    }

    /// Saves the learner to `dir`, with or without the replay buffer.
    pub fn save_with(&self, dir: &Path, with_replay: bool) -> Result<(), SacError> {
        std::fs::create_dir_all(dir).map_err(|e| file_err(dir, format!("cannot create: {e}")))?;
        let n = &self.nets;
        let mut tensors: Vec<Named> = Vec::new();
        for (prefix, net) in [
            ("actor", &n.actor),
            ("q1", &n.q1),
            ("q2", &n.q2),
            ("q1_target", &n.q1_target),
            ("q2_target", &n.q2_target),
        ] {
            tensors.extend(net.named_tensors(prefix));
        }
        tensors.push(("log_alpha".into(), vec![1], vec![n.log_alpha]));
        for (name, opt) in optimisers(n) {
            let len = opt.len();
            tensors.push((format!("adam.{name}.m"), vec![len], opt.state.m.clone()));
            tensors.push((format!("adam.{name}.v"), vec![len], opt.state.v.clone()));
        }
        let adam_steps = Some(AdamSteps {
            actor: n.actor_opt.state.step,
            q1: n.q1_opt.state.step,
            q2: n.q2_opt.state.step,
            alpha: n.alpha_opt.state.step,
        });
        let weights_name = format!("{WEIGHTS_PREFIX}{:010}.safetensors", self.step);
        let weights = write_data(&dir.join(&weights_name), &weights_name, tensors)?;

        let replay = if with_replay && !self.replay.is_empty() {
            let p = self.replay.parts();
            let len = p.rewards.len();
            let (od, ad) = (p.observation_dim, p.action_dim);
            let tensors = vec![
                ("obs".to_string(), vec![len, od], p.obs),
                ("actions".to_string(), vec![len, ad], p.actions),
                ("rewards".to_string(), vec![len], p.rewards),
                ("next_obs".to_string(), vec![len, od], p.next_obs),
                ("terminated".to_string(), vec![len], p.terminated),
            ];
            let name = format!("{REPLAY_PREFIX}{:010}.safetensors", self.step);
            Some(ReplayRef {
                file: write_data(&dir.join(&name), &name, tensors)?,
                head: p.head,
                capacity: p.capacity,
                len,
            })
        } else {
            None
        };

        let meta = SacMeta {
            format: FORMAT,
            observation_dim: self.observation_dim,
            action_dim: self.action_dim,
            action_low: self.low.clone(),
            action_high: self.high.clone(),
            config: self.cfg.clone(),
            step: self.step,
            resets: self.resets,
            updates: self.updates,
            weights,
            replay,
            history: self.history.clone(),
            adam_steps,
            rng_word_pos: Some(self.rng.get_word_pos().to_string()),
        };
        let meta_path = dir.join(META_FILE);
        let json = serde_json::to_vec_pretty(&meta)
            .map_err(|e| file_err(&meta_path, format!("cannot encode: {e}")))?;
        write_atomic(&meta_path, &json)
            .map_err(|e| file_err(&meta_path, format!("cannot write: {e}")))?;
        remove_stale(dir, &meta);
        Ok(())
    }

    /// Loads a learner saved by [`Sac::save`], ready to continue training.
    pub fn load(dir: &Path) -> Result<Self, SacError> {
        let (meta, meta_path) = read_meta(dir)?;
        let space = BoxSpace {
            low: meta.action_low.clone(),
            high: meta.action_high.clone(),
        };
        let mut sac = Self::new(meta.observation_dim, &space, meta.config.clone())
            .map_err(|e| file_err(&meta_path, e.to_string()))?;
        let wpath = dir.join(&meta.weights.file);
        let mut tensors = read_data(&wpath, &meta.weights)?;
        let bad = |e: NnError| file_err(&wpath, e.to_string());
        let n = &mut sac.nets;
        for (prefix, net) in [
            ("actor", &mut n.actor),
            ("q1", &mut n.q1),
            ("q2", &mut n.q2),
            ("q1_target", &mut n.q1_target),
            ("q2_target", &mut n.q2_target),
        ] {
            net.load_named(&mut tensors, prefix).map_err(bad)?;
        }
        n.log_alpha = take(&mut tensors, "log_alpha", &[1]).map_err(bad)?[0];
        // Format 1 (older builds) saved no moments: those optimisers start afresh.
        if let Some(steps) = &meta.adam_steps {
            let counts = [steps.actor, steps.q1, steps.q2, steps.alpha];
            for ((name, opt), step) in optimisers_mut(n).into_iter().zip(counts) {
                let len = opt.len();
                let m = take(&mut tensors, &format!("adam.{name}.m"), &[len]).map_err(bad)?;
                let v = take(&mut tensors, &format!("adam.{name}.v"), &[len]).map_err(bad)?;
                opt.set_state(AdamState { step, m, v })
                    .map_err(|m| file_err(&wpath, m))?;
            }
        }

        if let Some(r) = &meta.replay {
            let rpath = dir.join(&r.file.file);
            let mut t = read_data(&rpath, &r.file)?;
            let mut get = |name: &str| -> Result<Vec<f32>, SacError> {
                let (_, v) = t
                    .remove(name)
                    .ok_or_else(|| file_err(&rpath, format!("tensor `{name}` is missing")))?;
                Ok(v)
            };
            let parts = ReplayParts {
                observation_dim: meta.observation_dim,
                action_dim: meta.action_dim,
                capacity: r.capacity,
                head: r.head,
                obs: get("obs")?,
                actions: get("actions")?,
                rewards: get("rewards")?,
                next_obs: get("next_obs")?,
                terminated: get("terminated")?,
            };
            if parts.rewards.len() != r.len {
                return Err(file_err(
                    &rpath,
                    format!(
                        "holds {} transitions, the metadata says {}",
                        parts.rewards.len(),
                        r.len
                    ),
                ));
            }
            if r.capacity != sac.cfg.buffer_capacity {
                return Err(file_err(
                    &rpath,
                    format!(
                        "capacity {} differs from the configuration's {}",
                        r.capacity, sac.cfg.buffer_capacity
                    ),
                ));
            }
            sac.replay = ReplayBuffer::from_parts(parts).map_err(|m| file_err(&rpath, m))?;
        }
        sac.step = meta.step;
        sac.resets = meta.resets;
        sac.updates = meta.updates;
        sac.history = meta.history;
        sac.rng = match &meta.rng_word_pos {
            Some(pos) => {
                let pos: u128 = pos.parse().map_err(|_| {
                    file_err(&meta_path, format!("rng_word_pos `{pos}` is not a number"))
                })?;
                let mut rng = ChaCha12Rng::seed_from_u64(derive_seed(sac.cfg.seed, SALT_TRAIN, 0));
                rng.set_word_pos(pos);
                rng
            }
            None => {
                ChaCha12Rng::seed_from_u64(derive_seed(sac.cfg.seed, SALT_TRAIN, meta.step as u64))
            }
        };
        Ok(sac)
    }
}

/// Serialises `tensors` to `path` atomically and returns its reference for `sac.json`.
fn write_data(path: &Path, name: &str, tensors: Vec<Named>) -> Result<FileRef, SacError> {
    let bytes =
        serialize(&tensors, None).map_err(|e| file_err(path, format!("cannot encode: {e}")))?;
    write_atomic(path, &bytes).map_err(|e| file_err(path, format!("cannot write: {e}")))?;
    Ok(FileRef {
        file: name.to_string(),
        bytes: bytes.len() as u64,
        checksum: format!("{:016x}", checksum(&bytes)),
    })
}

/// Reads a data file, checking its size and checksum before parsing it.
pub(super) fn read_data(path: &Path, r: &FileRef) -> Result<TensorMap, SacError> {
    let bytes = std::fs::read(path).map_err(|e| file_err(path, format!("cannot read: {e}")))?;
    if bytes.len() as u64 != r.bytes {
        return Err(file_err(
            path,
            format!(
                "has {} bytes, {} expected (truncated or overwritten)",
                bytes.len(),
                r.bytes
            ),
        ));
    }
    let sum = format!("{:016x}", checksum(&bytes));
    if sum != r.checksum {
        return Err(file_err(
            path,
            format!(
                "checksum {sum} differs from the recorded {} (corrupted)",
                r.checksum
            ),
        ));
    }
    deserialize(&bytes).map_err(|e| file_err(path, format!("not a valid safetensors file: {e}")))
}

pub(super) fn read_meta(dir: &Path) -> Result<(SacMeta, PathBuf), SacError> {
    let path = dir.join(META_FILE);
    let bytes = std::fs::read(&path).map_err(|e| file_err(&path, format!("cannot read: {e}")))?;
    let meta: SacMeta = serde_json::from_slice(&bytes)
        .map_err(|e| file_err(&path, format!("not a valid SAC metadata file: {e}")))?;
    if !(1..=FORMAT).contains(&meta.format) {
        return Err(file_err(
            &path,
            format!("format {} but this build reads 1 to {FORMAT}", meta.format),
        ));
    }
    if meta.action_low.len() != meta.action_dim || meta.action_high.len() != meta.action_dim {
        return Err(file_err(
            &path,
            format!(
                "{} actions but {} / {} bounds",
                meta.action_dim,
                meta.action_low.len(),
                meta.action_high.len()
            ),
        ));
    }
    let plain = |f: &str, prefix: &str| {
        f.starts_with(prefix)
            && f.ends_with(".safetensors")
            && !f.contains(['/', '\\'])
            && !f.contains("..")
    };
    let replay_ok = meta
        .replay
        .as_ref()
        .is_none_or(|r| plain(&r.file.file, REPLAY_PREFIX));
    if !plain(&meta.weights.file, WEIGHTS_PREFIX) || !replay_ok {
        return Err(file_err(
            &path,
            "data file names must be plain names inside the folder",
        ));
    }
    meta.config
        .validate()
        .map_err(|e| file_err(&path, e.to_string()))?;
    Ok((meta, path))
}

/// Deletes data files of older checkpoints (best effort: a leftover file is harmless).
fn remove_stale(dir: &Path, meta: &SacMeta) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let keep = [
        Some(meta.weights.file.as_str()),
        meta.replay.as_ref().map(|r| r.file.file.as_str()),
    ];
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let ours = (name.starts_with(WEIGHTS_PREFIX) || name.starts_with(REPLAY_PREFIX))
            && name.ends_with(".safetensors");
        if ours && !keep.contains(&Some(name)) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checksum_detects_single_byte_changes() {
        let data: Vec<u8> = (0..1000u32).map(|i| (i * 31 % 251) as u8).collect();
        let h = checksum(&data);
        for i in [0, 7, 8, 500, 999] {
            let mut d = data.clone();
            d[i] ^= 0x10;
            assert_ne!(checksum(&d), h, "byte {i}");
        }
        assert_ne!(checksum(&data[..999]), h);
    }
}

//! The files of a model stage's progress: REPTILE checkpoints (`partial-<iteration>`) and
//! aggregation rounds (`round-<r>`), each a model with a [`TrainProgress`] sidecar.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::{RunnerError, RunnerResult};

/// Sidecar of a REPTILE checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct TrainProgress {
    pub(super) iteration: usize,
    pub(super) seconds: f64,
    pub(super) losses: Vec<f32>,
}

/// The model file of aggregation round `r` (round 0: meta-training alone).
pub(super) fn round_file(r: usize) -> String {
    format!("round-{r:04}.safetensors")
}

/// The last aggregation round whose model and progress were saved.
pub(super) fn latest_round(dir: &Path) -> RunnerResult<Option<(usize, PathBuf)>> {
    let mut best = None;
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(None);
    };
    for e in entries.flatten() {
        let p = e.path();
        let Some(r) = p
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_prefix("round-")?.strip_suffix(".safetensors"))
            .and_then(|n| n.parse::<usize>().ok())
        else {
            continue;
        };
        if p.with_extension("json").exists() && best.as_ref().is_none_or(|(b, _)| r > *b) {
            best = Some((r, p));
        }
    }
    Ok(best)
}

/// The REPTILE checkpoint with the most iterations in `dir`, if any.
pub(super) fn latest_checkpoint(dir: &Path) -> RunnerResult<Option<(usize, PathBuf)>> {
    let mut best: Option<(usize, PathBuf)> = None;
    for (iter, path) in checkpoints(dir)? {
        if best.as_ref().is_none_or(|(b, _)| iter > *b) {
            best = Some((iter, path));
        }
    }
    Ok(best)
}

fn checkpoints(dir: &Path) -> RunnerResult<Vec<(usize, PathBuf)>> {
    let rd = match std::fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => {
            return Err(RunnerError::File {
                path: dir.to_path_buf(),
                message: e.to_string(),
            });
        }
    };
    let mut out = Vec::new();
    for entry in rd.flatten() {
        let path = entry.path();
        let Some(name) = path.file_name().and_then(|n| n.to_str()) else {
            continue;
        };
        if let Some(iter) = name
            .strip_prefix("partial-")
            .and_then(|r| r.strip_suffix(".safetensors"))
            .and_then(|n| n.parse::<usize>().ok())
        {
            out.push((iter, path));
        }
    }
    Ok(out)
}

/// Deletes REPTILE checkpoints older than iteration `keep` (all of them for `usize::MAX`).
pub(super) fn prune_checkpoints(dir: &Path, keep: usize) -> RunnerResult<()> {
    for (iter, path) in checkpoints(dir)? {
        if iter < keep || keep == usize::MAX {
            std::fs::remove_file(&path).ok();
            std::fs::remove_file(path.with_extension("json")).ok();
        }
    }
    Ok(())
}

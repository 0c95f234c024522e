//! The data stage: random-action (and optionally policy) rollouts in every meta-training task,
//! saved task by task so an interrupted collection resumes.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Instant;

use super::{Done, Pipeline, StageStatus};
use crate::report::TaskRecord;
use crate::shard::{Shard, StageKind};
use crate::store::{
    derive_seed, ensure_dir, load_dataset, lock_work, policy_fingerprint, read_json, save_dataset,
    stage_key, write_json,
};
use crate::{FamilyConfig, FamilySpec, RunnerError, RunnerResult};
use mac_rl::data::{CollectConfig, Dataset, collect_policy, collect_random};
use mac_rl::policy::SacPolicy;

/// A family's datasets, read from the cache only when a stage needs them (a meta-test shard
/// whose models are finished never does).
pub(super) struct LazyData {
    dir: PathBuf,
    tasks: usize,
    dims: (usize, usize),
    data: OnceLock<Vec<Dataset>>,
}

impl LazyData {
    fn task_file(dir: &Path, i: usize) -> PathBuf {
        dir.join(format!("task{i}.safetensors"))
    }

    pub(super) fn get(&self) -> RunnerResult<&[Dataset]> {
        if let Some(d) = self.data.get() {
            return Ok(d);
        }
        let (sd, ad) = self.dims;
        let loaded = (0..self.tasks)
            .map(|i| load_dataset(&Self::task_file(&self.dir, i), sd, ad))
            .collect::<RunnerResult<Vec<_>>>()?;
        Ok(self.data.get_or_init(move || loaded))
    }
}

impl Pipeline<'_, '_> {
    /// Collects (or reuses) the family's training data; the datasets load lazily.
    pub(super) fn data_stage(
        &self,
        name: &str,
        spec: &FamilySpec,
        cfg: &FamilyConfig,
        train: &[TaskRecord],
    ) -> RunnerResult<(LazyData, String)> {
        let started = Instant::now();
        let engine = self.train_engine(name, cfg)?;
        let (sd, ad) = (spec.task.observation_dim(), spec.task.action_dim());
        let pd = &cfg.policy_data;
        // The policy's files count only when rollouts use it; the key is unchanged when off.
        let policy_data = match (&pd.policy, pd.rollouts) {
            (Some(path), n) if n > 0 => Some((path.as_path(), pd, policy_fingerprint(path)?)),
            _ => None,
        };
        let key = stage_key(&(
            "data",
            engine.backend(),
            name,
            spec.task.name(),
            sd,
            ad,
            &cfg.data,
            train,
            (
                &self.run.provenance.code.version,
                &self.run.provenance.code.data,
            ),
            policy_data.as_ref().map(|(_, pd, fp)| (pd, fp)),
        ))?;
        let dir = self.layout.stage(name, "data", &key);
        let done_path = dir.join("done.json");
        let task_file = |i: usize| LazyData::task_file(&dir, i);
        let lazy = LazyData {
            dir: dir.clone(),
            tasks: train.len(),
            dims: (sd, ad),
            data: OnceLock::new(),
        };
        // Checked again once the stage's lock is held: another process may have finished it.
        let mut lock = None;
        loop {
            let done = match read_json::<Done>(&done_path)? {
                Some(d) => self.trusted(&format!("{name} · data"), &done_path, d)?,
                None => None,
            };
            if let Some(done) = done {
                self.record_reused(name, "data", &key, started, &done)?;
                return Ok((lazy, key));
            }
            if self.scope.survey() {
                self.record_missing(Shard::stage(StageKind::Data, name), "data", &key)?;
                return Ok((lazy, key));
            }
            if lock.is_some() {
                break;
            }
            lock = Some(lock_work(&dir, |l| self.observer().note(l))?);
        }
        ensure_dir(&dir)?;
        let policy = match &policy_data {
            Some((path, pd, _)) => {
                let p = SacPolicy::load(path).map_err(|e| RunnerError::File {
                    path: path.to_path_buf(),
                    message: format!("policy_data.policy: {e}"),
                })?;
                Some((p, pd.rollouts, pd.noise))
            }
            None => None,
        };
        let extra = policy.as_ref().map_or(0, |(_, n, _)| *n);
        let per_task = (cfg.data.rollouts + extra) as u64;
        let bar = self
            .observer()
            .stage(&format!("{name} · data"), per_task * train.len() as u64);
        let mut data = Vec::with_capacity(train.len());
        let mut resumed = false;
        let mut work = 0.0;
        for (i, t) in train.iter().enumerate() {
            let path = task_file(i);
            let side = dir.join(format!("task{i}.json"));
            let side_done = match read_json::<Done>(&side)? {
                Some(d) => self.trusted(&format!("{name} · data"), &side, d)?,
                None => None,
            };
            if let (true, Some(done)) = (path.exists(), side_done) {
                data.push(load_dataset(&path, sd, ad)?);
                work += done.seconds;
                resumed = true;
                bar.set((i as u64 + 1) * per_task);
                continue;
            }
            self.check_interrupt()?;
            let t0 = Instant::now();
            bar.message(&t.name);
            let mut built = engine.make(name, &t.params)?;
            let collect = CollectConfig {
                seed: derive_seed(cfg.data.seed, &[i as u64]),
                ..cfg.data.clone()
            };
            let env_err = |source| RunnerError::Env {
                family: name.to_string(),
                task: t.name.clone(),
                source: Box::new(source),
            };
            let mut d = collect_random(built.env.as_mut(), &collect, |r, _| {
                bar.set(i as u64 * per_task + r as u64);
            })
            .map_err(env_err)?;
            if let Some((policy, rollouts, noise)) = &policy {
                let collect = CollectConfig {
                    rollouts: *rollouts,
                    seed: derive_seed(cfg.data.seed, &[i as u64, 1]),
                    ..cfg.data.clone()
                };
                let done = cfg.data.rollouts as u64;
                let p = collect_policy(built.env.as_mut(), policy, *noise, &collect, |r, _| {
                    bar.set(i as u64 * per_task + done + r as u64);
                })
                .map_err(env_err)?;
                d.extend(&p);
            }
            save_dataset(&path, &d)?;
            let secs = t0.elapsed().as_secs_f64();
            work += secs;
            let file = format!("task{i}.safetensors");
            write_json(
                &side,
                &Done::new(secs, format!("{} transitions", d.len())).sealing(&dir, &[file])?,
            )?;
            data.push(d);
        }
        let total: usize = data.iter().map(Dataset::len).sum();
        bar.finish(&format!("{total} transitions"));
        let files: Vec<String> = (0..train.len())
            .map(|i| format!("task{i}.safetensors"))
            .collect();
        write_json(
            &done_path,
            &Done::new(work, format!("{total} transitions")).sealing(&dir, &files)?,
        )?;
        let status = if resumed {
            StageStatus::Resumed
        } else {
            StageStatus::Computed
        };
        let secs = started.elapsed().as_secs_f64();
        self.record(
            name,
            "data",
            &key,
            status,
            secs,
            work,
            &format!("{total} transitions"),
        )?;
        let _ = lazy.data.set(data);
        Ok((lazy, key))
    }
}

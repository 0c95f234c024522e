//! The reference stage: the reference task's policy (the backend's built-in controller, a saved
//! SAC folder, or SAC trained here with checkpoints), checked against the task's dimensions.

use std::ops::ControlFlow;
use std::sync::Arc;
use std::time::Instant;

use super::{Done, Pipeline, StageStatus};
use crate::report::TaskRecord;
use crate::shard::{Shard, StageKind};
use crate::store::{
    derive_seed, ensure_dir, lock_work, policy_fingerprint, read_json, stage_key, write_json,
};
use crate::{FamilyConfig, FamilySpec, ReferenceKind, RunnerError, RunnerResult};
use mac_rl::policy::{Policy, Sac, SacPolicy, TrainConfig, TrainEvent, evaluate};

impl Pipeline<'_, '_> {
    /// Builds, loads or trains (or reuses) the family's reference policy.
    pub(super) fn reference_stage(
        &self,
        name: &str,
        spec: &FamilySpec,
        cfg: &FamilyConfig,
        reference: &TaskRecord,
    ) -> RunnerResult<(Option<Arc<dyn Policy>>, String)> {
        let started = Instant::now();
        let rc = &cfg.reference;
        // SAC trains on the training engine (the run's, unless `transfer` names another).
        let engine = self.train_engine(name, cfg)?;
        // Evaluation settings do not change the policy, so they are not part of the key.
        let parts = (
            "reference",
            engine.backend(),
            name,
            spec.task.name(),
            reference,
            (rc.kind, &rc.load, rc.steps, &rc.sac),
            (
                &self.run.provenance.code.version,
                &self.run.provenance.code.reference,
            ),
        );
        // A loaded policy is its files: they are the key (a replaced file recomputes the
        // meta-tests), and the preset's SAC training fields, which do not shape it, are not.
        // A trained one keeps the key it always had, so its cache stays valid.
        let key = match (rc.kind, &rc.load) {
            (ReferenceKind::Sac, Some(path)) => stage_key(&(
                (
                    parts.0,
                    parts.1,
                    parts.2,
                    parts.3,
                    parts.4,
                    (rc.kind, path),
                    parts.6,
                ),
                policy_fingerprint(path)?,
            ))?,
            _ => stage_key(&parts)?,
        };
        let fail = |message: String| RunnerError::Reference {
            family: name.to_string(),
            message,
        };
        if self.scope.survey() {
            match (rc.kind, &rc.load) {
                (ReferenceKind::Sac, None) => {
                    let dir = self.layout.stage(name, "reference", &key);
                    match read_json::<Done>(&dir.join("done.json"))? {
                        Some(done) => {
                            self.record_reused(name, "reference", &key, started, &done)?
                        }
                        None => self.record_missing(
                            Shard::stage(StageKind::Reference, name),
                            "reference",
                            &key,
                        )?,
                    }
                }
                (kind, load) => {
                    let detail = match (kind, load) {
                        (ReferenceKind::Sac, Some(path)) => {
                            format!("SAC policy loaded from {}", path.display())
                        }
                        _ => "built-in controller".to_string(),
                    };
                    let status = StageStatus::Loaded;
                    self.record(name, "reference", &key, status, 0.0, 0.0, &detail)?;
                }
            }
            return Ok((None, key));
        }
        let (policy, status, work, detail): (Arc<dyn Policy>, _, _, _) = match (rc.kind, &rc.load) {
            (ReferenceKind::Builtin, _) => {
                let p = self.run.factory.builtin_reference(name).ok_or_else(|| {
                    fail(format!(
                        "the {} backend has no built-in reference controller for {name}; \
                         use reference.kind = \"sac\"",
                        self.run.factory.backend()
                    ))
                })?;
                (
                    p,
                    StageStatus::Loaded,
                    0.0,
                    "built-in controller".to_string(),
                )
            }
            (ReferenceKind::Sac, Some(path)) => {
                let p = SacPolicy::load(path).map_err(|e| fail(e.to_string()))?;
                let detail = format!("SAC policy loaded from {}", path.display());
                (
                    Arc::new(p) as Arc<dyn Policy>,
                    StageStatus::Loaded,
                    0.0,
                    detail,
                )
            }
            (ReferenceKind::Sac, None) => {
                let (p, status, work, detail) = self
                    .train_sac(name, cfg, reference, &key)
                    .map_err(|e| match e {
                        RunnerError::Interrupted => e,
                        RunnerError::Reference { .. } => e,
                        other => fail(other.to_string()),
                    })?;
                (Arc::new(p) as Arc<dyn Policy>, status, work, detail)
            }
        };
        if policy.observation_dim() != spec.task.observation_dim()
            || policy.action_dim() != spec.task.action_dim()
        {
            return Err(fail(format!(
                "the policy maps {} → {} values but the task has {} observations and {} actions",
                policy.observation_dim(),
                policy.action_dim(),
                spec.task.observation_dim(),
                spec.task.action_dim()
            )));
        }
        let secs = started.elapsed().as_secs_f64();
        self.record(name, "reference", &key, status, secs, work, &detail)?;
        Ok((Some(policy), key))
    }

    /// Trains SAC on the reference task (resuming its checkpoint), then evaluates it.
    fn train_sac(
        &self,
        name: &str,
        cfg: &FamilyConfig,
        reference: &TaskRecord,
        key: &str,
    ) -> RunnerResult<(SacPolicy, StageStatus, f64, String)> {
        let rc = &cfg.reference;
        let fail = |message: String| RunnerError::Reference {
            family: name.to_string(),
            message,
        };
        let dir = self.layout.stage(name, "reference", key);
        let sac_dir = dir.join("sac");
        let done_path = dir.join("done.json");
        let progress_path = dir.join("progress.json");
        // Checked again once the stage's lock is held: another process may have finished it.
        let mut lock = None;
        loop {
            let done = match read_json::<Done>(&done_path)? {
                Some(d) => {
                    let t = self.trusted(&format!("{name} · reference"), &done_path, d)?;
                    if t.is_none() {
                        // From scratch: the SAC state left beside a damaged file would resume
                        // into other bytes than the run that wrote it.
                        std::fs::remove_dir_all(&sac_dir).ok();
                    }
                    t
                }
                None => None,
            };
            if let Some(done) = done {
                let p = SacPolicy::load(&sac_dir).map_err(|e| fail(e.to_string()))?;
                return Ok((p, StageStatus::Reused, done.seconds, done.detail));
            }
            if lock.is_some() {
                break;
            }
            lock = Some(lock_work(&dir, |l| self.observer().note(l))?);
        }
        ensure_dir(&sac_dir)?;
        let mut built = self
            .train_engine(name, cfg)?
            .make(name, &reference.params)?;
        let env = built.env.as_mut();
        let mut sac = Sac::resume_or_new(
            &sac_dir,
            env.observation_dim(),
            env.action_space(),
            rc.sac.clone(),
        )
        .map_err(|e| fail(e.to_string()))?;
        let start = sac.step();
        let prior = read_json::<Done>(&progress_path)?.map_or(0.0, |d| d.seconds);
        let tc = TrainConfig {
            total_steps: rc.steps,
            checkpoint_every: cfg.checkpoints.sac_every,
            checkpoint_dir: Some(sac_dir.clone()),
            save_replay: rc.save_replay,
            eval_every: 0,
            ..TrainConfig::default()
        };
        let observer = self.observer();
        let bar = observer.stage(&format!("{name} · SAC reference"), rc.steps as u64);
        bar.set(start as u64);
        let t0 = Instant::now();
        let mut interrupted = false;
        let mut last = String::new();
        let mut write_err = None;
        sac.train(env, &tc, |ev| {
            match ev {
                TrainEvent::Step { step, .. } => {
                    bar.set(*step as u64);
                    if observer.interrupted() {
                        interrupted = true;
                        return ControlFlow::Break(());
                    }
                }
                TrainEvent::Episode(rec) => {
                    last = format!("episode {} return {:.1}", rec.episode, rec.total_reward);
                    bar.message(&last);
                }
                TrainEvent::Checkpoint { step, .. } => {
                    let done = Done::new(
                        prior + t0.elapsed().as_secs_f64(),
                        format!("checkpoint at step {step}"),
                    );
                    if let Err(e) = write_json(&progress_path, &done) {
                        write_err = Some(e);
                        return ControlFlow::Break(());
                    }
                }
                _ => {}
            }
            ControlFlow::Continue(())
        })
        .map_err(|e| fail(e.to_string()))?;
        if let Some(e) = write_err {
            return Err(e);
        }
        let work = prior + t0.elapsed().as_secs_f64();
        if interrupted {
            // Keep what was learnt since the last periodic checkpoint.
            sac.save_with(&sac_dir, rc.save_replay)
                .map_err(|e| fail(e.to_string()))?;
            write_json(
                &progress_path,
                &Done::new(work, format!("interrupted at step {}", sac.step())),
            )?;
            return Err(RunnerError::Interrupted);
        }
        let policy = sac.policy().map_err(|e| fail(e.to_string()))?;
        let detail = if rc.eval_episodes > 0 {
            let returns = evaluate(
                &policy,
                env,
                rc.eval_episodes,
                derive_seed(rc.sac.seed, &[0xE7A1]),
                rc.eval_max_steps,
            )
            .map_err(|e| fail(e.to_string()))?;
            let mean = returns.iter().sum::<f64>() / returns.len().max(1) as f64;
            format!(
                "SAC {} steps; deterministic return in the reference task {mean:.1} (episodes {:?})",
                rc.steps,
                returns
                    .iter()
                    .map(|r| format!("{r:.1}"))
                    .collect::<Vec<_>>()
            )
        } else {
            format!("SAC {} steps", rc.steps)
        };
        bar.finish(&detail);
        let mut files = Vec::new();
        for e in std::fs::read_dir(&sac_dir).map_err(|e| RunnerError::File {
            path: sac_dir.clone(),
            message: e.to_string(),
        })? {
            let e = e.map_err(|e| RunnerError::File {
                path: sac_dir.clone(),
                message: e.to_string(),
            })?;
            if e.path().is_file() {
                files.push(format!("sac/{}", e.file_name().to_string_lossy()));
            }
        }
        files.sort();
        write_json(
            &done_path,
            &Done::new(work, detail.clone()).sealing(&dir, &files)?,
        )?;
        let status = if start > 0 {
            StageStatus::Resumed
        } else {
            StageStatus::Computed
        };
        Ok((policy, status, work, detail))
    }
}

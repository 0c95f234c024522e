//! The model stages: REPTILE meta-training of the plain MLP (RMPC) and of the ENN (FMPC, MAC),
//! checkpointed and resumable, then the optional aggregation rounds.

use std::sync::Arc;
use std::time::Instant;

use super::checkpoints::{
    TrainProgress, latest_checkpoint, latest_round, prune_checkpoints, round_file,
};
use super::data::LazyData;
use super::{Done, Pipeline, StageStatus, mpc_of};
use crate::shard::{Shard, StageKind};
use crate::store::{ensure_dir, lock_work, read_json, stage_key, write_json};
use crate::{FamilyConfig, FamilySpec, Method, RunnerError, RunnerResult};
use mac_rl::data::Dataset;
use mac_rl::meta::reptile_train;
use mac_rl::model::{
    AdaptConfig, DynamicsModel, Ensemble, ModelConfig, NeuralModel, bootstrap, member_seed,
};
use mac_rl::planner::{Mac, MacConfig, PlanError};
use mac_rl::policy::Policy;
use mac_rl::task::Task;

/// Which trained model a method runs on.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum ModelKind {
    Mlp,
    Enn,
    /// Member `k` of the ENN ensemble: the ENN with seeds derived from `k`, trained on its own
    /// bootstrap of the data.
    Member(usize),
}

impl ModelKind {
    pub(super) fn name(self) -> String {
        match self {
            ModelKind::Mlp => "mlp".into(),
            ModelKind::Enn => "enn".into(),
            ModelKind::Member(k) => format!("enn-member{k}"),
        }
    }

    pub(super) fn stage(self) -> StageKind {
        match self {
            ModelKind::Mlp => StageKind::Mlp,
            ModelKind::Enn => StageKind::Enn,
            ModelKind::Member(_) => StageKind::Ensemble,
        }
    }

    /// The MPC method that plans with this model (its planner drives aggregation rounds).
    pub(super) fn method(self) -> Method {
        match self {
            ModelKind::Mlp => Method::Rmpc,
            ModelKind::Enn => Method::Fmpc,
            ModelKind::Member(_) => Method::FmpcEnsemble,
        }
    }
}

impl Pipeline<'_, '_> {
    /// Meta-trains (or reuses, or resumes) the `kind` model on the family's data.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn model_stage(
        &self,
        name: &str,
        spec: &FamilySpec,
        cfg: &FamilyConfig,
        kind: ModelKind,
        data: &LazyData,
        data_key: &str,
    ) -> RunnerResult<(Option<NeuralModel>, String)> {
        let started = Instant::now();
        let stage = format!("model {}", kind.name());
        let member = match kind {
            ModelKind::Member(k) => Some(k),
            _ => None,
        };
        let mcfg = ModelConfig {
            embedding_dim: match kind {
                ModelKind::Mlp => 0,
                ModelKind::Enn | ModelKind::Member(_) => cfg.model.embedding_dim,
            },
            seed: member.map_or(cfg.model.seed, |k| member_seed(cfg.model.seed, k)),
            adapt: AdaptConfig::default(),
            ..cfg.model.clone()
        };
        let reptile = match member {
            Some(k) => Ensemble::member_reptile(&cfg.reptile, k),
            None => cfg.reptile.clone(),
        };
        let ensemble = cfg.ensemble_config();
        let code = &self.run.provenance.code;
        let ag = &cfg.aggregate;
        let mpc = mpc_of(cfg, kind.method())?;
        let base = (
            "model",
            data_key,
            kind.name(),
            &mcfg,
            &reptile,
            (&code.version, &code.model),
        );
        // Without aggregation the key is what it was before aggregation existed. With it, the
        // planner, the adaptation and all their code shape the data. A member's key holds its
        // bootstrap draw, not the ensemble's size: a larger ensemble reuses the smaller one's.
        let key = if let Some(k) = member {
            stage_key(&(base, ("bootstrap", ensemble.bootstrap, ensemble.seed, k)))?
        } else if ag.rounds == 0 {
            stage_key(&base)?
        } else {
            stage_key(&(base, ag, mpc.planner(mpc.seed), &cfg.adapt, &code.metatest))?
        };
        let dir = self
            .layout
            .stage(name, &format!("model-{}", kind.name()), &key);
        let final_path = dir.join("model.safetensors");
        let done_path = dir.join("done.json");
        // Checked again once the stage's lock is held: another process may have finished it.
        let mut lock = None;
        loop {
            let done = match read_json::<Done>(&done_path)? {
                Some(d) => self.trusted(&format!("{name} · {stage}"), &done_path, d)?,
                None => None,
            };
            if let Some(done) = done {
                let model = if self.scope.survey() {
                    None
                } else {
                    Some(NeuralModel::load(&final_path)?)
                };
                self.record_reused(name, &stage, &key, started, &done)?;
                return Ok((model, key));
            }
            if self.scope.survey() {
                self.record_missing(Shard::stage(kind.stage(), name), &stage, &key)?;
                return Ok((None, key));
            }
            if lock.is_some() {
                break;
            }
            lock = Some(lock_work(&dir, |l| self.observer().note(l))?);
        }
        let data = data.get()?;
        let drawn;
        let data: &[Dataset] = match member {
            Some(k) if ensemble.bootstrap => {
                drawn = bootstrap(data, member_seed(ensemble.seed, k));
                &drawn
            }
            _ => data,
        };
        ensure_dir(&dir)?;
        let (sd, ad) = (spec.task.observation_dim(), spec.task.action_dim());
        let latest = latest_checkpoint(&dir)?;
        let round = if ag.rounds > 0 {
            latest_round(&dir)?
        } else {
            None
        };
        let (mut model, start, mut losses, prior) = match (&round, &latest) {
            (Some((_, path)), _) => {
                let p: TrainProgress =
                    read_json(&path.with_extension("json"))?.ok_or_else(|| RunnerError::File {
                        path: path.clone(),
                        message: "aggregation round without its progress file".into(),
                    })?;
                (
                    NeuralModel::load(path)?,
                    cfg.reptile.iterations,
                    p.losses,
                    p.seconds,
                )
            }
            (None, Some((iter, path))) => {
                let p: TrainProgress =
                    read_json(&path.with_extension("json"))?.unwrap_or(TrainProgress {
                        iteration: *iter,
                        seconds: 0.0,
                        losses: Vec::new(),
                    });
                (NeuralModel::load(path)?, *iter, p.losses, p.seconds)
            }
            (None, None) => (
                NeuralModel::new(sd, ad, data.len(), mcfg)?,
                0,
                Vec::new(),
                0.0,
            ),
        };
        let total = cfg.reptile.iterations;
        let bar = self.observer().stage(
            &format!("{name} · REPTILE {}", kind.name().to_uppercase()),
            total as u64,
        );
        bar.set(start as u64);
        let every = cfg.checkpoints.reptile_every;
        let keep_all = cfg.checkpoints.keep_reptile;
        let t0 = Instant::now();
        let mut failure: Option<RunnerError> = None;
        let mut interrupted = false;
        let observer = self.observer();
        // Resuming an aggregation round: meta-training itself is done.
        let meta_done = round.is_some();
        if !meta_done {
            reptile_train(&mut model, data, &reptile, start, |m, p| {
                losses.push(p.loss);
                bar.set(p.iteration as u64);
                if p.iteration % 10 == 0 || p.iteration == p.iterations {
                    bar.message(&format!("loss {:.4}", p.loss));
                }
                let stop = observer.interrupted();
                let due = every > 0 && p.iteration % every == 0 && p.iteration < p.iterations;
                if due || (stop && p.iteration < p.iterations) {
                    let path = dir.join(format!("partial-{:09}.safetensors", p.iteration));
                    let progress = TrainProgress {
                        iteration: p.iteration,
                        seconds: prior + t0.elapsed().as_secs_f64(),
                        losses: losses.clone(),
                    };
                    let saved = m
                        .save(&path)
                        .map_err(RunnerError::from)
                        .and_then(|()| write_json(&path.with_extension("json"), &progress))
                        .and_then(|()| {
                            if keep_all {
                                Ok(())
                            } else {
                                prune_checkpoints(&dir, p.iteration)
                            }
                        });
                    if let Err(e) = saved {
                        failure = Some(e);
                        return false;
                    }
                }
                if stop {
                    interrupted = true;
                    return false;
                }
                true
            })?;
        }
        if let Some(e) = failure {
            return Err(e);
        }
        if interrupted {
            return Err(RunnerError::Interrupted);
        }
        let last = losses.last().copied().unwrap_or(f32::NAN);
        bar.finish(&format!("final loss {last:.4}"));
        if ag.rounds > 0 {
            let first = match round {
                Some((r, _)) => r + 1,
                None => {
                    // Meta-training is round 0: an interruption later does not repeat it.
                    let path = dir.join(round_file(0));
                    model.save(&path)?;
                    write_json(
                        &path.with_extension("json"),
                        &TrainProgress {
                            iteration: total,
                            seconds: prior + t0.elapsed().as_secs_f64(),
                            losses: losses.clone(),
                        },
                    )?;
                    1
                }
            };
            let spent = || prior + t0.elapsed().as_secs_f64();
            self.aggregate(
                (name, spec, cfg, kind),
                &mut model,
                data,
                &dir,
                first,
                &spent,
                &mut losses,
            )?;
        }
        let work = prior + t0.elapsed().as_secs_f64();
        let last = losses.last().copied().unwrap_or(f32::NAN);
        model.save(&final_path)?;
        write_json(
            &dir.join("losses.json"),
            &TrainProgress {
                iteration: total + ag.rounds * ag.iterations,
                seconds: work,
                losses,
            },
        )?;
        write_json(
            &done_path,
            &Done::new(work, format!("final inner loss {last}"))
                .sealing(&dir, &["model.safetensors".to_string()])?,
        )?;
        if !keep_all {
            prune_checkpoints(&dir, usize::MAX)?;
        }
        let status = if start > 0 {
            StageStatus::Resumed
        } else {
            StageStatus::Computed
        };
        let secs = started.elapsed().as_secs_f64();
        self.record(
            name,
            &stage,
            &key,
            status,
            secs,
            work,
            &format!("final inner loss {last}"),
        )?;
        Ok((Some(model), key))
    }
}

/// A trained model a meta-test runs on: one network, or the ensemble of the methods beyond the
/// paper.
#[derive(Clone, Copy)]
pub(super) enum Trained<'a> {
    Single(&'a NeuralModel),
    Ensemble(&'a Ensemble),
}

impl<'a> Trained<'a> {
    /// The model behind the [`DynamicsModel`] contract.
    pub(super) fn dynamics(self) -> &'a dyn DynamicsModel {
        match self {
            Trained::Single(m) => m,
            Trained::Ensemble(e) => e,
        }
    }

    /// MAC on this model, its reference context the reference task's embedding (every
    /// member's, for the ensemble).
    pub(super) fn mac(
        self,
        cfg: MacConfig,
        task: Arc<dyn Task>,
        policy: Arc<dyn Policy>,
        reference_task: usize,
    ) -> Result<Mac, PlanError> {
        match self {
            Trained::Single(m) => Mac::for_model(cfg, task, policy, m, reference_task),
            Trained::Ensemble(e) => Mac::for_ensemble(cfg, task, policy, e, reference_task),
        }
    }
}

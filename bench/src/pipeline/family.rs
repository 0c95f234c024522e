//! A family's pass: its checks, then its stages in order (data, the two models beside the
//! reference policy, the meta-tests), into the outcome the reports read.

use std::collections::BTreeMap;

use rayon::prelude::*;

use super::model::{ModelKind, Trained};
use super::{Pipeline, poisoned};
use crate::report::FamilyOutcome;
use crate::shard::{Scope, StageKind};
use crate::{EpisodeResult, Method, RunnerError, RunnerResult, Split};
use mac_rl::model::{Ensemble, EnsembleConfig, NeuralModel};

impl Pipeline<'_, '_> {
    /// Runs (or surveys) every stage of family `name` within the pass's scope.
    pub(super) fn family(&self, name: &str) -> RunnerResult<FamilyOutcome> {
        let cfg = self.run.config.resolve(name)?;
        let mut spec = self.run.factory.family(name)?;
        if cfg.test.split == Split::Validation {
            // Validation tasks follow the test tasks: episodes and reports index them as such.
            let extra = std::mem::take(&mut spec.validation);
            spec.family.test.extend(extra);
        }
        let fam = &spec.family;
        let n_train = fam.train.len();
        if n_train == 0 || fam.test.is_empty() {
            return Err(RunnerError::Config(format!(
                "family {name} has {n_train} training and {} test tasks; it needs at least one of each",
                fam.test.len()
            )));
        }
        if let Some(&bad) = cfg.test.tasks.iter().find(|&&t| t >= fam.test.len()) {
            return Err(RunnerError::Config(format!(
                "family {name}: test.tasks lists task {bad} but the family has {} test tasks (0..{})",
                fam.test.len(),
                fam.test.len()
            )));
        }
        if cfg.adapt.default_task >= n_train {
            return Err(RunnerError::Config(format!(
                "family {name}: adapt.default_task = {} but there are {n_train} training tasks",
                cfg.adapt.default_task
            )));
        }
        let reference_index = fam.reference_index();
        let methods = cfg.test.methods.clone();
        if methods.iter().any(|m| m.uses_reference_embedding()) && reference_index.is_none() {
            return Err(RunnerError::Config(format!(
                "family {name}: MAC needs the reference task `{}` among the training tasks (its \
                 embedding predicts the reference behaviour)",
                fam.reference.name
            )));
        }
        let train = self.task_records(name, &fam.train)?;
        let test = self.task_records(name, &fam.test)?;
        let reference = self
            .task_records(name, std::slice::from_ref(&fam.reference))?
            .remove(0);

        if let Scope::Shard(s) = self.scope {
            if let Some(m) = s.method.filter(|m| !methods.contains(m)) {
                return Err(RunnerError::Config(format!(
                    "--method {}: family {name} runs {}",
                    m.as_str(),
                    methods
                        .iter()
                        .map(|m| m.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            }
            if let Some(t) = s.task.filter(|t| *t >= fam.test.len()) {
                return Err(RunnerError::Config(format!(
                    "--task {t}: family {name} has {} test tasks",
                    fam.test.len()
                )));
            }
            if let Some(seed) = s.seed.filter(|x| !cfg.test.env_seeds().contains(x)) {
                return Err(RunnerError::Config(format!(
                    "--seed {seed}: family {name} runs seeds {:?}",
                    cfg.test.env_seeds()
                )));
            }
        }
        let scope = self.scope;
        // Only the models read the data (the reference alone needs none).
        let needs_data = methods
            .iter()
            .any(|m| m.uses_enn() || m.uses_mlp() || m.uses_ensemble());
        let data = if needs_data && scope.visits(StageKind::Data, &methods) {
            Some(self.data_stage(name, &spec, &cfg, &train)?)
        } else {
            None
        };
        // The REPTILE models (the two of Table I and the ensemble's members) and the SAC
        // reference do not depend on each other: all train side by side on rayon's pool
        // (results do not depend on the thread count).
        type Models = BTreeMap<String, (Option<NeuralModel>, String)>;
        let ensemble = cfg.ensemble_config();
        let train_models = || -> RunnerResult<Models> {
            let Some((data, data_key)) = &data else {
                return Ok(BTreeMap::new());
            };
            let mut kinds = vec![ModelKind::Mlp, ModelKind::Enn];
            if methods.iter().any(|m| m.uses_ensemble()) {
                kinds.extend((0..ensemble.members).map(ModelKind::Member));
            }
            let trained = kinds
                .into_par_iter()
                .map(|kind| -> RunnerResult<Option<(String, _)>> {
                    let needed = methods.iter().any(|m| match kind {
                        ModelKind::Mlp => m.uses_mlp(),
                        ModelKind::Enn => m.uses_enn(),
                        ModelKind::Member(_) => m.uses_ensemble(),
                    });
                    if !(needed && scope.visits(kind.stage(), &methods)) {
                        return Ok(None);
                    }
                    let (mut model, key) =
                        self.model_stage(name, &spec, &cfg, kind, data, data_key)?;
                    if let Some(model) = &mut model {
                        *model.adapt_config_mut() = cfg.adapt.clone();
                    }
                    Ok(Some((kind.name(), (model, key))))
                })
                .collect::<RunnerResult<Vec<_>>>()?;
            Ok(trained.into_iter().flatten().collect())
        };
        let train_reference = || {
            if methods.iter().any(|m| m.uses_reference())
                && scope.visits(StageKind::Reference, &methods)
            {
                self.reference_stage(name, &spec, &cfg, &reference)
                    .map(Some)
            } else {
                Ok(None)
            }
        };
        let (models, reference_policy) = rayon::join(train_models, train_reference);
        let (mut models, reference_policy) = (models?, reference_policy?);
        drop(data);
        let ensemble = self.join_members(&mut models, &ensemble)?;
        let tasks: Vec<usize> = if cfg.test.tasks.is_empty() {
            (0..fam.test.len()).collect()
        } else {
            cfg.test.tasks.clone()
        };
        let mut episodes: BTreeMap<Method, Vec<EpisodeResult>> = BTreeMap::new();
        for &method in &methods {
            if !scope.visits(StageKind::Metatest, &methods) || !scope.covers_episode_of(method) {
                continue;
            }
            // The reference alone runs without a model; its episodes are keyed by the
            // reference's own key (in the planner part).
            let (model, model_key) = if method.uses_ensemble() {
                let Some((model, key)) = &ensemble else {
                    return Err(RunnerError::Config(format!(
                        "internal: no ensemble for {method}"
                    )));
                };
                (model.as_ref().map(Trained::Ensemble), key.as_str())
            } else if method.uses_enn() || method.uses_mlp() {
                let kind = if method.uses_enn() {
                    ModelKind::Enn
                } else {
                    ModelKind::Mlp
                };
                let Some((model, model_key)) = models.get(&kind.name()) else {
                    return Err(RunnerError::Config(format!(
                        "internal: no {} model for {method}",
                        kind.name()
                    )));
                };
                (model.as_ref().map(Trained::Single), model_key.as_str())
            } else {
                (None, "")
            };
            let eps = self.metatest_stage(
                name,
                &spec,
                &cfg,
                method,
                model,
                model_key,
                reference_policy.as_ref(),
                reference_index.unwrap_or(0),
                &tasks,
                &test,
            )?;
            if !eps.is_empty() {
                episodes.insert(method, eps);
            }
        }
        let stage_keys = self
            .stages
            .lock()
            .map_err(|_| poisoned())?
            .iter()
            .filter(|s| s.family == name)
            .map(|s| (s.stage.clone(), s.key.clone()))
            .collect();
        Ok(FamilyOutcome {
            name: name.to_string(),
            config: cfg,
            task_name: spec.task.name().to_string(),
            train,
            test,
            reference,
            reference_index,
            tasks,
            episodes,
            has_posture: false,
            stage_keys,
        }
        .with_posture_flag())
    }
}

impl Pipeline<'_, '_> {
    /// The ensemble of the trained members (taken out of `models`) and its key, when the
    /// members were visited; its model is `None` in a survey.
    #[allow(clippy::type_complexity)]
    fn join_members(
        &self,
        models: &mut BTreeMap<String, (Option<NeuralModel>, String)>,
        config: &EnsembleConfig,
    ) -> RunnerResult<Option<(Option<Ensemble>, String)>> {
        let mut members = Vec::new();
        let mut keys = Vec::new();
        for k in 0..config.members {
            let Some((model, key)) = models.remove(&ModelKind::Member(k).name()) else {
                return Ok(None);
            };
            members.push(model);
            keys.push(key);
        }
        // The propagation and pessimism shape the meta-test, not the members.
        let key = crate::store::stage_key(&("ensemble", &keys, config))?;
        let model = members
            .into_iter()
            .collect::<Option<Vec<_>>>()
            .map(|m| Ensemble::join(m, config.clone()))
            .transpose()
            .map_err(RunnerError::from)?;
        Ok(Some((model, key)))
    }
}

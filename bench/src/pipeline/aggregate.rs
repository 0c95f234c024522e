//! Data aggregation rounds of a model stage: the model's planner collects rollouts in every
//! training task, they join the data, and REPTILE continues.

use std::path::Path;

use super::checkpoints::{TrainProgress, round_file};
use super::model::ModelKind;
use super::{Pipeline, mpc_of};
use crate::store::{derive_seed, load_dataset, save_dataset, write_json};
use crate::{FamilyConfig, FamilySpec, RunnerError, RunnerResult};
use mac_rl::agent::Agent;
use mac_rl::data::{CollectConfig, Dataset};
use mac_rl::meta::{ReptileConfig, reptile_train};
use mac_rl::model::NeuralModel;

impl Pipeline<'_, '_> {
    /// Data aggregation rounds `first..=rounds` of the model stage ([`crate::AggregateConfig`]): the
    /// model's planner on every training task, its transitions added to the data, REPTILE
    /// continued. Each task's rollouts and each round's model are saved as they finish, so an
    /// interruption loses at most one task's rollouts or one round's training.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn aggregate(
        &self,
        (name, spec, cfg, kind): (&str, &FamilySpec, &FamilyConfig, ModelKind),
        model: &mut NeuralModel,
        data: &[Dataset],
        dir: &Path,
        first: usize,
        spent: &dyn Fn() -> f64,
        losses: &mut Vec<f32>,
    ) -> RunnerResult<()> {
        let ag = &cfg.aggregate;
        let mpc = mpc_of(cfg, kind.method())?;
        let engine = self.train_engine(name, cfg)?;
        let (sd, ad) = (spec.task.observation_dim(), spec.task.action_dim());
        let tasks = spec.family.train.len();
        let mut data = data.to_vec();
        let per_round = (tasks * ag.rollouts + ag.iterations) as u64;
        let bar = self.observer().stage(
            &format!("{name} · aggregate {}", kind.name().to_uppercase()),
            ag.rounds as u64 * per_round,
        );
        bar.set((first as u64 - 1) * per_round);
        // The planner adapts as in a meta-test; the saved model keeps its own settings.
        let saved_adapt = model.adapt_config_mut().clone();
        *model.adapt_config_mut() = cfg.adapt.clone();
        let add = |data: &mut [Dataset], i: usize, d: &Dataset| {
            for _ in 0..ag.repeat {
                data[i].extend(d);
            }
        };
        for r in 1..first {
            for i in 0..tasks {
                let d = load_dataset(&dir.join(format!("round{r}-task{i}.safetensors")), sd, ad)?;
                add(&mut data, i, &d);
            }
        }
        for r in first..=ag.rounds {
            let base = (r as u64 - 1) * per_round;
            for (i, t) in spec.family.train.iter().enumerate() {
                let path = dir.join(format!("round{r}-task{i}.safetensors"));
                let d = if path.exists() {
                    load_dataset(&path, sd, ad)?
                } else {
                    self.check_interrupt()?;
                    bar.message(&format!("round {r}, {}", t.name));
                    let seed = derive_seed(ag.seed, &[r as u64, i as u64]);
                    let mut planner = mpc.build(seed, spec.task.clone())?;
                    let mut built = engine.make(name, &t.params)?;
                    let mut agent = Agent::with_window(&*model, planner.as_mut(), cfg.adapt.window);
                    let collect = CollectConfig {
                        rollouts: ag.rollouts,
                        rollout_len: ag.rollout_len,
                        seed,
                        hold: 1,
                    };
                    let done = base + (i * ag.rollouts) as u64;
                    let d = agent
                        .collect(built.env.as_mut(), &collect, |k, _| {
                            bar.set(done + k as u64)
                        })
                        .map_err(|source| RunnerError::Agent {
                            family: name.to_string(),
                            method: kind.method(),
                            task: i,
                            seed,
                            source: Box::new(source),
                        })?;
                    save_dataset(&path, &d)?;
                    d
                };
                add(&mut data, i, &d);
            }
            let reptile = ReptileConfig {
                iterations: ag.iterations,
                ..cfg.reptile.clone()
            };
            let observer = self.observer();
            let start = base + (tasks * ag.rollouts) as u64;
            let mut interrupted = false;
            let more = reptile_train(model, &data, &reptile, 0, |_, p| {
                bar.set(start + p.iteration as u64);
                if p.iteration % 10 == 0 {
                    bar.message(&format!("round {r}, loss {:.4}", p.loss));
                }
                interrupted = observer.interrupted();
                !interrupted
            })?;
            if interrupted {
                return Err(RunnerError::Interrupted);
            }
            losses.extend(more);
            let path = dir.join(round_file(r));
            // The round's model is saved with the stage's own adaptation settings.
            let mut saved = model.clone();
            *saved.adapt_config_mut() = saved_adapt.clone();
            saved.save(&path)?;
            write_json(
                &path.with_extension("json"),
                &TrainProgress {
                    iteration: cfg.reptile.iterations + r * ag.iterations,
                    seconds: spent(),
                    losses: losses.clone(),
                },
            )?;
        }
        *model.adapt_config_mut() = saved_adapt;
        let last = losses.last().copied().unwrap_or(f32::NAN);
        bar.finish(&format!("{} rounds, final loss {last:.4}", ag.rounds));
        Ok(())
    }
}

//! The meta-test stage of one method: every (test task, seed) episode, those an earlier run
//! finished loaded, the others run in parallel and saved one by one.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use super::model::Trained;
use super::{Pipeline, StageStatus, mpc_of, poisoned};
use crate::metatest::{EpisodeSpec, run_episode, run_reference_episode};
use crate::report::TaskRecord;
use crate::shard::Shard;
use crate::store::{derive_seed, ensure_dir, lock_work, read_json, stage_key, write_json};
use crate::{
    EpisodeResult, FamilyConfig, FamilySpec, Method, MpcPlanner, RunnerError, RunnerResult,
};
use mac_rl::planner::{CemConfig, IcemConfig, MacConfig, MppiConfig, Planner, ShootingConfig};
use mac_rl::policy::Policy;

impl Pipeline<'_, '_> {
    /// Runs (or loads) the meta-test episodes of `method` on `tasks` × the test seeds.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn metatest_stage(
        &self,
        name: &str,
        spec: &FamilySpec,
        cfg: &FamilyConfig,
        method: Method,
        model: Option<Trained<'_>>,
        model_key: &str,
        reference: Option<&(Option<Arc<dyn Policy>>, String)>,
        reference_index: usize,
        tasks: &[usize],
        test: &[TaskRecord],
    ) -> RunnerResult<Vec<EpisodeResult>> {
        // Random shooting serialises as it did before CEM was offered: its key changes only
        // with the code fingerprint, like every other stage.
        #[derive(Serialize)]
        enum PlannerKey<'a> {
            Shooting(&'a ShootingConfig),
            Mac(&'a MacConfig, &'a str),
            Cem(&'a CemConfig),
            Reference(&'a str),
            Mppi(&'a MppiConfig),
            Icem(&'a IcemConfig),
        }
        let started = Instant::now();
        // RMPC and FMPC do not read it.
        let mac_cfg = cfg.mac_config(method).unwrap_or(&cfg.mac);
        let mpc = cfg.mpc_config(method);
        let mpc_key = mpc.map(|m| m.planner(m.seed));
        let reference_key = reference.map(|r| r.1.as_str()).unwrap_or_default();
        let planner_key = match &mpc_key {
            Some(MpcPlanner::Shooting(s)) => PlannerKey::Shooting(s),
            Some(MpcPlanner::Cem(c)) => PlannerKey::Cem(c),
            Some(MpcPlanner::Mppi(c)) => PlannerKey::Mppi(c),
            Some(MpcPlanner::Icem(c)) => PlannerKey::Icem(c),
            None if method == Method::Reference => PlannerKey::Reference(reference_key),
            None => PlannerKey::Mac(mac_cfg, reference_key),
        };
        // The reference alone does not adapt: the adaptation settings do not shape it.
        let adapt = (method != Method::Reference).then_some(&cfg.adapt);
        let key = stage_key(&(
            "metatest",
            method,
            model_key,
            planner_key,
            adapt,
            cfg.test.steps_per_task,
            test,
            (
                &self.run.provenance.code.version,
                &self.run.provenance.code.metatest,
            ),
        ))?;
        let stage = format!("meta-test {}", method.as_str());
        let dir = self
            .layout
            .stage(name, &format!("metatest-{}", method.as_str()), &key);
        let survey = self.scope.survey();
        if !survey {
            ensure_dir(&dir)?;
        }
        let seeds = cfg.test.env_seeds();
        let steps = cfg.test.steps_per_task;
        let total = (tasks.len() * seeds.len() * steps) as u64;
        let bar = self
            .observer()
            .stage(&format!("{name} · meta-test {}", method.label()), total);
        // First the episodes an earlier run finished, then the others in parallel: episodes are
        // independent and seeded by (task, seed), so the results do not depend on the schedule.
        let mut slots: Vec<Option<EpisodeResult>> = Vec::new();
        let mut pending = Vec::new();
        let mut work = 0.0;
        let mut reused = 0usize;
        let mut missing = Vec::new();
        for &t in tasks {
            for &seed in &seeds {
                if !self.scope.covers_episode(method, t, seed) {
                    continue;
                }
                let path = dir.join(format!("task{t}-seed{seed}.json"));
                // A torn or corrupted episode file is reported and computed again, not trusted
                // and not fatal: an episode is cheap next to the run it would stop.
                let stored = read_json::<EpisodeResult>(&path).unwrap_or_else(|e| {
                    self.observer()
                        .note(&format!("{e}; computing this episode again"));
                    None
                });
                match stored {
                    Some(ep) if ep.rewards.len() == steps => {
                        work += ep.seconds;
                        reused += 1;
                        slots.push(Some(ep));
                    }
                    _ if survey => missing.push(Shard::episode(name, method, t, seed)),
                    _ => {
                        pending.push((slots.len(), t, seed, path));
                        slots.push(None);
                    }
                }
            }
        }
        if !missing.is_empty() {
            let detail = format!("{reused} of {} episodes finished", reused + missing.len());
            self.missing.lock().map_err(|_| poisoned())?.extend(missing);
            let secs = started.elapsed().as_secs_f64();
            self.record(
                name,
                &stage,
                &key,
                StageStatus::Missing,
                secs,
                work,
                &detail,
            )?;
            self.episodes_reused.fetch_add(reused, Ordering::Relaxed);
            return Ok(slots.into_iter().flatten().collect());
        }
        let done_steps = std::sync::atomic::AtomicU64::new((reused * steps) as u64);
        bar.set(done_steps.load(std::sync::atomic::Ordering::Relaxed));
        let this = self;
        // An episode and whether another process finished it while this one waited for it.
        let episode = |&(_, t, seed, ref path): &(usize, usize, u64, PathBuf)| {
            this.check_interrupt()?;
            let _lock = lock_work(path, |l| this.observer().note(l))?;
            if let Ok(Some(ep)) = read_json::<EpisodeResult>(path)
                && ep.rewards.len() == steps
            {
                return Ok((ep, true));
            }
            let mt = &spec.family.test[t];
            let planner_seed = derive_seed(mpc.map_or(mac_cfg.seed, |m| m.seed), &[t as u64, seed]);
            let policy = || match reference {
                Some((Some(policy), _)) => Ok(policy),
                _ => Err(RunnerError::Config(format!(
                    "internal: {method} without a reference policy"
                ))),
            };
            let built = this.run.factory.make(name, &mt.params)?;
            bar.message(&format!("task {t} ({}) seed {seed}", mt.name));
            let ep_spec = EpisodeSpec {
                family: name,
                method,
                task: (t, &mt.name),
                seed,
                planner_seed,
                steps,
                window: cfg.adapt.window,
            };
            let mut running = 0.0;
            let on_step = |i: usize, r: f64| {
                running += r;
                let pos = done_steps.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                bar.set(pos);
                if i % 25 == 24 {
                    bar.message(&format!(
                        "task {t} seed {seed}: step {} reward so far {running:.1}",
                        i + 1
                    ));
                }
            };
            if method == Method::Reference {
                let ep = run_reference_episode(
                    &ep_spec,
                    built,
                    this.run.factory,
                    policy()?.as_ref(),
                    on_step,
                )?;
                write_json(path, &ep)?;
                return Ok((ep, false));
            }
            let Some(model) = model else {
                return Err(RunnerError::Config(format!(
                    "internal: no model for {method}"
                )));
            };
            let mut planner: Box<dyn Planner> = match method {
                Method::Mac | Method::MacPaper | Method::MacEnsemble => Box::new(model.mac(
                    MacConfig {
                        seed: planner_seed,
                        ..mac_cfg.clone()
                    },
                    spec.task.clone(),
                    policy()?.clone(),
                    reference_index,
                )?),
                _ => mpc_of(cfg, method)?.build(planner_seed, spec.task.clone())?,
            };
            let ep = run_episode(
                &ep_spec,
                built,
                this.run.factory,
                model.dynamics(),
                spec.task.as_ref(),
                planner.as_mut(),
                on_step,
            )?;
            write_json(path, &ep)?;
            Ok((ep, false))
        };
        let results: Vec<RunnerResult<(EpisodeResult, bool)>> =
            pending.par_iter().map(episode).collect();
        let mut computed = 0;
        for ((slot, ..), result) in pending.iter().zip(results) {
            let (ep, elsewhere) = result?;
            work += ep.seconds;
            if elsewhere {
                reused += 1;
            } else {
                computed += 1;
            }
            slots[*slot] = Some(ep);
        }
        let out: Vec<EpisodeResult> = slots.into_iter().flatten().collect();
        let totals: f64 = out.iter().map(EpisodeResult::total).sum();
        bar.finish(&format!("{} episodes, total reward {totals:.1}", out.len()));
        self.episodes_computed
            .fetch_add(computed, Ordering::Relaxed);
        self.episodes_reused.fetch_add(reused, Ordering::Relaxed);
        let status = match (computed, reused) {
            (0, _) => StageStatus::Reused,
            (_, 0) => StageStatus::Computed,
            _ => StageStatus::Resumed,
        };
        let secs = started.elapsed().as_secs_f64();
        let steps_run: usize = out.iter().map(|e| e.rewards.len()).sum();
        let detail = format!(
            "{} episodes, total reward {totals:.1}, {:.1} ms per control step",
            out.len(),
            1e3 * work / steps_run.max(1) as f64
        );
        self.record(name, &stage, &key, status, secs, work, &detail)?;
        Ok(out)
    }
}

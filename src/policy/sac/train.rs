//! The environment loop of [`Sac`]: exploration, updates, evaluations and checkpoints.

use std::ops::ControlFlow;

use super::{
    EpisodeRecord, EvalRecord, SALT_EVAL, SALT_RESET, Sac, SacError, TrainConfig, TrainEvent,
    derive_seed, next_multiple,
};
use crate::env::{EnvError, Environment};
use crate::physics::PhysicsError;
use crate::policy::evaluate;

impl Sac {
    fn reset_env<E: Environment + ?Sized>(&mut self, env: &mut E) -> Result<Vec<f64>, SacError> {
        let seed = derive_seed(self.cfg.seed, SALT_RESET, self.resets as u64);
        self.resets += 1;
        let obs = env.reset(Some(seed))?;
        self.check_obs(&obs)?;
        Ok(obs)
    }

    fn check_obs(&self, obs: &[f64]) -> Result<(), SacError> {
        if obs.len() != self.observation_dim {
            return Err(SacError::Config(format!(
                "the environment gave an observation of length {}, the learner expects {}",
                obs.len(),
                self.observation_dim
            )));
        }
        Ok(())
    }

    /// Trains on `env` until [`TrainConfig::total_steps`] environment steps have been taken in
    /// total, starting a new episode. `progress` sees every [`TrainEvent`]; returning
    /// `ControlFlow::Break(())` stops at once *without* a final checkpoint (as an interruption
    /// would). Otherwise a final checkpoint is written when `checkpoint_dir` is set.
    ///
    /// Steps whose physics diverges are counted, logged and end the episode without being
    /// stored, so one bad state does not abort a long run.
    pub fn train<E, F>(
        &mut self,
        env: &mut E,
        tc: &TrainConfig,
        mut progress: F,
    ) -> Result<(), SacError>
    where
        E: Environment + ?Sized,
        F: FnMut(&TrainEvent) -> ControlFlow<()>,
    {
        if env.observation_dim() != self.observation_dim
            || env.action_space().low != self.low
            || env.action_space().high != self.high
        {
            return Err(SacError::Config(format!(
                "the environment ({} observations, bounds {:?} / {:?}) does not fit the learner \
                 ({} observations, bounds {:?} / {:?})",
                env.observation_dim(),
                env.action_space().low,
                env.action_space().high,
                self.observation_dim,
                self.low,
                self.high
            )));
        }
        let mut last_saved = None;
        let mut next_eval = next_multiple(self.step, tc.eval_every);
        let mut next_checkpoint = next_multiple(self.step, tc.checkpoint_every);
        // Checkpoints wait for an episode's end after its evaluation, except when an episode
        // outlasts a further period: such a mid-episode checkpoint can come after a period
        // ended but before its evaluation, and a run resumed from it owes that evaluation and
        // takes it at its first episode end.
        if let Some(due) = self
            .step
            .checked_div(tc.eval_every)
            .map(|q| q * tc.eval_every)
            && due > 0
            && self.history.evals.last().is_none_or(|e| e.step < due)
        {
            next_eval = due;
        }
        let mut obs = self.reset_env(env)?;
        let (mut ep_return, mut ep_len) = (0.0, 0usize);
        while self.step < tc.total_steps {
            let a = self.explore(&obs);
            let env_action = self.to_env(&a);
            let outcome = env.step(&env_action);
            self.step += 1;
            let mut episode_over = false;
            match outcome {
                Ok(st) => {
                    self.check_obs(&st.obs)?;
                    self.replay.push(
                        &self.masked(&obs),
                        &a,
                        st.reward,
                        &self.masked(&st.obs),
                        st.terminated,
                    );
                    ep_return += st.reward;
                    ep_len += 1;
                    if st.done() {
                        episode_over = true;
                        let rec = EpisodeRecord {
                            episode: self.history.episodes.len(),
                            step: self.step,
                            length: ep_len,
                            total_reward: ep_return,
                        };
                        let u = self.last_update.unwrap_or_default();
                        tracing::info!(
                            episode = rec.episode,
                            step = rec.step,
                            length = rec.length,
                            total_reward = rec.total_reward,
                            alpha = u.alpha,
                            critic_loss = u.critic_loss,
                            entropy = u.entropy,
                            "SAC episode"
                        );
                        self.history.episodes.push(rec.clone());
                        if progress(&TrainEvent::Episode(rec)).is_break() {
                            return Ok(());
                        }
                    } else {
                        obs = st.obs;
                    }
                }
                Err(EnvError::Physics(PhysicsError::Diverged { time, reason })) => {
                    tracing::warn!(step = self.step, time, %reason, "physics diverged; new episode");
                    episode_over = true;
                }
                Err(EnvError::NonFiniteState { index }) => {
                    tracing::warn!(step = self.step, index, "non-finite state; new episode");
                    episode_over = true;
                }
                Err(e) => return Err(e.into()),
            }

            if self.step >= self.cfg.warmup_steps
                && self.replay.len() >= self.cfg.batch_size
                && self.step.is_multiple_of(self.cfg.update_every)
            {
                for _ in 0..self.cfg.gradient_steps {
                    self.update()?;
                }
            }

            if episode_over && self.step >= next_eval {
                next_eval = next_multiple(self.step, tc.eval_every);
                let rec = self.evaluate(env, tc)?;
                if progress(&TrainEvent::Eval(rec)).is_break() {
                    return Ok(());
                }
            }
            // At an episode's end the checkpoint comes before the reset: the resumed run's first
            // reset is then the one the uninterrupted run takes here, with the same counter.
            let due = self.step >= next_checkpoint
                && (episode_over
                    || self.step >= next_checkpoint.saturating_add(tc.checkpoint_every));
            if let Some(dir) = &tc.checkpoint_dir
                && tc.checkpoint_every > 0
                && due
            {
                next_checkpoint = next_multiple(self.step, tc.checkpoint_every);
                self.save_with(dir, tc.save_replay)?;
                last_saved = Some(self.step);
                tracing::info!(step = self.step, dir = %dir.display(), "SAC checkpoint");
                let ev = TrainEvent::Checkpoint {
                    step: self.step,
                    dir: dir.clone(),
                };
                if progress(&ev).is_break() {
                    return Ok(());
                }
            }
            if episode_over {
                obs = self.reset_env(env)?;
                ep_return = 0.0;
                ep_len = 0;
            }
            let ev = TrainEvent::Step {
                step: self.step,
                total_steps: tc.total_steps,
            };
            if progress(&ev).is_break() {
                return Ok(());
            }
        }
        if let Some(dir) = &tc.checkpoint_dir
            && last_saved != Some(self.step)
        {
            self.save_with(dir, tc.save_replay)?;
            tracing::info!(step = self.step, dir = %dir.display(), "SAC final checkpoint");
            // Training is over, so a Break here changes nothing.
            let _ = progress(&TrainEvent::Checkpoint {
                step: self.step,
                dir: dir.clone(),
            });
        }
        Ok(())
    }

    /// Runs a deterministic evaluation on `env` (which is then left mid-state: reset it).
    fn evaluate<E: Environment + ?Sized>(
        &mut self,
        env: &mut E,
        tc: &TrainConfig,
    ) -> Result<EvalRecord, SacError> {
        let policy = self.policy()?;
        let seed = derive_seed(self.cfg.seed, SALT_EVAL, 0);
        let returns = evaluate(&policy, env, tc.eval_episodes, seed, tc.eval_max_steps)?;
        let mean_return = returns.iter().sum::<f64>() / returns.len().max(1) as f64;
        tracing::info!(step = self.step, mean_return, "SAC evaluation");
        let rec = EvalRecord {
            step: self.step,
            mean_return,
            returns,
        };
        self.history.evals.push(rec.clone());
        Ok(rec)
    }
}

//! Soft Actor-Critic (Haarnoja et al. 2018, with the automatic temperature of the follow-up
//! paper) on the project's fused CPU trainer ([`crate::nn`]), trainable on any [`Environment`].
//!
//! - [`Sac`] is the learner: a tanh-squashed Gaussian actor, twin Q critics with Polyak-averaged
//!   target copies, a learned entropy temperature `α` (target entropy `−|A|` by default), a
//!   [`ReplayBuffer`] and uniform random warm-up actions. Every random draw (initial weights,
//!   warm-up actions, exploration noise, minibatches, environment resets) comes from generators
//!   seeded by [`SacConfig::seed`].
//! - [`SacPolicy`] is the trained behaviour as a deterministic [`Policy`](crate::policy::Policy): the actor's mean,
//!   squashed by `tanh` and scaled to the action bounds. It runs on plain `f32` buffers with one
//!   GEMM per layer for a whole batch, which is what MAC needs on thousands of imagined states.
//!
//! Actions are learned in the squashed space `[-1, 1]^|A|` and mapped affinely to the
//! environment's bounds, so the bounds must be finite. The TD target bootstraps through
//! time-limit truncations and stops only at true terminations: `y = r + γ (1 − terminated)
//! (min Q'(s', a') − α log π(a'|s'))`.
//!
//! # Files
//! A saved learner is a folder with `sac.json` (format, dimensions, bounds, configuration,
//! counters, learning curve and the names, sizes and checksums of the data files),
//! `sac-weights-<step>.safetensors` (actor, both critics, both targets, `log_alpha`) and,
//! optionally, `sac-replay-<step>.safetensors` (the replay buffer). Data files are written
//! first and `sac.json` last, each atomically, so an interruption at any moment leaves the
//! previous complete checkpoint in place. A truncated, corrupted or mismatched file is a
//! [`SacError`] naming the file.
//!
//! # Resuming
//! [`Sac::resume_or_new`] continues from the last checkpoint: weights, temperature, step and
//! episode counters, learning curve and (if saved) the replay buffer are restored, and the
//! training generator is re-seeded from `(seed, step)`. The Adam moments and step counts of all
//! four optimisers are saved too (format 2; a format-1 folder of an older build loads with fresh
//! moments). One thing restarts: the episode that was running (a new one begins). If the replay
//! buffer was not saved it refills from the resumed policy, and updates wait until it holds a
//! batch.
//!
//! # Layout of this module
//! - `networks.rs`: [`SacNets`], the five networks, the temperature and their optimisers, and
//!   one gradient step ([`SacNets::update`]) on given minibatch and noise;
//! - `train.rs`: the environment loop ([`Sac::train`]), exploration and evaluation;
//! - `checkpoint.rs`: the folder format ([`Sac::save`], [`Sac::load`]);
//! - `policy.rs`: the deterministic [`SacPolicy`];
//! - `config.rs`: the settings ([`SacConfig`], [`TrainConfig`]);
//! - `records.rs`: the learning curve and progress events ([`History`], [`TrainEvent`]).

mod checkpoint;
mod config;
mod networks;
mod policy;
mod records;
mod train;

use std::path::{Path, PathBuf};

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha12Rng;
use rand_distr::StandardNormal;

use super::eval::EvalError;
use super::replay::ReplayBuffer;
use crate::env::{BoxSpace, EnvError, Environment};
use crate::nn::NnError;

pub use checkpoint::{FORMAT, META_FILE};
pub use config::{SacConfig, TrainConfig};
pub use networks::{Minibatch, NetConfig, SacNets, UpdateSettings, temperature_loss};
pub use policy::SacPolicy;
pub use records::{EpisodeRecord, EvalRecord, History, TrainEvent, UpdateStats};

/// Errors of SAC construction, training and files.
#[derive(Debug, thiserror::Error)]
pub enum SacError {
    /// A network could not be built.
    #[error(transparent)]
    Nn(#[from] NnError),
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// Bad configuration or action space.
    #[error("invalid SAC configuration: {0}")]
    Config(String),
    /// A file could not be read or written, or its content is damaged.
    #[error("SAC file {}: {message}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A saved learner does not fit the environment or configuration it is resumed with.
    #[error("SAC checkpoint {} does not match: {message}", path.display())]
    Mismatch {
        /// The metadata file.
        path: PathBuf,
        /// What differs.
        message: String,
    },
}

impl From<EvalError> for SacError {
    fn from(e: EvalError) -> Self {
        match e {
            EvalError::Env(e) => SacError::Env(e),
            other => SacError::Config(other.to_string()),
        }
    }
}

fn file_err(path: &Path, message: impl Into<String>) -> SacError {
    SacError::File {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

// ---------------------------------------------------------------------------------------------
// Seeds and checksums
// ---------------------------------------------------------------------------------------------

pub(crate) fn splitmix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// A seed for stream `salt`, position `index`, derived from the user's seed.
pub(crate) fn derive_seed(seed: u64, salt: u64, index: u64) -> u64 {
    splitmix(splitmix(seed ^ salt) ^ index)
}

const SALT_INIT: u64 = 0x5AC0_0001;
const SALT_TRAIN: u64 = 0x5AC0_0002;
const SALT_RESET: u64 = 0x5AC0_0003;
const SALT_EVAL: u64 = 0x5AC0_0004;

// ---------------------------------------------------------------------------------------------
// The learner
// ---------------------------------------------------------------------------------------------

/// The first multiple of `period` after `step` (`usize::MAX` when `period` is 0: never).
fn next_multiple(step: usize, period: usize) -> usize {
    step.checked_div(period)
        .map_or(usize::MAX, |q| (q + 1).saturating_mul(period))
}

/// The SAC learner (see the module documentation).
pub struct Sac {
    cfg: SacConfig,
    observation_dim: usize,
    action_dim: usize,
    low: Vec<f64>,
    high: Vec<f64>,
    target_entropy: f64,
    nets: SacNets,
    replay: ReplayBuffer,
    /// The training stream (exploration, minibatches, policy noise); ChaCha12 like `StdRng`, so
    /// the same seed gives the same stream, and its position is saved with every checkpoint.
    rng: ChaCha12Rng,
    step: usize,
    resets: usize,
    updates: usize,
    history: History,
    last_update: Option<UpdateStats>,
    noise: Vec<f32>,
}

impl std::fmt::Debug for Sac {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sac")
            .field("observation_dim", &self.observation_dim)
            .field("action_dim", &self.action_dim)
            .field("step", &self.step)
            .field("updates", &self.updates)
            .field("replay_len", &self.replay.len())
            .finish_non_exhaustive()
    }
}

impl Sac {
    /// A fresh learner for observations of length `observation_dim` and actions in `space`
    /// (finite bounds, `low < high` in every component).
    pub fn new(observation_dim: usize, space: &BoxSpace, cfg: SacConfig) -> Result<Self, SacError> {
        cfg.validate()?;
        let action_dim = space.dim();
        if observation_dim == 0 || action_dim == 0 || space.high.len() != action_dim {
            return Err(SacError::Config(format!(
                "need positive dimensions, got {observation_dim} observations and {} / {} bounds",
                space.low.len(),
                space.high.len()
            )));
        }
        for (i, (lo, hi)) in space.low.iter().zip(&space.high).enumerate() {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(SacError::Config(format!(
                    "action component {i} has bounds [{lo}, {hi}]; SAC squashes actions into a \
                     finite box"
                )));
            }
        }
        if let Some(i) = cfg
            .masked_observations
            .iter()
            .find(|&&i| i >= observation_dim)
        {
            return Err(SacError::Config(format!(
                "masked observation {i} is out of range for {observation_dim} observations"
            )));
        }
        let mut init = StdRng::seed_from_u64(derive_seed(cfg.seed, SALT_INIT, 0));
        let nets = SacNets::new(
            NetConfig {
                observation_dim,
                action_dim,
                hidden: cfg.hidden.clone(),
                activation: cfg.activation,
                lr: [cfg.actor_lr, cfg.critic_lr, cfg.alpha_lr],
                log_std: (cfg.log_std_min as f32, cfg.log_std_max as f32),
                initial_alpha: cfg.initial_alpha,
            },
            &mut init,
        )?;
        Ok(Self {
            target_entropy: cfg.target_entropy.unwrap_or(-(action_dim as f64)),
            replay: ReplayBuffer::new(observation_dim, action_dim, cfg.buffer_capacity),
            rng: ChaCha12Rng::seed_from_u64(derive_seed(cfg.seed, SALT_TRAIN, 0)),
            observation_dim,
            action_dim,
            low: space.low.clone(),
            high: space.high.clone(),
            nets,
            step: 0,
            resets: 0,
            updates: 0,
            history: History::default(),
            last_update: None,
            noise: Vec::new(),
            cfg,
        })
    }

    /// A fresh learner sized for `env`.
    pub fn for_env<E: Environment + ?Sized>(env: &E, cfg: SacConfig) -> Result<Self, SacError> {
        Self::new(env.observation_dim(), env.action_space(), cfg)
    }

    /// Loads the learner saved in `dir` if there is one (it must have been made for the same
    /// dimensions, bounds and configuration), otherwise a fresh one.
    pub fn resume_or_new(
        dir: &Path,
        observation_dim: usize,
        space: &BoxSpace,
        cfg: SacConfig,
    ) -> Result<Self, SacError> {
        let meta_path = dir.join(META_FILE);
        if !meta_path.exists() {
            return Self::new(observation_dim, space, cfg);
        }
        let sac = Self::load(dir)?;
        let mismatch = |message: String| SacError::Mismatch {
            path: meta_path.clone(),
            message,
        };
        if sac.observation_dim != observation_dim || sac.action_dim != space.dim() {
            return Err(mismatch(format!(
                "saved for {} observations and {} actions, asked for {} and {}",
                sac.observation_dim,
                sac.action_dim,
                observation_dim,
                space.dim()
            )));
        }
        if sac.low != space.low || sac.high != space.high {
            return Err(mismatch(format!(
                "saved for action bounds {:?} / {:?}, asked for {:?} / {:?}",
                sac.low, sac.high, space.low, space.high
            )));
        }
        if sac.cfg != cfg {
            return Err(mismatch(format!(
                "saved with configuration {:?}, asked for {:?}",
                sac.cfg, cfg
            )));
        }
        Ok(sac)
    }

    /// The configuration.
    pub fn config(&self) -> &SacConfig {
        &self.cfg
    }

    /// Observation length.
    pub fn observation_dim(&self) -> usize {
        self.observation_dim
    }

    /// Action length.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// Environment steps taken so far.
    pub fn step(&self) -> usize {
        self.step
    }

    /// Gradient steps taken so far.
    pub fn updates(&self) -> usize {
        self.updates
    }

    /// The learning curve so far.
    pub fn history(&self) -> &History {
        &self.history
    }

    /// The replay buffer.
    pub fn replay(&self) -> &ReplayBuffer {
        &self.replay
    }

    /// Statistics of the last gradient step, if any.
    pub fn last_update(&self) -> Option<UpdateStats> {
        self.last_update
    }

    /// The current temperature `α`.
    pub fn alpha(&self) -> Result<f64, SacError> {
        Ok(f64::from(self.nets.alpha()))
    }

    /// The networks, temperature and optimisers.
    pub fn nets(&self) -> &SacNets {
        &self.nets
    }

    /// The current deterministic policy (a copy of the actor's weights).
    pub fn policy(&self) -> Result<SacPolicy, SacError> {
        Ok(SacPolicy::from_actor(
            &self.nets.actor,
            &self.low,
            &self.high,
            &self.cfg.masked_observations,
        ))
    }

    /// `rows × A` standard normals from the training generator into `self.noise`.
    fn draw_noise(&mut self, rows: usize) {
        self.noise.clear();
        for _ in 0..rows * self.action_dim {
            self.noise.push(self.rng.sample(StandardNormal));
        }
    }

    /// One gradient step on the critics, the actor and the temperature, then the Polyak update
    /// of the targets ([`SacNets::update`]) on a minibatch from the replay buffer. Needs at
    /// least one stored transition.
    pub fn update(&mut self) -> Result<UpdateStats, SacError> {
        if self.replay.is_empty() {
            return Err(SacError::Config(
                "update needs a non-empty replay buffer".into(),
            ));
        }
        let n = self.cfg.batch_size;
        let b = self.replay.sample(&mut self.rng, n);
        self.draw_noise(2 * n);
        let (noise_next, noise_pi) = self.noise.split_at(n * self.action_dim);
        let batch = Minibatch {
            obs: &b.obs,
            actions: &b.actions,
            rewards: &b.rewards,
            next_obs: &b.next_obs,
            terminated: &b.terminated,
        };
        let settings = UpdateSettings {
            gamma: self.cfg.gamma as f32,
            tau: self.cfg.tau as f32,
            target_entropy: self.target_entropy as f32,
            learn_alpha: self.cfg.learn_alpha,
        };
        let stats = self.nets.update(&batch, noise_next, noise_pi, &settings);
        self.updates += 1;
        self.last_update = Some(stats);
        Ok(stats)
    }

    /// The exploration action in `[-1, 1]^|A|`: uniform during warm-up, then a sample of the
    /// stochastic actor.
    fn explore(&mut self, obs: &[f64]) -> Vec<f32> {
        if self.step < self.cfg.warmup_steps {
            return (0..self.action_dim)
                .map(|_| self.rng.random_range(-1.0f32..=1.0))
                .collect();
        }
        let x: Vec<f32> = self.masked(obs).iter().map(|&v| v as f32).collect();
        self.draw_noise(1);
        let noise = std::mem::take(&mut self.noise);
        let a = self.nets.sample(&x, 1, &noise).0.to_vec();
        self.noise = noise;
        a
    }

    /// `obs` with the masked components set to 0.
    fn masked(&self, obs: &[f64]) -> Vec<f64> {
        let mut o = obs.to_vec();
        for &i in &self.cfg.masked_observations {
            o[i] = 0.0;
        }
        o
    }

    /// Maps a squashed action to the environment's bounds.
    fn to_env(&self, a: &[f32]) -> Vec<f64> {
        a.iter()
            .zip(self.low.iter().zip(&self.high))
            .map(|(&a, (lo, hi))| (lo + 0.5 * (f64::from(a) + 1.0) * (hi - lo)).clamp(*lo, *hi))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ops::ControlFlow;
    use std::sync::Arc;

    use crate::policy::Policy;

    use crate::physics::TaskParams;
    use crate::testing::{ToyReach, ToyRun, toy_env};

    fn small() -> SacConfig {
        SacConfig {
            hidden: vec![16, 16],
            batch_size: 32,
            warmup_steps: 50,
            ..SacConfig::default()
        }
    }

    fn space(n: usize) -> BoxSpace {
        BoxSpace {
            low: vec![-2.0; n],
            high: vec![1.0; n],
        }
    }

    #[test]
    fn td_target_bootstraps_unless_terminated() {
        assert!((networks::td_target(1.0, 0.0, 10.0, 0.9) - 10.0).abs() < 1e-5);
        assert_eq!(
            networks::td_target(1.0, 1.0, 10.0, 0.9),
            1.0,
            "terminal row keeps only the reward"
        );
    }

    #[test]
    fn policy_maps_mean_to_bounds_and_batches_like_single_rows() {
        let sac = Sac::new(3, &space(2), small()).unwrap();
        let p = sac.policy().unwrap();
        let n = 300;
        let obs: Vec<f32> = (0..n * 3).map(|i| (i as f32 * 0.37).sin() * 3.0).collect();
        let mut out = vec![0.0f32; n * 2];
        p.act_batch(&obs, &mut out);
        let flat = sac.nets.actor.forward(&obs, n);
        let raw: Vec<&[f32]> = flat.chunks(4).collect();
        for r in 0..n {
            let single = p.act(
                &obs[r * 3..r * 3 + 3]
                    .iter()
                    .map(|&v| f64::from(v))
                    .collect::<Vec<_>>(),
            );
            for k in 0..2 {
                let want = -2.0 + 1.5 * (raw[r][k].tanh() + 1.0);
                assert!((out[r * 2 + k] - want).abs() < 1e-4, "row {r}");
                assert!((single[k] - f64::from(out[r * 2 + k])).abs() < 1e-4);
                assert!((-2.0..=1.0).contains(&out[r * 2 + k]));
            }
        }
        assert!(p.act(&[1.0]).iter().all(|v| v.is_nan()));
    }

    #[test]
    fn update_moves_weights_and_keeps_targets_close() {
        let mut sac = Sac::new(2, &space(1), small()).unwrap();
        for i in 0..64 {
            let x = f64::from(i) / 32.0 - 1.0;
            sac.replay.push(&[x, -x], &[0.1], x, &[x, x], i % 7 == 0);
        }
        let before = sac.nets.q1.params().to_vec();
        let stats = sac.update().unwrap();
        assert!(stats.critic_loss.is_finite() && stats.actor_loss.is_finite());
        let after = sac.nets.q1.params().to_vec();
        assert!(
            before.iter().zip(&after).any(|(a, b)| a != b),
            "the critic moved"
        );
        // After one step, target = (1 − τ)·old + τ·new.
        for ((t, o), w) in sac.nets.q1_target.params().iter().zip(&before).zip(&after) {
            assert!((t - (0.995 * o + 0.005 * w)).abs() < 1e-6);
        }
        assert_eq!(sac.updates(), 1);
    }

    #[test]
    fn truncation_is_stored_as_non_terminal() {
        // ToyRun never terminates, so its 200-step time limits must all be stored as 0.
        let mut env = toy_env(Arc::new(ToyRun), &TaskParams::nominal()).unwrap();
        let mut sac = Sac::for_env(
            &env,
            SacConfig {
                warmup_steps: 10_000,
                ..small()
            },
        )
        .unwrap();
        let tc = TrainConfig {
            total_steps: 450,
            ..TrainConfig::default()
        };
        sac.train(&mut env, &tc, |_| ControlFlow::Continue(()))
            .unwrap();
        assert_eq!(sac.history().episodes.len(), 2);
        assert!(sac.replay().parts().terminated.iter().all(|&t| t == 0.0));
        assert_eq!(sac.replay().len(), 450);
    }

    #[test]
    fn leaving_the_box_is_stored_as_terminal() {
        // ToyReach terminates outside |x|, |y| ≤ 5: full thrust along +x gets there.
        let mut env = toy_env(Arc::new(ToyReach::default()), &TaskParams::nominal()).unwrap();
        let sac = Sac::for_env(&env, small()).unwrap();
        let mut buffer = ReplayBuffer::new(4, 2, 1000);
        let mut obs = env.reset(Some(0)).unwrap();
        loop {
            let st = env.step(&[1.0, 0.0]).unwrap();
            buffer.push(&obs, &[1.0, 0.0], st.reward, &st.obs, st.terminated);
            if st.done() {
                assert!(st.terminated);
                break;
            }
            obs = st.obs;
        }
        let t = buffer.parts().terminated;
        assert_eq!(t.last(), Some(&1.0));
        assert_eq!(t.iter().sum::<f32>(), 1.0);
        drop(sac);
    }

    #[test]
    fn masked_observations_are_invisible() {
        let cfg = SacConfig {
            masked_observations: vec![0],
            warmup_steps: 0,
            ..small()
        };
        let mut env = toy_env(Arc::new(ToyReach::default()), &TaskParams::nominal()).unwrap();
        let mut sac = Sac::for_env(&env, cfg).unwrap();
        let p = sac.policy().unwrap();
        assert_eq!(p.act(&[5.0, 0.2, 0.1, 0.0]), p.act(&[-3.0, 0.2, 0.1, 0.0]));
        assert_ne!(p.act(&[0.0, 5.0, 0.1, 0.0]), p.act(&[0.0, -3.0, 0.1, 0.0]));
        let tc = TrainConfig {
            total_steps: 40,
            ..TrainConfig::default()
        };
        sac.train(&mut env, &tc, |_| ControlFlow::Continue(()))
            .unwrap();
        let parts = sac.replay().parts();
        assert!(parts.obs.chunks(4).all(|r| r[0] == 0.0));
        assert!(parts.next_obs.chunks(4).all(|r| r[0] == 0.0 && r[1] != 0.0));
        let bad = SacConfig {
            masked_observations: vec![4],
            ..small()
        };
        assert!(matches!(Sac::for_env(&env, bad), Err(SacError::Config(_))));
    }

    #[test]
    fn bad_configs_are_rejected() {
        let s = space(1);
        for cfg in [
            SacConfig {
                hidden: vec![],
                ..small()
            },
            SacConfig {
                tau: 0.0,
                ..small()
            },
            SacConfig {
                log_std_min: 3.0,
                ..small()
            },
        ] {
            assert!(matches!(Sac::new(2, &s, cfg), Err(SacError::Config(_))));
        }
        let unbounded = BoxSpace {
            low: vec![f64::NEG_INFINITY],
            high: vec![1.0],
        };
        assert!(matches!(
            Sac::new(2, &unbounded, small()),
            Err(SacError::Config(_))
        ));
    }

    #[test]
    fn config_rejects_unknown_fields_and_fills_defaults() {
        let c: SacConfig = toml::from_str("batch_size = 64").unwrap();
        assert_eq!(c.batch_size, 64);
        assert_eq!(c.hidden, vec![256, 256]);
        assert!(toml::from_str::<SacConfig>("batchsize = 64").is_err());
        assert!(toml::from_str::<TrainConfig>("total_step = 5").is_err());
    }
}

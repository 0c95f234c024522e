//! Soft Actor-Critic (Haarnoja et al. 2018, with the automatic temperature of the follow-up
//! paper) on candle's CPU device, trainable on any [`Environment`].
//!
//! - [`Sac`] is the learner: a tanh-squashed Gaussian actor, twin Q critics with Polyak-averaged
//!   target copies, a learned entropy temperature `α` (target entropy `−|A|` by default), a
//!   [`ReplayBuffer`] and uniform random warm-up actions. Every random draw (initial weights,
//!   warm-up actions, exploration noise, minibatches, environment resets) comes from generators
//!   seeded by [`SacConfig::seed`].
//! - [`SacPolicy`] is the trained behaviour as a deterministic [`Policy`]: the actor's mean,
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
//! training generator is re-seeded from `(seed, step)`. Two things restart: the episode that was
//! running (a new one begins) and the Adam moments (candle-nn's `AdamW` does not expose them;
//! Adam's bias correction makes fresh moments behave as at the start of training). If the
//! replay buffer was not saved it refills from the resumed policy, and updates wait until it
//! holds a batch.

use std::collections::HashMap;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use crate::model::matmul_acc;
use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::Policy;
use super::eval::{EvalError, evaluate};
use super::replay::{ReplayBuffer, ReplayParts};
use crate::data::write_atomic;
use crate::env::{BoxSpace, EnvError, Environment};
use crate::nn::{Activation, Mlp};
use crate::physics::PhysicsError;

/// Name of the metadata file inside a SAC folder.
pub const META_FILE: &str = "sac.json";
/// Version of the folder layout this build reads and writes.
pub const FORMAT: u32 = 1;
const WEIGHTS_PREFIX: &str = "sac-weights-";
const REPLAY_PREFIX: &str = "sac-replay-";
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Errors of SAC construction, training and files.
#[derive(Debug, thiserror::Error)]
pub enum SacError {
    /// A tensor operation failed.
    #[error("tensor error: {0}")]
    Tensor(#[from] candle_core::Error),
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

/// SAC hyperparameters (stored with a saved learner).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SacConfig {
    /// Hidden layer widths of the actor and of each critic. Default `[256, 256]`.
    pub hidden: Vec<usize>,
    /// Hidden nonlinearity. Default `relu`.
    pub activation: Activation,
    /// Adam learning rate of the actor. Default 3e-4.
    pub actor_lr: f64,
    /// Adam learning rate of the critics. Default 3e-4.
    pub critic_lr: f64,
    /// Adam learning rate of `log α`. Default 3e-4.
    pub alpha_lr: f64,
    /// Minibatch size. Default 256.
    pub batch_size: usize,
    /// Discount `γ`. Default 0.99.
    pub gamma: f64,
    /// Polyak rate `τ` of the target critics (`θ' ← τθ + (1−τ)θ'`). Default 0.005.
    pub tau: f64,
    /// Replay capacity in transitions. Default 1 000 000.
    pub buffer_capacity: usize,
    /// Environment steps with uniform random actions before the actor acts and updates start.
    /// Default 10 000.
    pub warmup_steps: usize,
    /// Environment steps between update rounds. Default 1.
    pub update_every: usize,
    /// Gradient steps per update round. Default 1.
    pub gradient_steps: usize,
    /// Initial temperature `α`. Default 1.0.
    pub initial_alpha: f64,
    /// Learn `α` towards the target entropy; `false` keeps `initial_alpha`. Default true.
    pub learn_alpha: bool,
    /// Target entropy of the squashed policy; `None` means `−|A|`. Default `None`.
    pub target_entropy: Option<f64>,
    /// Lower bound of the actor's log standard deviation. Default −5.
    pub log_std_min: f64,
    /// Upper bound of the actor's log standard deviation. Default 2.
    pub log_std_max: f64,
    /// Observation components the networks do not see (they are set to 0 before every
    /// network input), such as an absolute position that grows without bound and says nothing
    /// about the best action: HalfCheetah's `rootx` (`[0]`), Ant's torso x, y (`[0, 1]`).
    /// Default none.
    pub masked_observations: Vec<usize>,
    /// Seed of every random draw. Default 0.
    pub seed: u64,
}

impl Default for SacConfig {
    fn default() -> Self {
        Self {
            hidden: vec![256, 256],
            activation: Activation::Relu,
            actor_lr: 3e-4,
            critic_lr: 3e-4,
            alpha_lr: 3e-4,
            batch_size: 256,
            gamma: 0.99,
            tau: 0.005,
            buffer_capacity: 1_000_000,
            warmup_steps: 10_000,
            update_every: 1,
            gradient_steps: 1,
            initial_alpha: 1.0,
            learn_alpha: true,
            target_entropy: None,
            log_std_min: -5.0,
            log_std_max: 2.0,
            masked_observations: Vec::new(),
            seed: 0,
        }
    }
}

impl SacConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), SacError> {
        let bad = |m: String| Err(SacError::Config(m));
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return bad(format!(
                "hidden widths must be non-empty and positive, got {:?}",
                self.hidden
            ));
        }
        for (name, v) in [
            ("actor_lr", self.actor_lr),
            ("critic_lr", self.critic_lr),
            ("alpha_lr", self.alpha_lr),
            ("initial_alpha", self.initial_alpha),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} must be positive and finite, got {v}"));
            }
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad(format!("gamma must be in [0, 1], got {}", self.gamma));
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return bad(format!("tau must be in (0, 1], got {}", self.tau));
        }
        if self.batch_size == 0 || self.buffer_capacity == 0 {
            return bad("batch_size and buffer_capacity must be positive".into());
        }
        if self.update_every == 0 || self.gradient_steps == 0 {
            return bad("update_every and gradient_steps must be positive".into());
        }
        if !(self.log_std_min.is_finite()
            && self.log_std_max.is_finite()
            && self.log_std_min < self.log_std_max)
        {
            return bad(format!(
                "need finite log_std_min < log_std_max, got {} and {}",
                self.log_std_min, self.log_std_max
            ));
        }
        if self.target_entropy.is_some_and(|t| !t.is_finite()) {
            return bad("target_entropy must be finite".into());
        }
        Ok(())
    }
}

/// How [`Sac::train`] runs: length, checkpoints and evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Environment step count at which training stops, counted from the start of training (a
    /// resumed run stops at the same step as an uninterrupted one). Default 1 000 000.
    pub total_steps: usize,
    /// Checkpoint period in environment steps; 0 writes only the final checkpoint.
    /// Default 50 000.
    pub checkpoint_every: usize,
    /// Folder for checkpoints; `None` writes none. Default `None`.
    pub checkpoint_dir: Option<PathBuf>,
    /// Whether checkpoints include the replay buffer (up to `capacity × (2·obs + act + 2) × 4`
    /// bytes). Default true.
    pub save_replay: bool,
    /// Deterministic-evaluation period in environment steps, checked when an episode ends;
    /// 0 never evaluates. Default 0.
    pub eval_every: usize,
    /// Episodes per evaluation (the same start states every time). Default 5.
    pub eval_episodes: usize,
    /// Step cap of an evaluation episode (for environments without a time limit). Default 1000.
    pub eval_max_steps: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            total_steps: 1_000_000,
            checkpoint_every: 50_000,
            checkpoint_dir: None,
            save_replay: true,
            eval_every: 0,
            eval_episodes: 5,
            eval_max_steps: 1000,
        }
    }
}

/// One finished training episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Index of the episode (0-based, over the whole training).
    pub episode: usize,
    /// Environment step count when it ended.
    pub step: usize,
    /// Its length in steps.
    pub length: usize,
    /// Its total (undiscounted) reward.
    pub total_reward: f64,
}

/// One deterministic evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalRecord {
    /// Environment step count when it ran.
    pub step: usize,
    /// Mean total reward over the evaluation episodes.
    pub mean_return: f64,
    /// Each episode's total reward.
    pub returns: Vec<f64>,
}

/// The learning curve: every training episode and every evaluation.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct History {
    /// Training episodes in order.
    pub episodes: Vec<EpisodeRecord>,
    /// Evaluations in order.
    pub evals: Vec<EvalRecord>,
}

/// Losses and temperature of the last gradient step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// Sum of both critics' mean squared TD errors.
    pub critic_loss: f32,
    /// Actor loss `E[α log π − min Q]`.
    pub actor_loss: f32,
    /// Temperature used in the step.
    pub alpha: f32,
    /// Mean `−log π` of the minibatch (an entropy estimate).
    pub entropy: f32,
}

/// What [`Sac::train`] reports to its progress callback.
#[derive(Debug, Clone, PartialEq)]
pub enum TrainEvent {
    /// An environment step was taken (sent after every step; `step` counts from the start of
    /// training, so a progress bar's position is `step` and its length `total_steps`).
    Step {
        /// Steps taken so far.
        step: usize,
        /// Step count at which training stops.
        total_steps: usize,
    },
    /// A training episode ended.
    Episode(EpisodeRecord),
    /// A deterministic evaluation finished.
    Eval(EvalRecord),
    /// A checkpoint was written.
    Checkpoint {
        /// Step it holds.
        step: usize,
        /// Its folder.
        dir: PathBuf,
    },
}

/// Reference to a data file in `sac.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileRef {
    file: String,
    bytes: u64,
    checksum: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReplayRef {
    #[serde(flatten)]
    file: FileRef,
    head: usize,
    capacity: usize,
    len: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SacMeta {
    format: u32,
    observation_dim: usize,
    action_dim: usize,
    action_low: Vec<f64>,
    action_high: Vec<f64>,
    config: SacConfig,
    step: usize,
    resets: usize,
    updates: usize,
    weights: FileRef,
    replay: Option<ReplayRef>,
    history: History,
}

// ---------------------------------------------------------------------------------------------
// Seeds and checksums
// ---------------------------------------------------------------------------------------------

fn splitmix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// A seed for stream `salt`, position `index`, derived from the user's seed.
fn derive_seed(seed: u64, salt: u64, index: u64) -> u64 {
    splitmix(splitmix(seed ^ salt) ^ index)
}

const SALT_INIT: u64 = 0x5AC0_0001;
const SALT_TRAIN: u64 = 0x5AC0_0002;
const SALT_RESET: u64 = 0x5AC0_0003;
const SALT_EVAL: u64 = 0x5AC0_0004;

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

// ---------------------------------------------------------------------------------------------
// Network helpers
// ---------------------------------------------------------------------------------------------

/// Forward pass; with `track == false` the weights are detached, so no gradient flows into
/// them (targets, and the critics inside the actor loss) and no graph is recorded for them.
fn forward(net: &Mlp, x: &Tensor, track: bool) -> candle_core::Result<Tensor> {
    let last = net.weights.len() - 1;
    let mut h = x.clone();
    for (i, (w, b)) in net.weights.iter().zip(&net.biases).enumerate() {
        let (w, b) = if track {
            (w.as_tensor().clone(), b.as_tensor().clone())
        } else {
            (w.as_tensor().detach(), b.as_tensor().detach())
        };
        h = if track {
            // The bias enters as `1·bᵀ` so its gradient is a GEMM (`1ᵀ·g`), much faster in
            // candle than the row reduction a broadcast add's backward pass performs.
            let ones = Tensor::ones((h.dim(0)?, 1), h.dtype(), h.device())?;
            (h.matmul(&w)? + ones.matmul(&b.unsqueeze(0)?)?)?
        } else {
            h.matmul(&w)?.broadcast_add(&b)?
        };
        if i < last {
            h = net.activation.forward(&h)?;
        }
    }
    Ok(h)
}

/// `softplus(x) = log(1 + eˣ)`, computed without overflow.
fn softplus(x: &Tensor) -> candle_core::Result<Tensor> {
    x.relu()? + (x.abs()?.neg()?.exp()? + 1.0)?.log()?
}

/// `y = r + γ (1 − terminated) · soft_next`: truncated transitions have `terminated = 0` and are
/// bootstrapped; only true terminal states cut the return.
pub(crate) fn td_target(
    rewards: &Tensor,
    terminated: &Tensor,
    soft_next: &Tensor,
    gamma: f64,
) -> candle_core::Result<Tensor> {
    let not_done = terminated.affine(-gamma, gamma)?;
    rewards + (not_done * soft_next)?
}

/// The first multiple of `period` after `step` (`usize::MAX` when `period` is 0: never).
fn next_multiple(step: usize, period: usize) -> usize {
    step.checked_div(period)
        .map_or(usize::MAX, |q| (q + 1).saturating_mul(period))
}

fn polyak(target: &Mlp, source: &Mlp, tau: f64) -> candle_core::Result<()> {
    for (t, s) in target.vars().iter().zip(source.vars()) {
        let mixed = ((t.as_tensor() * (1.0 - tau))? + (s.as_tensor() * tau)?)?;
        t.set(&mixed)?;
    }
    Ok(())
}

fn adam(vars: Vec<Var>, lr: f64) -> candle_core::Result<AdamW> {
    AdamW::new(
        vars,
        ParamsAdamW {
            lr,
            weight_decay: 0.0,
            ..ParamsAdamW::default()
        },
    )
}

// ---------------------------------------------------------------------------------------------
// The learner
// ---------------------------------------------------------------------------------------------

/// The SAC learner (see the module documentation).
pub struct Sac {
    cfg: SacConfig,
    observation_dim: usize,
    action_dim: usize,
    low: Vec<f64>,
    high: Vec<f64>,
    target_entropy: f64,
    actor: Mlp,
    q1: Mlp,
    q2: Mlp,
    q1_target: Mlp,
    q2_target: Mlp,
    log_alpha: Var,
    actor_opt: AdamW,
    critic_opt: AdamW,
    alpha_opt: AdamW,
    replay: ReplayBuffer,
    rng: StdRng,
    step: usize,
    resets: usize,
    updates: usize,
    history: History,
    last_update: Option<UpdateStats>,
    device: Device,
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
        let device = Device::Cpu;
        let mut init = StdRng::seed_from_u64(derive_seed(cfg.seed, SALT_INIT, 0));
        let mut sizes = vec![observation_dim];
        sizes.extend(&cfg.hidden);
        sizes.push(2 * action_dim);
        let actor = Mlp::new(&sizes, cfg.activation, &mut init, &device)?;
        let mut qsizes = vec![observation_dim + action_dim];
        qsizes.extend(&cfg.hidden);
        qsizes.push(1);
        let q1 = Mlp::new(&qsizes, cfg.activation, &mut init, &device)?;
        let q2 = Mlp::new(&qsizes, cfg.activation, &mut init, &device)?;
        let q1_target = q1.deep_clone()?;
        let q2_target = q2.deep_clone()?;
        let log_alpha = Var::from_tensor(&Tensor::new(&[cfg.initial_alpha.ln() as f32], &device)?)?;
        let actor_opt = adam(actor.vars(), cfg.actor_lr)?;
        let mut critic_vars = q1.vars();
        critic_vars.extend(q2.vars());
        let critic_opt = adam(critic_vars, cfg.critic_lr)?;
        let alpha_opt = adam(vec![log_alpha.clone()], cfg.alpha_lr)?;
        Ok(Self {
            target_entropy: cfg.target_entropy.unwrap_or(-(action_dim as f64)),
            replay: ReplayBuffer::new(observation_dim, action_dim, cfg.buffer_capacity),
            rng: StdRng::seed_from_u64(derive_seed(cfg.seed, SALT_TRAIN, 0)),
            observation_dim,
            action_dim,
            low: space.low.clone(),
            high: space.high.clone(),
            actor,
            q1,
            q2,
            q1_target,
            q2_target,
            log_alpha,
            actor_opt,
            critic_opt,
            alpha_opt,
            step: 0,
            resets: 0,
            updates: 0,
            history: History::default(),
            last_update: None,
            device,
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
        let v: Vec<f32> = self.log_alpha.as_tensor().exp()?.to_vec1()?;
        Ok(f64::from(v[0]))
    }

    /// The current deterministic policy (a copy of the actor's weights).
    pub fn policy(&self) -> Result<SacPolicy, SacError> {
        SacPolicy::from_actor(
            &self.actor,
            &self.low,
            &self.high,
            &self.cfg.masked_observations,
        )
        .map_err(SacError::Tensor)
    }

    /// Squashed Gaussian sample `a = tanh(μ + σ ε)` and its log-density, both `(n, ·)`.
    ///
    /// `log π(a) = Σ log N(u; μ, σ) − Σ log(1 − tanh²u)`, with the Jacobian term written as
    /// `2 (log 2 − u − softplus(−2u))` so it stays finite when `|u|` is large.
    fn sample_pi(
        &self,
        obs: &Tensor,
        noise: &Tensor,
        track: bool,
    ) -> candle_core::Result<(Tensor, Tensor)> {
        let ad = self.action_dim;
        let out = forward(&self.actor, obs, track)?;
        let mean = out.narrow(1, 0, ad)?;
        let (lo, hi) = (self.cfg.log_std_min, self.cfg.log_std_max);
        // Smoothly bounded log σ (no dead gradient at a clamp).
        let log_std = out
            .narrow(1, ad, ad)?
            .tanh()?
            .affine(0.5 * (hi - lo), 0.5 * (hi + lo))?;
        let u = (mean + (log_std.exp()? * noise)?)?;
        let a = u.tanh()?;
        let gauss = ((noise.sqr()? * -0.5)? - &log_std)?.affine(1.0, -0.5 * LN_2PI)?;
        let log_det = (u.neg()? - softplus(&u.affine(-2.0, 0.0)?)?)?
            .affine(2.0, 2.0 * std::f64::consts::LN_2)?;
        let logp = (gauss - log_det)?.sum_keepdim(1)?;
        Ok((a, logp))
    }

    fn q_min(&self, target: bool, sa: &Tensor, track: bool) -> candle_core::Result<Tensor> {
        let (a, b) = if target {
            (&self.q1_target, &self.q2_target)
        } else {
            (&self.q1, &self.q2)
        };
        forward(a, sa, track)?.minimum(&forward(b, sa, track)?)
    }

    fn normal(&mut self, rows: usize) -> candle_core::Result<Tensor> {
        let v: Vec<f32> = (0..rows * self.action_dim)
            .map(|_| self.rng.sample(StandardNormal))
            .collect();
        Tensor::from_vec(v, (rows, self.action_dim), &self.device)
    }

    /// The exploration action in `[-1, 1]^|A|`: uniform during warm-up, then a sample of the
    /// stochastic actor.
    fn explore(&mut self, obs: &[f64]) -> Result<Vec<f32>, SacError> {
        if self.step < self.cfg.warmup_steps {
            return Ok((0..self.action_dim)
                .map(|_| self.rng.random_range(-1.0f32..=1.0))
                .collect());
        }
        let x: Vec<f32> = self.masked(obs).iter().map(|&v| v as f32).collect();
        let x = Tensor::from_vec(x, (1, self.observation_dim), &self.device)?;
        let noise = self.normal(1)?;
        let (a, _) = self.sample_pi(&x, &noise, false)?;
        Ok(a.flatten_all()?.to_vec1()?)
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

    /// One gradient step on the critics, the actor and the temperature, then the Polyak update
    /// of the targets. Needs at least one stored transition.
    pub fn update(&mut self) -> Result<UpdateStats, SacError> {
        if self.replay.is_empty() {
            return Err(SacError::Config(
                "update needs a non-empty replay buffer".into(),
            ));
        }
        let (n, od, ad) = (self.cfg.batch_size, self.observation_dim, self.action_dim);
        let b = self.replay.sample(&mut self.rng, n);
        let dev = &self.device;
        let obs = Tensor::from_vec(b.obs, (n, od), dev)?;
        let act = Tensor::from_vec(b.actions, (n, ad), dev)?;
        let rew = Tensor::from_vec(b.rewards, (n, 1), dev)?;
        let next = Tensor::from_vec(b.next_obs, (n, od), dev)?;
        let term = Tensor::from_vec(b.terminated, (n, 1), dev)?;
        let alpha = self.alpha()?;

        // TD target: nothing here is tracked.
        let noise = self.normal(n)?;
        let (a2, logp2) = self.sample_pi(&next, &noise, false)?;
        let q_next = self.q_min(true, &Tensor::cat(&[&next, &a2], 1)?, false)?;
        let soft_next = (q_next - (logp2 * alpha)?)?;
        let y = td_target(&rew, &term, &soft_next, self.cfg.gamma)?.detach();

        // Critics.
        let sa = Tensor::cat(&[&obs, &act], 1)?;
        let e1 = (forward(&self.q1, &sa, true)? - &y)?.sqr()?.mean_all()?;
        let e2 = (forward(&self.q2, &sa, true)? - &y)?.sqr()?.mean_all()?;
        let critic_loss = (e1 + e2)?;
        self.critic_opt.backward_step(&critic_loss)?;

        // Actor, through the (just updated) critics with their weights detached.
        let noise = self.normal(n)?;
        let (a_pi, logp) = self.sample_pi(&obs, &noise, true)?;
        let q_pi = self.q_min(false, &Tensor::cat(&[&obs, &a_pi], 1)?, false)?;
        let actor_loss = ((&logp * alpha)? - q_pi)?.mean_all()?;
        self.actor_opt.backward_step(&actor_loss)?;

        // Temperature: raise α when the entropy is below target, lower it above.
        let logp = logp.detach();
        if self.cfg.learn_alpha {
            let gap = logp.affine(1.0, self.target_entropy)?;
            let alpha_loss = self
                .log_alpha
                .as_tensor()
                .broadcast_mul(&gap)?
                .mean_all()?
                .neg()?;
            self.alpha_opt.backward_step(&alpha_loss)?;
        }

        polyak(&self.q1_target, &self.q1, self.cfg.tau)?;
        polyak(&self.q2_target, &self.q2, self.cfg.tau)?;
        self.updates += 1;
        let stats = UpdateStats {
            critic_loss: critic_loss.to_scalar()?,
            actor_loss: actor_loss.to_scalar()?,
            alpha: alpha as f32,
            entropy: -logp.mean_all()?.to_scalar::<f32>()?,
        };
        self.last_update = Some(stats);
        Ok(stats)
    }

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
        let mut obs = self.reset_env(env)?;
        let (mut ep_return, mut ep_len) = (0.0, 0usize);
        while self.step < tc.total_steps {
            let a = self.explore(&obs)?;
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

            if episode_over {
                if self.step >= next_eval {
                    next_eval = next_multiple(self.step, tc.eval_every);
                    let rec = self.evaluate(env, tc)?;
                    if progress(&TrainEvent::Eval(rec)).is_break() {
                        return Ok(());
                    }
                }
                obs = self.reset_env(env)?;
                ep_return = 0.0;
                ep_len = 0;
            }

            if let Some(dir) = &tc.checkpoint_dir
                && tc.checkpoint_every > 0
                && self.step.is_multiple_of(tc.checkpoint_every)
            {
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

    // -----------------------------------------------------------------------------------------
    // Files
    // -----------------------------------------------------------------------------------------

    /// Saves the learner (weights, counters, learning curve and the replay buffer) to `dir`.
    pub fn save(&self, dir: &Path) -> Result<(), SacError> {
        self.save_with(dir, true)
    }

    /// Saves the learner to `dir`, with or without the replay buffer.
    pub fn save_with(&self, dir: &Path, with_replay: bool) -> Result<(), SacError> {
        std::fs::create_dir_all(dir).map_err(|e| file_err(dir, format!("cannot create: {e}")))?;
        let mut tensors: Vec<(String, Tensor)> = Vec::new();
        for (prefix, net) in [
            ("actor", &self.actor),
            ("q1", &self.q1),
            ("q2", &self.q2),
            ("q1_target", &self.q1_target),
            ("q2_target", &self.q2_target),
        ] {
            tensors.extend(net.named_tensors(prefix));
        }
        tensors.push(("log_alpha".into(), self.log_alpha.as_tensor().clone()));
        let weights_name = format!("{WEIGHTS_PREFIX}{:010}.safetensors", self.step);
        let weights = write_data(&dir.join(&weights_name), &weights_name, tensors)?;

        let replay = if with_replay && !self.replay.is_empty() {
            let p = self.replay.parts();
            let len = p.rewards.len();
            let dev = &self.device;
            let tensors = vec![
                (
                    "obs".to_string(),
                    Tensor::from_vec(p.obs, (len, p.observation_dim), dev)?,
                ),
                (
                    "actions".to_string(),
                    Tensor::from_vec(p.actions, (len, p.action_dim), dev)?,
                ),
                (
                    "rewards".to_string(),
                    Tensor::from_vec(p.rewards, len, dev)?,
                ),
                (
                    "next_obs".to_string(),
                    Tensor::from_vec(p.next_obs, (len, p.observation_dim), dev)?,
                ),
                (
                    "terminated".to_string(),
                    Tensor::from_vec(p.terminated, len, dev)?,
                ),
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
        let tensors = read_data(&wpath, &meta.weights)?;
        for (prefix, net) in [
            ("actor", &sac.actor),
            ("q1", &sac.q1),
            ("q2", &sac.q2),
            ("q1_target", &sac.q1_target),
            ("q2_target", &sac.q2_target),
        ] {
            net.load_named(&tensors, prefix)
                .map_err(|m| file_err(&wpath, m))?;
        }
        let la = tensors
            .get("log_alpha")
            .ok_or_else(|| file_err(&wpath, "tensor `log_alpha` is missing"))?;
        if la.dims() != [1] {
            return Err(file_err(
                &wpath,
                format!("tensor `log_alpha` has shape {:?}, expected [1]", la.dims()),
            ));
        }
        sac.log_alpha.set(&la.to_dtype(DType::F32)?)?;

        if let Some(r) = &meta.replay {
            let rpath = dir.join(&r.file.file);
            let t = read_data(&rpath, &r.file)?;
            let get = |name: &str| -> Result<Vec<f32>, SacError> {
                let x = t
                    .get(name)
                    .ok_or_else(|| file_err(&rpath, format!("tensor `{name}` is missing")))?;
                Ok(x.to_dtype(DType::F32)?.flatten_all()?.to_vec1()?)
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
        sac.rng = StdRng::seed_from_u64(derive_seed(sac.cfg.seed, SALT_TRAIN, meta.step as u64));
        Ok(sac)
    }
}

/// Serialises `tensors` to `path` atomically and returns its reference for `sac.json`.
fn write_data(
    path: &Path,
    name: &str,
    tensors: Vec<(String, Tensor)>,
) -> Result<FileRef, SacError> {
    let bytes = safetensors::tensor::serialize(tensors, None)
        .map_err(|e| file_err(path, format!("cannot encode: {e}")))?;
    write_atomic(path, &bytes).map_err(|e| file_err(path, format!("cannot write: {e}")))?;
    Ok(FileRef {
        file: name.to_string(),
        bytes: bytes.len() as u64,
        checksum: format!("{:016x}", checksum(&bytes)),
    })
}

/// Reads a data file, checking its size and checksum before parsing it.
fn read_data(path: &Path, r: &FileRef) -> Result<HashMap<String, Tensor>, SacError> {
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
    candle_core::safetensors::load_buffer(&bytes, &Device::Cpu)
        .map_err(|e| file_err(path, format!("not a valid safetensors file: {e}")))
}

fn read_meta(dir: &Path) -> Result<(SacMeta, PathBuf), SacError> {
    let path = dir.join(META_FILE);
    let bytes = std::fs::read(&path).map_err(|e| file_err(&path, format!("cannot read: {e}")))?;
    let meta: SacMeta = serde_json::from_slice(&bytes)
        .map_err(|e| file_err(&path, format!("not a valid SAC metadata file: {e}")))?;
    if meta.format != FORMAT {
        return Err(file_err(
            &path,
            format!("format {} but this build reads {FORMAT}", meta.format),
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

// ---------------------------------------------------------------------------------------------
// The deterministic policy
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, PartialEq)]
struct Dense {
    inputs: usize,
    outputs: usize,
    /// `(inputs, outputs)` row-major.
    w: Vec<f32>,
    b: Vec<f32>,
}

/// Rows per block of [`SacPolicy::act_batch`]: enough for the GEMM kernel to run at speed, few
/// enough that a block's activations stay in L2; blocks are spread over rayon's threads.
const BLOCK_ROWS: usize = 128;

/// A trained SAC actor used deterministically: `a = low + (tanh(μ(s)) + 1)/2 · (high − low)`.
///
/// Made by [`Sac::policy`] or loaded from a saved folder with [`SacPolicy::load`]; it holds
/// plain `f32` weights (only the mean head of the last layer), so it is cheap to clone and
/// share across threads. A wrong-length observation gives NaN actions, which an environment
/// rejects as non-finite.
#[derive(Debug, Clone, PartialEq)]
pub struct SacPolicy {
    observation_dim: usize,
    action_dim: usize,
    activation: Activation,
    layers: Vec<Dense>,
    low: Vec<f32>,
    high: Vec<f32>,
    masked: Vec<usize>,
}

impl SacPolicy {
    fn from_actor(
        actor: &Mlp,
        low: &[f64],
        high: &[f64],
        masked: &[usize],
    ) -> candle_core::Result<Self> {
        let ad = low.len();
        let last = actor.weights.len() - 1;
        let mut layers = Vec::with_capacity(actor.weights.len());
        for (i, (w, b)) in actor.weights.iter().zip(&actor.biases).enumerate() {
            let (inputs, outputs) = w.dims2()?;
            let w: Vec<f32> = w.as_tensor().flatten_all()?.to_vec1()?;
            let b: Vec<f32> = b.as_tensor().to_vec1()?;
            layers.push(if i == last {
                // Keep the mean half (the first `ad` columns) of the output layer.
                let w = w
                    .chunks_exact(outputs)
                    .flat_map(|row| row[..ad].iter().copied())
                    .collect();
                Dense {
                    inputs,
                    outputs: ad,
                    w,
                    b: b[..ad].to_vec(),
                }
            } else {
                Dense {
                    inputs,
                    outputs,
                    w,
                    b,
                }
            });
        }
        Ok(Self {
            observation_dim: actor.input_dim(),
            action_dim: ad,
            activation: actor.activation,
            layers,
            low: low.iter().map(|&v| v as f32).collect(),
            high: high.iter().map(|&v| v as f32).collect(),
            masked: masked.to_vec(),
        })
    }

    /// Loads the policy (the actor only) from a folder written by [`Sac::save`].
    pub fn load(dir: &Path) -> Result<Self, SacError> {
        let (meta, meta_path) = read_meta(dir)?;
        let space = BoxSpace {
            low: meta.action_low.clone(),
            high: meta.action_high.clone(),
        };
        if meta.observation_dim == 0 || meta.action_dim == 0 {
            return Err(file_err(&meta_path, "dimensions must be positive"));
        }
        // Shapes come from the configuration; the (cheap) random init is overwritten.
        let mut sizes = vec![meta.observation_dim];
        sizes.extend(&meta.config.hidden);
        sizes.push(2 * meta.action_dim);
        let device = Device::Cpu;
        let actor = Mlp::new(
            &sizes,
            meta.config.activation,
            &mut StdRng::seed_from_u64(0),
            &device,
        )?;
        let wpath = dir.join(&meta.weights.file);
        let tensors = read_data(&wpath, &meta.weights)?;
        actor
            .load_named(&tensors, "actor")
            .map_err(|m| file_err(&wpath, m))?;
        if meta
            .config
            .masked_observations
            .iter()
            .any(|&i| i >= meta.observation_dim)
        {
            return Err(file_err(&meta_path, "a masked observation is out of range"));
        }
        Ok(Self::from_actor(
            &actor,
            &space.low,
            &space.high,
            &meta.config.masked_observations,
        )?)
    }

    fn forward_block(&self, obs: &[f32], out: &mut [f32]) {
        let n = obs.len() / self.observation_dim;
        let mut src = obs.to_vec();
        if !self.masked.is_empty() {
            for row in src.chunks_exact_mut(self.observation_dim) {
                for &i in &self.masked {
                    row[i] = 0.0;
                }
            }
        }
        let mut dst = Vec::new();
        for (li, l) in self.layers.iter().enumerate() {
            dst.clear();
            for _ in 0..n {
                dst.extend_from_slice(&l.b);
            }
            matmul_acc(n, l.outputs, l.inputs, &mut dst, &src, &l.w);
            if li + 1 < self.layers.len() {
                let act = self.activation;
                dst.iter_mut().for_each(|v| *v = act.scalar(*v));
            }
            std::mem::swap(&mut src, &mut dst);
        }
        let ad = self.action_dim;
        for (row_out, row) in out.chunks_exact_mut(ad).zip(src.chunks_exact(ad)) {
            for (k, (o, m)) in row_out.iter_mut().zip(row).enumerate() {
                let (lo, hi) = (self.low[k], self.high[k]);
                *o = (lo + 0.5 * (m.tanh() + 1.0) * (hi - lo)).clamp(lo, hi);
            }
        }
    }
}

impl Policy for SacPolicy {
    fn observation_dim(&self) -> usize {
        self.observation_dim
    }

    fn action_dim(&self) -> usize {
        self.action_dim
    }

    fn act(&self, obs: &[f64]) -> Vec<f64> {
        if obs.len() != self.observation_dim {
            return vec![f64::NAN; self.action_dim];
        }
        let x: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
        let mut out = vec![0.0f32; self.action_dim];
        self.forward_block(&x, &mut out);
        out.into_iter().map(f64::from).collect()
    }

    fn act_batch(&self, obs: &[f32], out: &mut [f32]) {
        let (od, ad) = (self.observation_dim, self.action_dim);
        let rows = (obs.len() / od).min(out.len() / ad);
        let (obs, out) = (&obs[..rows * od], &mut out[..rows * ad]);
        if rows <= BLOCK_ROWS {
            self.forward_block(obs, out);
            return;
        }
        out.par_chunks_mut(BLOCK_ROWS * ad)
            .zip(obs.par_chunks(BLOCK_ROWS * od))
            .for_each(|(o, s)| self.forward_block(s, o));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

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
        let d = Device::Cpu;
        let r = Tensor::new(&[[1.0f32], [1.0]], &d).unwrap();
        let term = Tensor::new(&[[0.0f32], [1.0]], &d).unwrap();
        let soft = Tensor::new(&[[10.0f32], [10.0]], &d).unwrap();
        let y: Vec<Vec<f32>> = td_target(&r, &term, &soft, 0.9).unwrap().to_vec2().unwrap();
        assert!(
            (y[0][0] - 10.0).abs() < 1e-5,
            "bootstrapped row: {}",
            y[0][0]
        );
        assert_eq!(y[1][0], 1.0, "terminal row keeps only the reward");
    }

    #[test]
    fn log_prob_matches_change_of_variables() {
        // One action dimension: compare with log N(u; μ, σ) − log(1 − tanh² u) in f64.
        let sac = Sac::new(3, &space(1), small()).unwrap();
        let d = Device::Cpu;
        let obs = Tensor::new(&[[0.3f32, -1.0, 2.0], [0.0, 0.5, -0.2]], &d).unwrap();
        let noise = Tensor::new(&[[0.7f32], [-2.5]], &d).unwrap();
        let (a, logp) = sac.sample_pi(&obs, &noise, false).unwrap();
        let out: Vec<Vec<f32>> = forward(&sac.actor, &obs, false).unwrap().to_vec2().unwrap();
        let a: Vec<Vec<f32>> = a.to_vec2().unwrap();
        let logp: Vec<Vec<f32>> = logp.to_vec2().unwrap();
        let (lo, hi) = (sac.cfg.log_std_min, sac.cfg.log_std_max);
        for (i, e) in [0.7f64, -2.5].iter().enumerate() {
            let mu = f64::from(out[i][0]);
            let log_std = lo + 0.5 * (hi - lo) * (f64::from(out[i][1]).tanh() + 1.0);
            let u = mu + log_std.exp() * e;
            let want = -0.5 * e * e - log_std - 0.5 * LN_2PI - (1.0 - u.tanh().powi(2)).ln();
            assert!((f64::from(a[i][0]) - u.tanh()).abs() < 1e-5);
            assert!(
                (f64::from(logp[i][0]) - want).abs() < 1e-3,
                "row {i}: {} vs {want}",
                logp[i][0]
            );
        }
    }

    #[test]
    fn policy_maps_mean_to_bounds_and_batches_like_single_rows() {
        let sac = Sac::new(3, &space(2), small()).unwrap();
        let p = sac.policy().unwrap();
        let d = Device::Cpu;
        let n = 300;
        let obs: Vec<f32> = (0..n * 3).map(|i| (i as f32 * 0.37).sin() * 3.0).collect();
        let mut out = vec![0.0f32; n * 2];
        p.act_batch(&obs, &mut out);
        let x = Tensor::from_vec(obs.clone(), (n, 3), &d).unwrap();
        let raw: Vec<Vec<f32>> = forward(&sac.actor, &x, false).unwrap().to_vec2().unwrap();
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
        let before = sac.q1.snapshot().unwrap();
        let stats = sac.update().unwrap();
        assert!(stats.critic_loss.is_finite() && stats.actor_loss.is_finite());
        let after = sac.q1.snapshot().unwrap();
        let moved = (&after[0] - &before[0])
            .unwrap()
            .abs()
            .unwrap()
            .sum_all()
            .unwrap();
        assert!(moved.to_scalar::<f32>().unwrap() > 0.0);
        // After one step, target = (1 − τ)·old + τ·new.
        let t: Vec<f32> = sac.q1_target.weights[0]
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        let o: Vec<f32> = before[0].flatten_all().unwrap().to_vec1().unwrap();
        let w: Vec<f32> = after[0].flatten_all().unwrap().to_vec1().unwrap();
        for ((t, o), w) in t.iter().zip(&o).zip(&w) {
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

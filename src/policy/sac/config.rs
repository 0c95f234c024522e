//! The settings of SAC: its hyperparameters ([`SacConfig`], stored with a saved learner) and how
//! [`Sac::train`](super::Sac::train)(super::Sac::train) runs ([`TrainConfig`]).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::SacError;
use crate::nn::Activation;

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

/// How [`Sac::train`](super::Sac::train) runs: length, checkpoints and evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Environment step count at which training stops, counted from the start of training (a
    /// resumed run stops at the same step as an uninterrupted one). Default 1 000 000.
    pub total_steps: usize,
    /// Checkpoint period in environment steps; 0 writes only the final checkpoint. A
    /// checkpoint is written at the first episode end at or after each multiple (so that a
    /// resumed run continues exactly as the uninterrupted one would), or mid-episode when an
    /// episode outlasts a whole further period (then the resumed run starts a new episode
    /// there). Default 50 000.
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

//! What SAC training records and reports: finished episodes, evaluations, the learning curve,
//! the last update's losses, and the progress events of [`Sac::train`](super::Sac::train)(super::Sac::train).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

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

/// What [`Sac::train`](super::Sac::train) reports to its progress callback.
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

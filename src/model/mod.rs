//! Dynamics models: the [`DynamicsModel`] contract, the normaliser, the MLP and the ENN, online
//! adaptation (FAMLE), the fused inference network planners run on, and [`PhysicsOracle`], the
//! engine's own dynamics behind the same contract (a planner's upper bound).
//!
//! Both learned models predict the next state as a normalised delta `(s' − s − μ_Δ) / σ_Δ` from
//! normalised inputs. For planning, a model is *frozen* into a [`FrozenNet`]: normalisation, the
//! task embedding and the residual `s + Δ` are folded into the weights, so one control step costs
//! one GEMM per layer over the whole population and nothing else.
//!
//! With [`ModelConfig::gaussian`] the network is PETS's probabilistic one: it also predicts a
//! soft-bounded log-variance per delta component and trains on the Gaussian negative
//! log-likelihood. Limitation: planning uses the mean (the frozen network keeps only the mean
//! columns); trajectory sampling does not draw from the predicted noise, which is available
//! through [`NeuralModel::aleatoric_std`].

mod adapt;
mod dynamics;
mod ensemble;
mod frozen;
mod normalizer;
mod oracle;

pub use adapt::{AdaptConfig, EmbeddingSelection, Window};
pub use dynamics::{ModelConfig, NeuralModel, Prepared};
pub use ensemble::{Ensemble, EnsembleConfig, Propagation, bootstrap, member_seed};
pub use frozen::FrozenNet;
pub(crate) use frozen::matmul_acc;
pub use normalizer::Normalizer;
pub use oracle::PhysicsOracle;

use std::sync::Arc;

/// Errors of model construction, training, adaptation and prediction.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A network operation or parameter file failed.
    #[error(transparent)]
    Nn(#[from] crate::nn::NnError),
    /// Buffers of the wrong size were given.
    #[error("{what}: expected {expected} values, got {got}")]
    Shape {
        /// Which buffer.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A non-finite value in the input.
    #[error("{0} contains a non-finite value")]
    NonFinite(&'static str),
    /// The context does not fit this model.
    #[error("context: {0}")]
    Context(String),
    /// Bad configuration.
    #[error("invalid model configuration: {0}")]
    Config(String),
    /// Reading or writing a model file failed.
    #[error("model file {path}: {message}")]
    File {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// No data to train or adapt on.
    #[error("no data: {0}")]
    NoData(String),
    /// Training produced a non-finite loss or weight: the learning rate is too large for this
    /// model and data. The model keeps the last iteration that stayed finite.
    #[error(
        "training diverged at iteration {iteration} (task {task}): inner loss {loss}, or a \
         non-finite weight; lower the inner learning rate (with a Gaussian head, or raise \
         nll_beta towards 1)"
    )]
    Diverged {
        /// The 0-based iteration whose inner loop diverged.
        iteration: usize,
        /// The task it trained.
        task: usize,
        /// That iteration's inner loss (finite when only a weight went non-finite).
        loss: f32,
    },
}

/// The adapted model a planner predicts with (FAMLE's `φ_test, h_test`), produced by
/// [`DynamicsModel::adapt`] every control step.
#[derive(Debug, Clone, Default)]
pub struct Context {
    /// The adapted network with embedding and normalisation folded in (`None` for models that
    /// predict without one, such as the toy ground truth).
    pub net: Option<Arc<FrozenNet>>,
    /// The embedding used (after adaptation), for ENN models.
    pub embedding: Option<Vec<f32>>,
    /// Index of the training embedding adaptation started from, for ENN models: the most likely
    /// one, or the one drawn when the selection samples ([`EmbeddingSelection`]).
    pub likely_task: Option<usize>,
    /// Mean squared normalised prediction error on the window before adaptation.
    pub loss_before: Option<f32>,
    /// The same after adaptation.
    pub loss_after: Option<f32>,
    /// The members' own contexts, for an [`Ensemble`] (member `k` predicts with `members[k]`);
    /// empty for a single model.
    pub members: Vec<Context>,
}

/// How planners roll candidates out through a model's members separately (PETS's TS∞), from
/// [`DynamicsModel::member_rollouts`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemberRollouts {
    /// Number of members: each candidate is rolled out once per member, the member fixed over
    /// the horizon.
    pub members: usize,
    /// Pessimism κ of the score `mean − κ·std` over the members' returns.
    pub kappa: f32,
}

/// A learned or known model of `s' = f(s, a)` that predicts whole populations at once.
///
/// # Contract
/// - `predict` is a pure function of the context and each row: a row's prediction does not
///   depend on the other rows, their number, their order or the thread count, bit for bit
///   (planners split populations freely), and repeated calls give the same bits.
/// - Buffers of the wrong size are [`ModelError::Shape`] (see [`check_batch`]), never a panic.
/// - `adapt` is deterministic given the window (and the model's own seed); the context it
///   returns is the one `predict` is called with until the next `adapt`.
pub trait DynamicsModel: Send + Sync {
    /// State length.
    fn state_dim(&self) -> usize;
    /// Action length.
    fn action_dim(&self) -> usize;
    /// Predicts next states for `n` rows: `states` is `n × state_dim`, `actions` `n × action_dim`,
    /// `out` `n × state_dim`, all row-major.
    fn predict(
        &self,
        ctx: &Context,
        states: &[f32],
        actions: &[f32],
        out: &mut [f32],
    ) -> Result<(), ModelError>;
    /// Adapts to the recent transitions in `window`, returning the context to plan with.
    fn adapt(&self, window: &Window) -> Result<Context, ModelError>;
    /// How many recent transitions `adapt` wants: what [`crate::agent::Agent::new`] keeps.
    /// [`NeuralModel`] answers its `adapt.window`; the default is [`AdaptConfig`]'s.
    fn adapt_window(&self) -> usize {
        AdaptConfig::default().window
    }
    /// Whether planners should roll each candidate out once per member ([`Ensemble`] under
    /// [`Propagation::TsInf`]); `None`, the default, rolls every candidate out once through
    /// `predict`.
    fn member_rollouts(&self) -> Option<MemberRollouts> {
        None
    }
    /// Member `member`'s own prediction, for the rollouts [`DynamicsModel::member_rollouts`]
    /// asks for; the same contract as `predict`. The default, for a single model, is `predict`
    /// for member 0 and [`ModelError::Context`] for any other.
    fn predict_member(
        &self,
        ctx: &Context,
        member: usize,
        states: &[f32],
        actions: &[f32],
        out: &mut [f32],
    ) -> Result<(), ModelError> {
        if member == 0 {
            self.predict(ctx, states, actions, out)
        } else {
            Err(ModelError::Context(format!(
                "member {member} of a model that has one"
            )))
        }
    }
}

/// Checks the buffer sizes of a batched prediction; returns the row count.
pub fn check_batch(
    state_dim: usize,
    action_dim: usize,
    states: &[f32],
    actions: &[f32],
    out: &[f32],
) -> Result<usize, ModelError> {
    let n = states.len() / state_dim.max(1);
    let checks = [
        ("states", n * state_dim, states.len()),
        ("actions", n * action_dim, actions.len()),
        ("out", n * state_dim, out.len()),
    ];
    for (what, expected, got) in checks {
        if expected != got {
            return Err(ModelError::Shape {
                what,
                expected,
                got,
            });
        }
    }
    Ok(n)
}

//! Environments with Gymnasium step semantics, and [`ControlEnv`], which joins a
//! [`Physics`](crate::physics::Physics) with a [`Task`](crate::task::Task).
//!
//! `reset(seed)` seeds the environment's generator (a `None` seed continues the current stream);
//! `step` returns `terminated` when the task ends the episode and `truncated` when the time limit
//! is reached. Wrong-length or non-finite actions and non-finite states are errors, not panics.

mod control;

pub use control::ControlEnv;

use crate::physics::PhysicsError;

/// Errors of an environment step or reset.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The action has the wrong number of components.
    #[error("action has length {got}, the environment expects {expected}")]
    ActionLength {
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A policy or model reads observations of another length than the environment gives.
    #[error("the policy reads {got} observations, the environment gives {expected}")]
    ObservationLength {
        /// The environment's observation length.
        expected: usize,
        /// The policy's.
        got: usize,
    },
    /// The action contains NaN or an infinity.
    #[error("action component {index} is not finite ({value})")]
    NonFiniteAction {
        /// Offending index.
        index: usize,
        /// Offending value.
        value: f64,
    },
    /// The simulated state became non-finite.
    #[error("observation component {index} is not finite after the step")]
    NonFiniteState {
        /// Offending observation index.
        index: usize,
    },
    /// `step` was called before `reset`, or after the episode ended.
    #[error("step called {0}; call reset first")]
    NeedsReset(&'static str),
    /// The task's control period is not a whole multiple of the physics step.
    #[error("control dt {control_dt} s is not a multiple of the physics step {timestep} s")]
    Timestep {
        /// Task control period.
        control_dt: f64,
        /// Physics step.
        timestep: f64,
    },
    /// The task and the physics disagree on sizes.
    #[error("task {task} expects {expected} actuators but the physics has {got}")]
    Mismatch {
        /// Task name.
        task: String,
        /// Task's action dimension.
        expected: usize,
        /// Physics actuator count.
        got: usize,
    },
    /// The physics backend failed.
    #[error(transparent)]
    Physics(#[from] PhysicsError),
}

/// Result of one environment step.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Observation after the step.
    pub obs: Vec<f64>,
    /// Reward of the transition.
    pub reward: f64,
    /// The task ended the episode (fall, goal…): the value of `obs` is terminal.
    pub terminated: bool,
    /// The time limit ended the episode: `obs` is not terminal.
    pub truncated: bool,
}

impl Step {
    /// Whether the episode is over for either reason.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// A box-shaped action space.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxSpace {
    /// Lower bounds.
    pub low: Vec<f64>,
    /// Upper bounds.
    pub high: Vec<f64>,
}

impl BoxSpace {
    /// Number of components.
    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// Clamps `x` into the box in place.
    pub fn clamp(&self, x: &mut [f64]) {
        for ((v, lo), hi) in x.iter_mut().zip(&self.low).zip(&self.high) {
            *v = v.clamp(*lo, *hi);
        }
    }
}

/// A reinforcement-learning environment with Gymnasium semantics.
///
/// # Contract
/// [`crate::testing::check_environment`] checks these rules:
/// - `reset(Some(seed))` followed by the same actions gives the same trajectory, on this
///   instance and on a fresh one; `reset(None)` continues the generator's stream.
/// - `step` before the first `reset`, or after a step that ended the episode, is
///   [`EnvError::NeedsReset`].
/// - A wrong-length or non-finite action is refused ([`EnvError::ActionLength`],
///   [`EnvError::NonFiniteAction`]) without changing the state or consuming randomness;
///   actions outside the space are clamped into it, not refused.
/// - Observations have `observation_dim` finite components (a non-finite one is
///   [`EnvError::NonFiniteState`]), rewards are finite.
/// - `terminated` and `truncated` are never both set: `terminated` when the task ends the
///   episode, `truncated` when its time limit is reached first.
pub trait Environment {
    /// A short name for messages (a [`ControlEnv`] says `"<backend> <task>"`).
    fn name(&self) -> String {
        "environment".to_string()
    }
    /// Observation length.
    fn observation_dim(&self) -> usize;
    /// The action space.
    fn action_space(&self) -> &BoxSpace;
    /// Action length.
    fn action_dim(&self) -> usize {
        self.action_space().dim()
    }
    /// Control period in seconds.
    fn control_dt(&self) -> f64;
    /// Starts an episode. `Some(seed)` reseeds the environment's generator, so the same seed gives
    /// the same initial state and, with the same actions, the same trajectory.
    fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f64>, EnvError>;
    /// Applies `action` for one control period.
    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError>;
}

/// Checks an action's length and finiteness against an environment's space.
pub fn check_action(space: &BoxSpace, action: &[f64]) -> Result<(), EnvError> {
    if action.len() != space.dim() {
        return Err(EnvError::ActionLength {
            expected: space.dim(),
            got: action.len(),
        });
    }
    if let Some((index, &value)) = action.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(EnvError::NonFiniteAction { index, value });
    }
    Ok(())
}

//! Tasks: what the robot should do, written once against [`Physics`] so every backend runs them.
//!
//! A [`Task`] turns physics state into observations, scores transitions and decides termination.
//! Its reward and termination are functions of observations only, so planners can score
//! imagined rollouts with [`Task::reward_batch`] without touching the engine. A [`TaskFamily`]
//! bundles a task with the perturbations ([`TaskParams`]) that define its meta-training,
//! meta-test and reference tasks.

pub mod ant;
pub mod cheetah;
pub mod generic;
pub mod paper;

use rand::RngCore;
use serde::{Deserialize, Serialize};

use crate::physics::{Physics, PhysicsResult, TaskParams};

/// A control problem on a physics model: observation, reward, termination, initial state.
///
/// # Contract
/// - `observe` is a function of the physics state alone (no state in the task), so that the
///   same physics state gives the same observation on every call and every backend.
/// - `reward` and `terminated` are functions of observations and the (clamped) action only:
///   planners score imagined rollouts with them, without an engine.
/// - `reward_batch` equals `reward` row by row up to f32 rounding of its inputs and output,
///   and `terminated_batch` equals `terminated` ([`crate::testing::check_reward_batch`]).
/// - `initialize` is called right after the physics' reset and draws every random number
///   from `rng`, so a seeded reset repeats.
/// - `control_dt` is a whole multiple of the physics step; `control` maps an action within
///   `action_bounds` to a control vector of the physics' actuator count (the physics then
///   clamps to the actuators' own ranges and applies the gains, see [`Physics`]).
pub trait Task: Send + Sync {
    /// Short name ("half_cheetah", "ant", "toy_point").
    fn name(&self) -> &str;
    /// Observation length.
    fn observation_dim(&self) -> usize;
    /// Action length (equals the physics' actuator count for the tasks shipped here).
    fn action_dim(&self) -> usize;
    /// Lower and upper bound of every action component. Default `[-1, 1]`.
    fn action_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-1.0; self.action_dim()], vec![1.0; self.action_dim()])
    }
    /// Control period in seconds (one environment step). Must be a multiple of the physics step.
    fn control_dt(&self) -> f64;
    /// Episode length after which `truncated` is set; `None` for no limit.
    fn max_episode_steps(&self) -> Option<usize> {
        None
    }
    /// Puts the physics in a (randomised) initial state. Physics has already been reset.
    fn initialize(&self, physics: &mut dyn Physics, rng: &mut dyn RngCore) -> PhysicsResult<()>;
    /// The observation of the current physics state.
    fn observe(&self, physics: &dyn Physics) -> PhysicsResult<Vec<f64>>;
    /// Maps an action to the physics control vector. Default: identity.
    fn control(&self, action: &[f64]) -> Vec<f64> {
        action.to_vec()
    }
    /// Reward of the transition `obs --action--> next_obs`.
    fn reward(&self, obs: &[f64], action: &[f64], next_obs: &[f64]) -> f64;
    /// Whether `next_obs` ends the episode (the robot fell, left the valid region…).
    fn terminated(&self, _next_obs: &[f64]) -> bool {
        false
    }
    /// Rewards of `n` imagined transitions stored row-major (`n × observation_dim` states,
    /// `n × action_dim` actions). The default evaluates [`Task::reward`] per row in f64, so it
    /// agrees with the environment's reward on real transitions.
    fn reward_batch(&self, states: &[f32], actions: &[f32], next_states: &[f32], out: &mut [f32]) {
        let (sd, ad) = (self.observation_dim(), self.action_dim());
        let mut s = vec![0.0; sd];
        let mut a = vec![0.0; ad];
        let mut s2 = vec![0.0; sd];
        for (i, r) in out.iter_mut().enumerate() {
            widen(&states[i * sd..(i + 1) * sd], &mut s);
            widen(&actions[i * ad..(i + 1) * ad], &mut a);
            widen(&next_states[i * sd..(i + 1) * sd], &mut s2);
            *r = self.reward(&s, &a, &s2) as f32;
        }
    }
    /// Termination of `n` imagined next states (row-major), per row.
    fn terminated_batch(&self, next_states: &[f32], out: &mut [bool]) {
        let sd = self.observation_dim();
        let mut s2 = vec![0.0; sd];
        for (i, t) in out.iter_mut().enumerate() {
            widen(&next_states[i * sd..(i + 1) * sd], &mut s2);
            *t = self.terminated(&s2);
        }
    }
}

/// Batched reward of a locomotion task whose reward is a function of the forward coordinate
/// before and after (component 0 of the state) and of the squared action norm: the shared body
/// of the HalfCheetah and Ant `reward_batch` (f64 arithmetic, so it agrees with `reward`).
pub(crate) fn forward_reward_batch(
    (sd, ad): (usize, usize),
    states: &[f32],
    actions: &[f32],
    next_states: &[f32],
    out: &mut [f32],
    reward_of: impl Fn(f64, f64, f64) -> f64,
) {
    for (i, r) in out.iter_mut().enumerate() {
        let sq: f64 = actions[i * ad..(i + 1) * ad]
            .iter()
            .map(|&a| f64::from(a) * f64::from(a))
            .sum();
        *r = reward_of(
            f64::from(states[i * sd]),
            f64::from(next_states[i * sd]),
            sq,
        ) as f32;
    }
}

fn widen(src: &[f32], dst: &mut [f64]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = f64::from(*s);
    }
}

/// One meta-task: a named perturbation of the nominal model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetaTask {
    /// Human-readable name ("joint 4 blocked", "g = -3").
    pub name: String,
    /// Perturbations that define it.
    pub params: TaskParams,
}

impl MetaTask {
    /// A named meta-task.
    pub fn new(name: impl Into<String>, params: TaskParams) -> Self {
        Self {
            name: name.into(),
            params,
        }
    }
}

/// A family of meta-tasks over one [`Task`]: the train/test split and the reference task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskFamily {
    /// Family name ("half_cheetah_disabled").
    pub name: String,
    /// Meta-training tasks (one learned embedding each).
    pub train: Vec<MetaTask>,
    /// Meta-test tasks (held out).
    pub test: Vec<MetaTask>,
    /// The reference task whose behaviour MAC transfers; usually `train[0]`, the nominal robot.
    pub reference: MetaTask,
}

impl TaskFamily {
    /// Index of the reference task among the training tasks, if it is one of them.
    pub fn reference_index(&self) -> Option<usize> {
        self.train
            .iter()
            .position(|t| t.params == self.reference.params)
    }
}

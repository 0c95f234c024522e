//! Test support: a physics-free toy robot and the conformance suite every backend runs.
//!
//! - [`ToyPhysics`]: a planar point mass with two force actuators, per-axis drag and an optional
//!   constant acceleration. Meta-tasks change actuator gains (including sign flips), drag
//!   (`JointDamping` on joints `"x"` and `"y"`) and "gravity" (its x and y components act in the
//!   plane). It steps in nanoseconds, so learning tests finish in seconds.
//! - [`ToyTask`]: a builder for the small tasks tests and benchmarks write against it, of which
//!   [`ToyRun`] (run in +x, observe velocity) and [`ToyReach`] (reach a goal) are two; the
//!   meta-task family [`toy_family`].
//! - `models`: the exact batched dynamics [`ToyModel`], [`Switch`] and [`FnModel`] for planner
//!   tests; `learning`: the small ENN and REPTILE settings and toy datasets the learning tests share.
//! - `conformance`: the suite [`check_physics`], [`check_arbitrary_perturbations`] and
//!   [`check_environment`] (what Gymnasium's env checker does for Python envs) and
//!   [`check_reward_batch`]. A backend's `tests/` calls them on
//!   its own engine; they panic with a message naming the backend and the broken rule.
//!
//! This file holds what the benchmark's toy backend runs (the physics, tasks and family), so
//! that its data stage's code fingerprint (`bench/src/source_hash.rs`) covers it.

mod conformance;
mod learning;
mod models;

use std::sync::Arc;

use rand::{Rng, RngCore};

use crate::env::{ControlEnv, EnvError};
use crate::physics::{
    Perturbation, Physics, PhysicsError, PhysicsResult, Snapshot, TaskParams, check_vector,
    unknown_actuator,
};
use crate::task::{MetaTask, Task, TaskFamily};

pub use conformance::{
    FreeFall, PerturbationCounts, PhysicsClaims, arbitrary_task_params,
    check_arbitrary_perturbations, check_environment, check_physics, check_physics_with,
    check_reward_batch, toy_claims,
};
pub use learning::{
    cosine, small_enn_config, small_reptile_config, toy_datasets, trained_small_enn,
};
pub use models::{FnModel, RowDynamics, Switch, ToyModel};

/// Force per unit control (N per unit mass).
pub const TOY_FORCE: f64 = 4.0;
/// Nominal drag coefficient per axis (1/s).
pub const TOY_DRAG: f64 = 1.0;

/// Parameters of the toy dynamics after a perturbation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToyParams {
    /// Per-axis actuator gain.
    pub gain: [f64; 2],
    /// Per-axis drag.
    pub drag: [f64; 2],
    /// Constant acceleration in the plane.
    pub accel: [f64; 2],
    /// Mass of the point (1 nominal): actuator and drag forces are divided by it.
    pub mass: f64,
}

impl Default for ToyParams {
    fn default() -> Self {
        Self {
            gain: [1.0; 2],
            drag: [TOY_DRAG; 2],
            accel: [0.0; 2],
            mass: 1.0,
        }
    }
}

impl ToyParams {
    /// The toy parameters a [`TaskParams`] describes.
    pub fn from_task(params: &TaskParams) -> PhysicsResult<Self> {
        let mut p = Self::default();
        for pert in &params.perturbations {
            match pert {
                Perturbation::Gravity { value } => p.accel = [value[0], value[1]],
                Perturbation::ActuatorGain { index, gain } => {
                    *p.gain
                        .get_mut(*index)
                        .ok_or_else(|| unknown_actuator(*index, 2))? = *gain;
                }
                Perturbation::JointDamping { joint, damping } => match joint.as_str() {
                    "x" => p.drag[0] = *damping,
                    "y" => p.drag[1] = *damping,
                    _ => {
                        return Err(PhysicsError::UnknownName {
                            kind: "joint",
                            name: joint.clone(),
                        });
                    }
                },
                Perturbation::BodyMass { body, scale } => {
                    if body != "mass" {
                        return Err(PhysicsError::UnknownName {
                            kind: "body",
                            name: body.clone(),
                        });
                    }
                    if !(scale.is_finite() && *scale > 0.0) {
                        return Err(PhysicsError::NonFinite {
                            what: "body mass scale (must be finite and positive)",
                            index: 0,
                        });
                    }
                    p.mass = *scale;
                }
                Perturbation::LimbScale { .. } => {
                    return Err(PhysicsError::Unsupported {
                        backend: "toy",
                        what: "limb scaling (a point mass has no limbs)".into(),
                    });
                }
                other => {
                    return Err(PhysicsError::Unsupported {
                        backend: "toy",
                        what: format!("{other:?}"),
                    });
                }
            }
        }
        Ok(p)
    }

    /// One semi-implicit Euler substep of `(pos, vel)` under control `u`.
    #[inline]
    pub fn substep(&self, pos: &mut [f64; 2], vel: &mut [f64; 2], u: &[f64; 2], dt: f64) {
        for i in 0..2 {
            // Dividing by the nominal mass 1.0 is exact: the nominal bits are those of before.
            let acc = (TOY_FORCE * self.gain[i] * u[i].clamp(-1.0, 1.0) - self.drag[i] * vel[i])
                / self.mass
                + self.accel[i];
            vel[i] += dt * acc;
            pos[i] += dt * vel[i];
        }
    }
}

/// A planar point mass: `qpos = [x, y]`, `qvel = [vx, vy]`, two actuators, one body `"mass"`.
///
/// It keeps the [`Physics`] contract (checked by [`toy_claims`] in its tests): controls are
/// clamped to `[-1, 1]` (its actuators' range) and then scaled by their gains; it moves in the
/// x-y plane, so it takes the x and y components of a gravity vector and ignores z; it reports
/// divergence when a state component leaves `±1e6`; it keeps no hidden state.
#[derive(Debug, Clone)]
pub struct ToyPhysics {
    timestep: f64,
    time: f64,
    pos: [f64; 2],
    vel: [f64; 2],
    ctrl: [f64; 2],
    params: ToyParams,
    applied: TaskParams,
}

#[derive(Debug, Clone, Copy)]
struct ToyState {
    /// The model the state was taken on ([`Physics::model_hash`]).
    model_hash: u64,
    time: f64,
    pos: [f64; 2],
    vel: [f64; 2],
    ctrl: [f64; 2],
}

impl Default for ToyPhysics {
    fn default() -> Self {
        Self::new(0.01)
    }
}

impl ToyPhysics {
    /// A point mass at rest at the origin with physics step `timestep`.
    pub fn new(timestep: f64) -> Self {
        Self {
            timestep,
            time: 0.0,
            pos: [0.0; 2],
            vel: [0.0; 2],
            ctrl: [0.0; 2],
            params: ToyParams::default(),
            applied: TaskParams::nominal(),
        }
    }

    /// The dynamics parameters in force.
    pub fn params(&self) -> ToyParams {
        self.params
    }
}

impl Physics for ToyPhysics {
    fn backend(&self) -> &'static str {
        "toy"
    }
    fn timestep(&self) -> f64 {
        self.timestep
    }
    fn time(&self) -> f64 {
        self.time
    }
    fn n_actuators(&self) -> usize {
        2
    }
    fn set_control(&mut self, ctrl: &[f64]) -> PhysicsResult<()> {
        check_vector("control", ctrl, 2)?;
        self.ctrl = [ctrl[0], ctrl[1]];
        Ok(())
    }
    fn step(&mut self, n_substeps: usize) -> PhysicsResult<()> {
        for _ in 0..n_substeps {
            self.params
                .substep(&mut self.pos, &mut self.vel, &self.ctrl, self.timestep);
            self.time += self.timestep;
        }
        let bad = self
            .pos
            .iter()
            .chain(&self.vel)
            .any(|v| !v.is_finite() || v.abs() > 1e6);
        if bad {
            return Err(PhysicsError::Diverged {
                time: self.time,
                reason: format!("state {:?} {:?}", self.pos, self.vel),
            });
        }
        Ok(())
    }
    fn qpos(&self) -> Vec<f64> {
        self.pos.to_vec()
    }
    fn qvel(&self) -> Vec<f64> {
        self.vel.to_vec()
    }
    fn qpos0(&self) -> Vec<f64> {
        vec![0.0; 2]
    }
    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> PhysicsResult<()> {
        check_vector("qpos", qpos, 2)?;
        check_vector("qvel", qvel, 2)?;
        self.pos = [qpos[0], qpos[1]];
        self.vel = [qvel[0], qvel[1]];
        self.ctrl = [0.0; 2];
        Ok(())
    }
    fn reset(&mut self) -> PhysicsResult<()> {
        self.time = 0.0;
        self.pos = [0.0; 2];
        self.vel = [0.0; 2];
        self.ctrl = [0.0; 2];
        Ok(())
    }
    fn body_position(&self, name: &str) -> PhysicsResult<[f64; 3]> {
        self.body(name)?;
        Ok([self.pos[0], self.pos[1], 0.0])
    }
    fn body_orientation(&self, name: &str) -> PhysicsResult<[f64; 4]> {
        self.body(name)?;
        Ok([1.0, 0.0, 0.0, 0.0])
    }
    fn body_linear_velocity(&self, name: &str) -> PhysicsResult<[f64; 3]> {
        self.body(name)?;
        Ok([self.vel[0], self.vel[1], 0.0])
    }
    fn snapshot(&self) -> Snapshot {
        Snapshot::new(ToyState {
            model_hash: self.model_hash(),
            time: self.time,
            pos: self.pos,
            vel: self.vel,
            ctrl: self.ctrl,
        })
    }
    fn restore(&mut self, snapshot: &Snapshot) -> PhysicsResult<()> {
        let s = snapshot
            .downcast_ref::<ToyState>()
            .filter(|s| s.model_hash == self.model_hash())
            .ok_or(PhysicsError::ForeignSnapshot)?;
        self.time = s.time;
        self.pos = s.pos;
        self.vel = s.vel;
        self.ctrl = s.ctrl;
        Ok(())
    }
    fn apply(&mut self, params: &TaskParams) -> PhysicsResult<()> {
        self.params = ToyParams::from_task(params)?;
        self.applied = params.clone();
        self.reset()
    }
    fn model_hash(&self) -> u64 {
        let p = self.params;
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mass = [p.mass];
        for v in p.gain.iter().chain(&p.drag).chain(&p.accel).chain(&mass) {
            h = (h ^ v.to_bits()).wrapping_mul(0x0100_0000_01b3);
        }
        h
    }
}

impl ToyPhysics {
    fn body(&self, name: &str) -> PhysicsResult<()> {
        if name == "mass" {
            Ok(())
        } else {
            Err(PhysicsError::UnknownName {
                kind: "body",
                name: name.to_string(),
            })
        }
    }
}

/// The control period of every [`ToyTask`]: five [`ToyPhysics`] steps of 0.01 s.
pub const TOY_CONTROL_DT: f64 = 0.05;

/// What a [`ToyTask`] observes of the physics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ToyObservation {
    /// `qpos`.
    Position,
    /// `qvel`.
    Velocity,
    /// `qpos` then `qvel`.
    PositionVelocity,
}

/// How a [`ToyTask`] starts an episode, after the physics' reset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ToyStart {
    /// Where the reset left the physics.
    AsReset,
    /// At the origin, each velocity component uniform in `(-v, v)`.
    RandomVelocity(f64),
    /// At rest, each position component uniform in `(-r, r)`.
    RandomPosition(f64),
}

/// A small task from its parts, for tests and benchmarks: a name, dimensions, what it observes,
/// how it starts, its reward and termination (functions of observations), and an optional
/// episode limit; the control period is [`TOY_CONTROL_DT`] and actions lie in `[-1, 1]`.
///
/// ```
/// use mac_rl::testing::ToyTask;
/// use mac_rl::task::Task;
/// // One coordinate; every step costs 20; the robot falls beyond 1.
/// let ledge = ToyTask::new("ledge", 1, 1)
///     .rewarding(|_, _, _| -20.0)
///     .ending_when(|next| next[0] > 1.0);
/// assert!(ledge.terminated(&[1.5]));
/// ```
#[derive(Clone)]
pub struct ToyTask<R = fn(&[f64], &[f64], &[f64]) -> f64, T = fn(&[f64]) -> bool> {
    parts: ToyParts,
    reward: R,
    terminated: T,
}

/// The plain-value parts of a [`ToyTask`] (all but its functions).
#[derive(Debug, Clone, Copy)]
struct ToyParts {
    name: &'static str,
    dims: (usize, usize),
    max_episode_steps: Option<usize>,
    observation: ToyObservation,
    start: ToyStart,
}

impl ToyTask {
    /// A task named `name` with these dimensions that observes `qpos`, starts where the reset
    /// left the physics, scores 0 and never ends.
    pub fn new(name: &'static str, observation_dim: usize, action_dim: usize) -> Self {
        Self {
            parts: ToyParts {
                name,
                dims: (observation_dim, action_dim),
                max_episode_steps: None,
                observation: ToyObservation::Position,
                start: ToyStart::AsReset,
            },
            reward: |_, _, _| 0.0,
            terminated: |_| false,
        }
    }
}

impl<R, T> ToyTask<R, T> {
    /// Observes `observation` instead.
    pub fn observing(mut self, observation: ToyObservation) -> Self {
        self.parts.observation = observation;
        self
    }

    /// Starts episodes by `start` instead.
    pub fn starting(mut self, start: ToyStart) -> Self {
        self.parts.start = start;
        self
    }

    /// Truncates episodes after `steps` steps.
    pub fn with_max_episode_steps(mut self, steps: usize) -> Self {
        self.parts.max_episode_steps = Some(steps);
        self
    }

    /// Scores the transition `obs --action--> next_obs` by `reward(obs, action, next_obs)`.
    pub fn rewarding<R2>(self, reward: R2) -> ToyTask<R2, T>
    where
        R2: Fn(&[f64], &[f64], &[f64]) -> f64,
    {
        ToyTask {
            parts: self.parts,
            reward,
            terminated: self.terminated,
        }
    }

    /// Ends the episode when `terminated(next_obs)`.
    pub fn ending_when<T2>(self, terminated: T2) -> ToyTask<R, T2>
    where
        T2: Fn(&[f64]) -> bool,
    {
        ToyTask {
            parts: self.parts,
            reward: self.reward,
            terminated,
        }
    }
}

/// The reward of a [`ToyTask`]: `reward(obs, action, next_obs)`.
pub trait ToyReward: Fn(&[f64], &[f64], &[f64]) -> f64 + Send + Sync {}

impl<F: Fn(&[f64], &[f64], &[f64]) -> f64 + Send + Sync> ToyReward for F {}

/// The termination of a [`ToyTask`]: `terminated(next_obs)`.
pub trait ToyEnd: Fn(&[f64]) -> bool + Send + Sync {}

impl<F: Fn(&[f64]) -> bool + Send + Sync> ToyEnd for F {}

impl<R: ToyReward, T: ToyEnd> Task for ToyTask<R, T> {
    fn name(&self) -> &str {
        self.parts.name
    }
    fn observation_dim(&self) -> usize {
        self.parts.dims.0
    }
    fn action_dim(&self) -> usize {
        self.parts.dims.1
    }
    fn control_dt(&self) -> f64 {
        TOY_CONTROL_DT
    }
    fn max_episode_steps(&self) -> Option<usize> {
        self.parts.max_episode_steps
    }
    fn initialize(&self, physics: &mut dyn Physics, rng: &mut dyn RngCore) -> PhysicsResult<()> {
        let (nq, nv) = (physics.qpos().len(), physics.qvel().len());
        match self.parts.start {
            ToyStart::AsReset => Ok(()),
            ToyStart::RandomVelocity(v) => {
                let qvel: Vec<f64> = (0..nv).map(|_| rng.random_range(-v..v)).collect();
                physics.set_state(&vec![0.0; nq], &qvel)
            }
            ToyStart::RandomPosition(r) => {
                let qpos: Vec<f64> = (0..nq).map(|_| rng.random_range(-r..r)).collect();
                physics.set_state(&qpos, &vec![0.0; nv])
            }
        }
    }
    fn observe(&self, physics: &dyn Physics) -> PhysicsResult<Vec<f64>> {
        Ok(match self.parts.observation {
            ToyObservation::Position => physics.qpos(),
            ToyObservation::Velocity => physics.qvel(),
            ToyObservation::PositionVelocity => {
                let mut o = physics.qpos();
                o.extend(physics.qvel());
                o
            }
        })
    }
    fn reward(&self, obs: &[f64], action: &[f64], next_obs: &[f64]) -> f64 {
        (self.reward)(obs, action, next_obs)
    }
    fn terminated(&self, next_obs: &[f64]) -> bool {
        (self.terminated)(next_obs)
    }
}

/// `Σ aᵢ²`, the control cost of the toy tasks before its weight.
fn squared_norm(action: &[f64]) -> f64 {
    action.iter().map(|a| a * a).sum::<f64>()
}

/// Implements [`Task`] for a named toy task by the [`ToyTask`] its `spec()` builds (cheap: no
/// allocation, and the closures inline).
macro_rules! task_by_spec {
    ($ty:ty) => {
        impl Task for $ty {
            fn name(&self) -> &str {
                self.spec().parts.name
            }
            fn observation_dim(&self) -> usize {
                self.spec().parts.dims.0
            }
            fn action_dim(&self) -> usize {
                self.spec().parts.dims.1
            }
            fn control_dt(&self) -> f64 {
                TOY_CONTROL_DT
            }
            fn max_episode_steps(&self) -> Option<usize> {
                self.spec().parts.max_episode_steps
            }
            fn initialize(
                &self,
                physics: &mut dyn Physics,
                rng: &mut dyn RngCore,
            ) -> PhysicsResult<()> {
                Task::initialize(&self.spec(), physics, rng)
            }
            fn observe(&self, physics: &dyn Physics) -> PhysicsResult<Vec<f64>> {
                Task::observe(&self.spec(), physics)
            }
            fn reward(&self, obs: &[f64], action: &[f64], next_obs: &[f64]) -> f64 {
                Task::reward(&self.spec(), obs, action, next_obs)
            }
            fn terminated(&self, next_obs: &[f64]) -> bool {
                Task::terminated(&self.spec(), next_obs)
            }
        }
    };
}

/// Run in +x: observation `[vx, vy]`, reward `vx − 0.05‖a‖²`, 200-step episodes, starting at
/// the origin with a random velocity below 0.1 per axis.
///
/// The reward does not care about `vy`, so a reward-greedy planner runs straight along x while a
/// reference controller may prefer another gait (for example a diagonal run): the situation MAC is
/// made for.
#[derive(Debug, Clone, Default)]
pub struct ToyRun;

impl ToyRun {
    /// This task as a [`ToyTask`].
    pub fn spec(&self) -> ToyTask<impl ToyReward + use<>> {
        ToyTask::new("toy_run", 2, 2)
            .observing(ToyObservation::Velocity)
            .starting(ToyStart::RandomVelocity(0.1))
            .with_max_episode_steps(200)
            .rewarding(|_obs: &[f64], action: &[f64], next_obs: &[f64]| {
                next_obs[0] - 0.05 * squared_norm(action)
            })
    }
}

task_by_spec!(ToyRun);

/// Reach a goal: observation `[x, y, vx, vy]`, reward `−‖p − goal‖ − 0.01‖a‖²`, starting at
/// rest within 0.2 of the origin per axis; it terminates when the mass leaves the square
/// `|x|, |y| ≤ 5`, and truncates after 100 steps.
#[derive(Debug, Clone)]
pub struct ToyReach {
    /// Goal position.
    pub goal: [f64; 2],
}

impl Default for ToyReach {
    fn default() -> Self {
        Self { goal: [1.0, 0.5] }
    }
}

impl ToyReach {
    /// This task as a [`ToyTask`].
    pub fn spec(&self) -> ToyTask<impl ToyReward + use<>, impl ToyEnd + use<>> {
        let goal = self.goal;
        ToyTask::new("toy_reach", 4, 2)
            .observing(ToyObservation::PositionVelocity)
            .starting(ToyStart::RandomPosition(0.2))
            .with_max_episode_steps(100)
            .rewarding(move |_obs: &[f64], action: &[f64], next_obs: &[f64]| {
                let d = ((next_obs[0] - goal[0]).powi(2) + (next_obs[1] - goal[1]).powi(2)).sqrt();
                -d - 0.01 * squared_norm(action)
            })
            .ending_when(|next_obs: &[f64]| next_obs[0].abs() > 5.0 || next_obs[1].abs() > 5.0)
    }
}

task_by_spec!(ToyReach);

fn gain(index: usize, gain: f64) -> Perturbation {
    Perturbation::ActuatorGain { index, gain }
}

fn drag(joint: &str, damping: f64) -> Perturbation {
    Perturbation::JointDamping {
        joint: joint.into(),
        damping,
    }
}

/// The toy meta-task family: six training tasks (nominal, weak x, reversed y, 4× x drag,
/// reversed x, weak y), two unseen test tasks, and the nominal robot as reference.
pub fn toy_family() -> TaskFamily {
    let n = TaskParams::nominal;
    let train = vec![
        MetaTask::new("nominal", n()),
        MetaTask::new("x gain 0.5", n().with(gain(0, 0.5))),
        MetaTask::new("y reversed", n().with(gain(1, -1.0))),
        MetaTask::new("x drag 4", n().with(drag("x", 4.0))),
        MetaTask::new("x reversed", n().with(gain(0, -1.0))),
        MetaTask::new("y gain 0.5", n().with(gain(1, 0.5))),
    ];
    let test = vec![
        MetaTask::new(
            "x gain 1.5, y reversed 0.7",
            n().with(gain(0, 1.5)).with(gain(1, -0.7)),
        ),
        MetaTask::new("drag 2", n().with(drag("x", 2.0)).with(drag("y", 2.0))),
    ];
    TaskFamily {
        name: "toy".into(),
        reference: train[0].clone(),
        train,
        test,
    }
}

/// A toy environment for `task` with the given meta-task parameters.
pub fn toy_env(
    task: Arc<dyn Task>,
    params: &TaskParams,
) -> Result<ControlEnv<ToyPhysics>, EnvError> {
    ControlEnv::with_params(ToyPhysics::default(), task, params.clone())
}

/// The reference behaviour of the toy family for [`ToyRun`]: a proportional controller that runs
/// diagonally, towards velocity `(1.5, 1.5)` — a "gait" the reward (which only pays for `vx`)
/// does not ask for.
pub fn toy_reference_policy() -> crate::policy::FnPolicy<impl Fn(&[f64]) -> Vec<f64> + Send + Sync>
{
    crate::policy::FnPolicy::new(2, 2, |o: &[f64]| {
        vec![
            (1.5 * (1.5 - o[0])).clamp(-1.0, 1.0),
            (1.5 * (1.5 - o[1])).clamp(-1.0, 1.0),
        ]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toy_rejects_limb_scaling_and_unknown_joints() {
        let mut p = ToyPhysics::default();
        let scale = TaskParams::nominal().with(Perturbation::LimbScale {
            body: "mass".into(),
            size: 0.5,
            length: 1.0,
        });
        assert!(matches!(
            p.apply(&scale),
            Err(PhysicsError::Unsupported { .. })
        ));
        let bad = TaskParams::nominal().with(drag("z", 1.0));
        assert!(matches!(
            p.apply(&bad),
            Err(PhysicsError::UnknownName { .. })
        ));
    }
}

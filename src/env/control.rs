//! [`ControlEnv`]: a [`Physics`] driven by a [`Task`] at the task's control period.

use std::sync::Arc;

use rand::SeedableRng;
use rand::rngs::StdRng;

use super::{BoxSpace, EnvError, Environment, Step, check_action};
use crate::physics::{Physics, TaskParams};
use crate::task::Task;

/// An environment made of a physics instance and a task (dm_control's `control.Environment`).
///
/// The number of physics substeps per control step is derived from the task's control period and
/// the physics step, and must be a whole number. Actions are clamped to the task's bounds before
/// they reach the physics, and the reward is computed on the clamped action.
pub struct ControlEnv<P: Physics> {
    physics: P,
    task: Arc<dyn Task>,
    space: BoxSpace,
    n_substeps: usize,
    rng: StdRng,
    obs: Option<Vec<f64>>,
    steps: usize,
    params: TaskParams,
}

impl<P: Physics> ControlEnv<P> {
    /// Builds the environment and applies the nominal task parameters.
    pub fn new(physics: P, task: Arc<dyn Task>) -> Result<Self, EnvError> {
        Self::with_params(physics, task, TaskParams::nominal())
    }

    /// Builds the environment with a meta-task's perturbations applied.
    pub fn with_params(
        mut physics: P,
        task: Arc<dyn Task>,
        params: TaskParams,
    ) -> Result<Self, EnvError> {
        let timestep = physics.timestep();
        let ratio = task.control_dt() / timestep;
        let n_substeps = ratio.round();
        if !(n_substeps >= 1.0 && (ratio - n_substeps).abs() < 1e-6) {
            return Err(EnvError::Timestep {
                control_dt: task.control_dt(),
                timestep,
            });
        }
        if task.action_dim() != physics.n_actuators() {
            return Err(EnvError::Mismatch {
                task: task.name().to_string(),
                expected: task.action_dim(),
                got: physics.n_actuators(),
            });
        }
        physics.apply(&params)?;
        let (low, high) = task.action_bounds();
        Ok(Self {
            physics,
            task,
            space: BoxSpace { low, high },
            n_substeps: n_substeps as usize,
            rng: StdRng::seed_from_u64(0),
            obs: None,
            steps: 0,
            params,
        })
    }

    /// Switches to another meta-task (the next `reset` starts in it).
    pub fn set_params(&mut self, params: TaskParams) -> Result<(), EnvError> {
        self.physics.apply(&params)?;
        self.params = params;
        self.obs = None;
        Ok(())
    }

    /// The current meta-task's parameters.
    pub fn params(&self) -> &TaskParams {
        &self.params
    }

    /// The task.
    pub fn task(&self) -> &Arc<dyn Task> {
        &self.task
    }

    /// The physics (for queries such as body orientation).
    pub fn physics(&self) -> &P {
        &self.physics
    }

    /// Mutable physics access. Changing the state invalidates the cached observation only
    /// through [`ControlEnv::reset`]; use with care.
    pub fn physics_mut(&mut self) -> &mut P {
        &mut self.physics
    }

    /// Physics substeps per control step.
    pub fn n_substeps(&self) -> usize {
        self.n_substeps
    }

    /// Control steps taken in this episode.
    pub fn elapsed_steps(&self) -> usize {
        self.steps
    }

    fn checked_obs(&self) -> Result<Vec<f64>, EnvError> {
        let obs = self.task.observe(&self.physics)?;
        if let Some(index) = obs.iter().position(|v| !v.is_finite()) {
            return Err(EnvError::NonFiniteState { index });
        }
        Ok(obs)
    }
}

impl<P: Physics> Environment for ControlEnv<P> {
    fn name(&self) -> String {
        format!("{} {}", self.physics.backend(), self.task.name())
    }

    fn observation_dim(&self) -> usize {
        self.task.observation_dim()
    }

    fn action_space(&self) -> &BoxSpace {
        &self.space
    }

    fn control_dt(&self) -> f64 {
        self.task.control_dt()
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<Vec<f64>, EnvError> {
        if let Some(seed) = seed {
            self.rng = StdRng::seed_from_u64(seed);
        }
        self.physics.reset()?;
        self.task.initialize(&mut self.physics, &mut self.rng)?;
        let obs = self.checked_obs()?;
        self.obs = Some(obs.clone());
        self.steps = 0;
        Ok(obs)
    }

    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        check_action(&self.space, action)?;
        let Some(prev) = self.obs.take() else {
            return Err(EnvError::NeedsReset(
                "before reset or after the episode ended",
            ));
        };
        let mut a = action.to_vec();
        self.space.clamp(&mut a);
        self.physics.set_control(&self.task.control(&a))?;
        self.physics.step(self.n_substeps)?;
        let obs = self.checked_obs()?;
        self.steps += 1;
        let reward = self.task.reward(&prev, &a, &obs);
        let terminated = self.task.terminated(&obs);
        let truncated = !terminated
            && self
                .task
                .max_episode_steps()
                .is_some_and(|limit| self.steps >= limit);
        if !(terminated || truncated) {
            self.obs = Some(obs.clone());
        }
        Ok(Step {
            obs,
            reward,
            terminated,
            truncated,
        })
    }
}

//! The meta-testing loop (paper Alg. 2): adapt the model on the recent window every control
//! step, plan with the adapted context, act, remember the transition.

use crate::env::{EnvError, Environment};
use crate::model::{Context, DynamicsModel, ModelError, Window};
use crate::planner::{PlanError, Planner};

/// Errors of the meta-testing loop.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// Adaptation failed.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Planning failed.
    #[error(transparent)]
    Plan(#[from] PlanError),
}

/// A model-based agent: a dynamics model, a planner and the window of recent transitions.
pub struct Agent<'a> {
    model: &'a dyn DynamicsModel,
    planner: &'a mut dyn Planner,
    window: Window,
    adapt: bool,
}

/// What happened in one control step.
#[derive(Debug, Clone)]
pub struct StepRecord {
    /// Observation before the action.
    pub obs: Vec<f64>,
    /// Action executed.
    pub action: Vec<f64>,
    /// Reward received.
    pub reward: f64,
    /// Whether the episode ended with this step.
    pub done: bool,
    /// Most likely training embedding chosen for this step (ENN models).
    pub likely_task: Option<usize>,
    /// Window loss before / after adaptation.
    pub window_loss: Option<(f32, f32)>,
}

impl<'a> Agent<'a> {
    /// An agent keeping the `window` most recent transitions.
    pub fn new(model: &'a dyn DynamicsModel, planner: &'a mut dyn Planner, window: usize) -> Self {
        Self {
            model,
            planner,
            window: Window::new(window),
            adapt: true,
        }
    }

    /// Disables adaptation (plan with the empty-window context every step).
    pub fn without_adaptation(mut self) -> Self {
        self.adapt = false;
        self
    }

    /// Forgets the window and the planner's warm start (a new task).
    pub fn reset(&mut self) {
        self.window.clear();
        self.planner.reset();
    }

    /// Adapts to the window and plans one action.
    pub fn act(&mut self, obs: &[f64]) -> Result<(Vec<f64>, Context), AgentError> {
        let ctx = if self.adapt {
            self.model.adapt(&self.window)?
        } else {
            self.model.adapt(&Window::new(1))?
        };
        let action = self.planner.plan(obs, self.model, &ctx)?;
        Ok((action, ctx))
    }

    /// The window of recent transitions the next [`Agent::act`] adapts to.
    pub fn window(&self) -> &Window {
        &self.window
    }

    /// Records a transition in the window.
    pub fn observe(&mut self, obs: &[f64], action: &[f64], next_obs: &[f64]) {
        self.window.push(obs, action, next_obs);
    }

    /// Runs up to `steps` control steps from `obs` (the result of a reset), stopping early when
    /// the episode ends. `on_step` sees every step (for progress bars and logs).
    pub fn run<E: Environment + ?Sized>(
        &mut self,
        env: &mut E,
        mut obs: Vec<f64>,
        steps: usize,
        mut on_step: impl FnMut(&StepRecord),
    ) -> Result<Vec<StepRecord>, AgentError> {
        let mut out = Vec::with_capacity(steps);
        for _ in 0..steps {
            let (action, ctx) = self.act(&obs)?;
            let step = env.step(&action)?;
            self.observe(&obs, &action, &step.obs);
            let rec = StepRecord {
                obs: std::mem::replace(&mut obs, step.obs.clone()),
                action,
                reward: step.reward,
                done: step.done(),
                likely_task: ctx.likely_task,
                window_loss: ctx.loss_before.zip(ctx.loss_after),
            };
            on_step(&rec);
            let done = rec.done;
            out.push(rec);
            if done {
                break;
            }
        }
        Ok(out)
    }
}

//! The meta-testing loop (paper Alg. 2): adapt the model on the recent window every control
//! step, plan with the adapted context, act, remember the transition.

use crate::data::{CollectConfig, Dataset};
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
    /// An agent keeping the model's [`DynamicsModel::adapt_window`] most recent transitions
    /// (a [`crate::model::NeuralModel`]'s `adapt.window`), so window and model cannot disagree.
    pub fn new(model: &'a dyn DynamicsModel, planner: &'a mut dyn Planner) -> Self {
        let window = model.adapt_window();
        Self::with_window(model, planner, window)
    }

    /// An agent keeping the `window` most recent transitions, whatever the model asks for.
    pub fn with_window(
        model: &'a dyn DynamicsModel,
        planner: &'a mut dyn Planner,
        window: usize,
    ) -> Self {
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

    /// Collects training data with this agent's own actions: `cfg.rollouts` episodes of at
    /// most `cfg.rollout_len` control steps, each from a seeded reset
    /// ([`CollectConfig::reset_seed`], as [`crate::data::collect_random`]) with a fresh window and planner warm start; the
    /// agent adapts online as in a meta-test. This is the paper's "roll-outs from f_θ": data
    /// in the states the planner reaches, which random actions may never visit. `cfg.hold` is
    /// ignored. `progress` is called after each rollout with `(done, total)`.
    pub fn collect<E: Environment + ?Sized>(
        &mut self,
        env: &mut E,
        cfg: &CollectConfig,
        mut progress: impl FnMut(usize, usize),
    ) -> Result<Dataset, AgentError> {
        let mut data = Dataset::new(env.observation_dim(), env.action_space().dim());
        for r in 0..cfg.rollouts {
            self.reset();
            let mut obs = env.reset(Some(cfg.reset_seed(r)))?;
            for _ in 0..cfg.rollout_len {
                let (action, _) = self.act(&obs)?;
                let step = env.step(&action)?;
                self.observe(&obs, &action, &step.obs);
                data.push(&obs, &action, &step.obs);
                if step.done() {
                    break;
                }
                obs = step.obs;
            }
            progress(r + 1, cfg.rollouts);
        }
        Ok(data)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // a failure should panic with its message

    use std::sync::Arc;

    use super::*;
    use crate::planner::{RandomShooting, ShootingConfig};
    use crate::testing::{ToyModel, ToyParams, ToyReach, toy_env, toy_family};

    fn planner_data(seed: u64) -> Dataset {
        let task = Arc::new(ToyReach::default());
        let mt = toy_family().train[0].clone();
        let model = ToyModel::new(ToyParams::from_task(&mt.params).unwrap(), 4);
        let cfg = ShootingConfig {
            population: 200,
            horizon: 8,
            seed: 5,
            ..ShootingConfig::default()
        };
        let mut planner = RandomShooting::new(cfg, task.clone()).unwrap();
        let mut env = toy_env(task, &mt.params).unwrap();
        let mut agent = Agent::with_window(&model, &mut planner, 4);
        let cfg = CollectConfig {
            rollouts: 3,
            rollout_len: 40,
            seed,
            hold: 1,
        };
        agent.collect(&mut env, &cfg, |_, _| {}).unwrap()
    }

    #[test]
    fn collected_rollouts_chain_and_head_for_the_goal() {
        let d = planner_data(2);
        assert_eq!(d.len(), 3 * 40);
        let dist = |s: &[f32]| ((s[0] - 1.0).powi(2) + (s[1] - 0.5).powi(2)).sqrt();
        for r in 0..3 {
            for k in r * 40..(r + 1) * 40 - 1 {
                assert_eq!(d.get(k).next_state, d.get(k + 1).state, "step {k} chains");
            }
            let (first, last) = (d.get(r * 40), d.get(r * 40 + 39));
            assert!(
                dist(&last.next_state) < 0.5 * dist(&first.state),
                "rollout {r}: {} -> {}",
                dist(&first.state),
                dist(&last.next_state)
            );
        }
        assert_eq!(d.states, planner_data(2).states, "seeded");
        assert_ne!(
            d.states,
            planner_data(3).states,
            "the seed picks the resets"
        );
    }
}

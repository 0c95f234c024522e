//! A policy as a planner: the reference alone, or any controller, behind the [`Planner`] trait,
//! so that an [`crate::agent::Agent`] runs it with the same loop as the model-based planners.

use std::sync::Arc;

use super::{PlanError, Planner, check_observation};
use crate::model::{Context, DynamicsModel};
use crate::policy::Policy;
use crate::task::Task;

/// Plays `policy`'s action for the observation, clamped to the task's action bounds; the model
/// and its context are not used. This is what the runner's "reference alone" method does: the
/// policy with no model and no planning, for comparing MAC with the controller it follows.
pub struct PolicyPlanner {
    policy: Arc<dyn Policy>,
    bounds: (Vec<f64>, Vec<f64>),
}

impl PolicyPlanner {
    /// The planner for `policy` on `task`; refuses a policy whose observation or action length
    /// differs from the task's.
    pub fn new(task: Arc<dyn Task>, policy: Arc<dyn Policy>) -> Result<Self, PlanError> {
        if policy.observation_dim() != task.observation_dim()
            || policy.action_dim() != task.action_dim()
        {
            return Err(PlanError::Config(format!(
                "the policy maps {} observations to {} actions, task `{}` has {} and {}",
                policy.observation_dim(),
                policy.action_dim(),
                task.name(),
                task.observation_dim(),
                task.action_dim()
            )));
        }
        Ok(Self {
            policy,
            bounds: task.action_bounds(),
        })
    }
}

impl Planner for PolicyPlanner {
    fn plan(
        &mut self,
        obs: &[f64],
        _model: &dyn DynamicsModel,
        _ctx: &Context,
    ) -> Result<Vec<f64>, PlanError> {
        check_observation(obs, self.policy.observation_dim())?;
        let mut action = self.policy.act(obs);
        if action.len() != self.bounds.0.len() {
            return Err(PlanError::Config(format!(
                "the policy returned {} actions, it declares {}",
                action.len(),
                self.bounds.0.len()
            )));
        }
        if let Some(i) = action.iter().position(|a| !a.is_finite()) {
            return Err(PlanError::Config(format!(
                "the policy returned a non-finite action component {i}"
            )));
        }
        for ((a, lo), hi) in action.iter_mut().zip(&self.bounds.0).zip(&self.bounds.1) {
            *a = a.clamp(*lo, *hi);
        }
        Ok(action)
    }

    fn reset(&mut self) {}
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Window;
    use crate::policy::FnPolicy;
    use crate::testing::{ToyModel, ToyParams, ToyRun};

    #[test]
    fn plays_the_policy_clamped_and_refuses_bad_shapes() {
        let task: Arc<dyn Task> = Arc::new(ToyRun);
        let policy = Arc::new(FnPolicy::new(task.observation_dim(), 2, |o: &[f64]| {
            vec![3.0 * o[0], -0.25]
        }));
        let mut p = PolicyPlanner::new(task.clone(), policy).expect("shapes agree");
        let model = ToyModel::new(ToyParams::default(), 2);
        let ctx = model.adapt(&Window::new(1)).expect("context");
        let obs = vec![0.5; task.observation_dim()];
        assert_eq!(p.plan(&obs, &model, &ctx).expect("plan"), vec![1.0, -0.25]);
        assert!(matches!(
            p.plan(&[0.5], &model, &ctx),
            Err(PlanError::Observation(_))
        ));
        let nan = Arc::new(FnPolicy::new(task.observation_dim(), 2, |_: &[f64]| {
            vec![f64::NAN, 0.0]
        }));
        let mut p = PolicyPlanner::new(task.clone(), nan).expect("shapes agree");
        assert!(matches!(
            p.plan(&obs, &model, &ctx),
            Err(PlanError::Config(_))
        ));
        let wrong = Arc::new(FnPolicy::new(1, 2, |_: &[f64]| vec![0.0, 0.0]));
        assert!(PolicyPlanner::new(task, wrong).is_err());
    }
}

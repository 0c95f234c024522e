//! Planners: choose an action from the current observation with a dynamics model.
//!
//! Every planner scores its whole population with one batched model call per horizon step.
//! - [`RandomShooting`]: uniform random action sequences, best discounted return.
//! - [`Cem`]: the cross-entropy method with elites, smoothing and a warm start.
//! - [`Mac`]: the Meta Adaptation Controller (paper Alg. 3).

mod cem;
mod mac;
mod shooting;

pub use cem::{Cem, CemConfig};
pub use mac::{Mac, MacConfig, Similarity};
pub use shooting::{RandomShooting, ShootingConfig};

use crate::model::{Context, DynamicsModel, ModelError};

/// Errors of planning.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The model failed.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The observation has the wrong length or is not finite.
    #[error("observation: {0}")]
    Observation(String),
    /// Bad configuration.
    #[error("invalid planner configuration: {0}")]
    Config(String),
}

/// Chooses actions by optimising over imagined futures.
pub trait Planner: Send {
    /// The action to execute in state `obs`, planned with `model` adapted as `ctx`.
    fn plan(
        &mut self,
        obs: &[f64],
        model: &dyn DynamicsModel,
        ctx: &Context,
    ) -> Result<Vec<f64>, PlanError>;
    /// Forgets warm-start state (a new episode or task).
    fn reset(&mut self);
}

/// Checks that an observation has length `dim` and is finite.
pub fn check_observation(obs: &[f64], dim: usize) -> Result<(), PlanError> {
    if obs.len() != dim {
        return Err(PlanError::Observation(format!(
            "length {} but the model's state has {dim}",
            obs.len()
        )));
    }
    if let Some(i) = obs.iter().position(|v| !v.is_finite()) {
        return Err(PlanError::Observation(format!(
            "component {i} is not finite"
        )));
    }
    Ok(())
}

/// Discounted predicted returns of the action sequences in `actions` from one start state.
///
/// `actions` is laid out horizon-major (`horizon × n × action_dim`), so the actions of one
/// horizon step are one contiguous batch for the model. A row that the task declares
/// terminated earns nothing afterwards.
pub fn sequence_returns(
    model: &dyn DynamicsModel,
    ctx: &Context,
    task: &dyn crate::task::Task,
    obs: &[f32],
    actions: &[f32],
    horizon: usize,
    discount: f32,
) -> Result<Vec<f32>, PlanError> {
    let (sd, ad) = (model.state_dim(), model.action_dim());
    let n = actions.len() / (horizon * ad).max(1);
    let mut s: Vec<f32> = obs.iter().copied().cycle().take(n * sd).collect();
    let mut s2 = vec![0.0f32; n * sd];
    let mut r = vec![0.0f32; n];
    let mut term = vec![false; n];
    let mut alive = vec![true; n];
    let mut ret = vec![0.0f32; n];
    let mut g = 1.0f32;
    for t in 0..horizon {
        let a = &actions[t * n * ad..(t + 1) * n * ad];
        model.predict(ctx, &s, a, &mut s2)?;
        task.reward_batch(&s, a, &s2, &mut r);
        task.terminated_batch(&s2, &mut term);
        for i in 0..n {
            if alive[i] {
                ret[i] += g * r[i];
                alive[i] = !term[i];
            }
        }
        g *= discount;
        std::mem::swap(&mut s, &mut s2);
    }
    Ok(ret)
}

/// Indices of the `k` largest scores, best first; ties go to the lower index so the result is
/// deterministic.
pub fn top_k(scores: &[f32], k: usize) -> Vec<usize> {
    let k = k.min(scores.len());
    let cmp = |a: &usize, b: &usize| scores[*b].total_cmp(&scores[*a]).then(a.cmp(b));
    let mut idx: Vec<usize> = (0..scores.len()).collect();
    if k < idx.len() && k > 0 {
        idx.select_nth_unstable_by(k - 1, cmp);
        idx.truncate(k);
    }
    idx.sort_unstable_by(cmp);
    idx
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn top_k_is_sorted_and_stable() {
        let s = [0.5, 2.0, 2.0, -1.0, 3.0];
        assert_eq!(top_k(&s, 3), vec![4, 1, 2]);
        assert_eq!(top_k(&s, 10), vec![4, 1, 2, 0, 3]);
    }

    #[test]
    fn bad_observations_are_errors() {
        assert!(check_observation(&[0.0], 2).is_err());
        assert!(check_observation(&[0.0, f64::NAN], 2).is_err());
        assert!(check_observation(&[0.0, 1.0], 2).is_ok());
    }
}

//! Policies: state → action maps used as MAC's reference behaviour or trained by SAC.
//!
//! Anything that maps an observation to an action can be a [`Policy`]: a trained network, a
//! classical feedback controller, or a closure wrapped in [`FnPolicy`]. The batched
//! [`Policy::act_batch`] is what MAC calls on its whole population of imagined states.
//!
//! [`Sac`] (soft actor-critic) trains a network policy on any
//! [`Environment`](crate::env::Environment) and yields a [`SacPolicy`]; [`evaluate`] scores
//! any policy over seeded episodes.

mod eval;
mod replay;
pub mod sac;

pub use eval::{EvalError, evaluate};
pub use replay::{Batch, ReplayBuffer, ReplayParts};
pub use sac::{
    EpisodeRecord, EvalRecord, History, Sac, SacConfig, SacError, SacPolicy, TrainConfig,
    TrainEvent, UpdateStats,
};

use std::sync::Arc;

/// A deterministic state-feedback policy.
///
/// # Contract
/// - `act` is a pure function of the observation: the same observation gives the same action
///   (no state between calls), of `action_dim` finite components within the action bounds of
///   the environments it is made for (an environment clamps anything outside).
/// - `act_batch` equals `act` row by row up to f32 rounding, whatever the batch size.
pub trait Policy: Send + Sync {
    /// Observation length this policy expects.
    fn observation_dim(&self) -> usize;
    /// Action length it produces.
    fn action_dim(&self) -> usize;
    /// The action for one observation.
    fn act(&self, obs: &[f64]) -> Vec<f64>;
    /// Actions for `n` observations stored row-major (`n × observation_dim`), written row-major
    /// into `out` (`n × action_dim`). The default calls [`Policy::act`] per row; network
    /// policies override it with one batched forward pass.
    fn act_batch(&self, obs: &[f32], out: &mut [f32]) {
        let (od, ad) = (self.observation_dim(), self.action_dim());
        let mut o = vec![0.0; od];
        for (row, dst) in obs.chunks_exact(od).zip(out.chunks_exact_mut(ad)) {
            for (d, s) in o.iter_mut().zip(row) {
                *d = f64::from(*s);
            }
            for (d, s) in dst.iter_mut().zip(self.act(&o)) {
                *d = s as f32;
            }
        }
    }
}

impl<T: Policy + ?Sized> Policy for Arc<T> {
    fn observation_dim(&self) -> usize {
        (**self).observation_dim()
    }
    fn action_dim(&self) -> usize {
        (**self).action_dim()
    }
    fn act(&self, obs: &[f64]) -> Vec<f64> {
        (**self).act(obs)
    }
    fn act_batch(&self, obs: &[f32], out: &mut [f32]) {
        (**self).act_batch(obs, out)
    }
}

/// A closure used as a policy (a hand-written controller).
pub struct FnPolicy<F> {
    observation_dim: usize,
    action_dim: usize,
    f: F,
}

impl<F> FnPolicy<F>
where
    F: Fn(&[f64]) -> Vec<f64> + Send + Sync,
{
    /// Wraps `f`, which must return `action_dim` components for `observation_dim` inputs.
    pub fn new(observation_dim: usize, action_dim: usize, f: F) -> Self {
        Self {
            observation_dim,
            action_dim,
            f,
        }
    }
}

impl<F> Policy for FnPolicy<F>
where
    F: Fn(&[f64]) -> Vec<f64> + Send + Sync,
{
    fn observation_dim(&self) -> usize {
        self.observation_dim
    }
    fn action_dim(&self) -> usize {
        self.action_dim
    }
    fn act(&self, obs: &[f64]) -> Vec<f64> {
        (self.f)(obs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closure_policy_batches_row_by_row() {
        let p = FnPolicy::new(2, 1, |o: &[f64]| vec![o[0] - o[1]]);
        let mut out = [0.0f32; 3];
        p.act_batch(&[1.0, 2.0, 5.0, 1.0, 0.0, 0.0], &mut out);
        assert_eq!(out, [-1.0, 4.0, 0.0]);
    }
}

//! Planners: choose an action from the current observation with a dynamics model.
//!
//! Every planner scores its whole population with one batched model call per horizon step.
//! - [`RandomShooting`]: uniform random action sequences, best discounted return.
//! - [`Cem`]: the cross-entropy method with elites, smoothing and a warm start.
//! - [`Mppi`]: model-predictive path integral control, the weighted average of noisy plans.
//! - [`Icem`]: the improved CEM, with coloured noise, kept elites and a shrinking population.
//! - [`Mac`]: the Meta Adaptation Controller (paper Alg. 3), ours and the paper's.
//!
//! All rank their rows the same way ([`Standing`]): a predicted fall below every longer life,
//! a NaN prediction last.

mod cem;
mod icem;
mod mac;
mod mppi;
mod policy;
mod shooting;

pub use cem::{Cem, CemConfig};
pub use icem::{ColouredNoise, Icem, IcemConfig};
pub use mac::{Mac, MacConfig, MacStats, Ranking, Sampler, Similarity};
pub use mppi::{Mppi, MppiConfig};
pub use policy::PolicyPlanner;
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
///
/// # Contract
/// - `plan` returns a finite action of the task's action length within its bounds, or an
///   error: a wrong-length or non-finite observation is [`PlanError::Observation`], a model
///   failure [`PlanError::Model`].
/// - It is deterministic given the planner's seed and the calls since it was built: warm
///   starts (the sampling distribution) carry over between calls, and `reset` forgets them,
///   not the random stream.
/// - It changes nothing outside itself: the model and context are only read.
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

/// How one row of a population ranks against the others (greater is better, see
/// [`Standing::rank`]).
///
/// A row the task declares terminated (a fall) earns nothing afterwards, and it ranks below every
/// row that stayed alive longer, whatever its score: the horizon cannot see that a fall forfeits
/// every later reward of the episode, so a planner comparing horizon scores alone would prefer a
/// quick fall to a living sequence whose steps score negative.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Standing {
    /// Horizon steps before the first predicted terminal state (the horizon when there is none).
    pub lived: usize,
    /// The planner's score (a discounted return, a summed similarity…). NaN ranks last.
    pub score: f32,
    /// Breaks ties between equal scores (MAC (paper): the predicted reward). NaN ranks last.
    pub tie: f32,
}

impl Standing {
    /// `Greater` when `self` is the better row: a NaN score below everything, then longer
    /// lives, then higher scores, then higher tie-breaks.
    pub fn rank(&self, other: &Self) -> std::cmp::Ordering {
        let finite = |v: f32| !v.is_nan();
        let value = |a: f32, b: f32| {
            finite(a).cmp(&finite(b)).then_with(|| {
                if finite(a) {
                    a.total_cmp(&b)
                } else {
                    std::cmp::Ordering::Equal
                }
            })
        };
        finite(self.score)
            .cmp(&finite(other.score))
            .then(self.lived.cmp(&other.lived))
            .then_with(|| value(self.score, other.score))
            .then_with(|| value(self.tie, other.tie))
    }
}

/// Standings of the action sequences in `actions` from one start state: the discounted predicted
/// return of each and how long it stays alive.
///
/// `actions` is laid out horizon-major (`horizon × n × action_dim`), so the actions of one
/// horizon step are one contiguous batch for the model. A row that the task declares
/// terminated earns nothing afterwards (see [`Standing`]). When the model asks for member
/// rollouts ([`DynamicsModel::member_rollouts`], an [`crate::model::Ensemble`] under TS∞), each
/// sequence is rolled out once per member: its score is `mean − κ·std` of the members'
/// returns, its life the shortest of theirs.
pub fn sequence_returns(
    model: &dyn DynamicsModel,
    ctx: &Context,
    task: &dyn crate::task::Task,
    obs: &[f32],
    actions: &[f32],
    horizon: usize,
    discount: f32,
) -> Result<Vec<Standing>, PlanError> {
    let Some(rollouts) = model.member_rollouts() else {
        let predict = |s: &[f32], a: &[f32], o: &mut [f32]| model.predict(ctx, s, a, o);
        return rollout(model, predict, task, obs, actions, horizon, discount);
    };
    // TS∞: each candidate once per member, then `mean − κ·std` of the members' scores; a
    // candidate lives as long as its shortest-lived member predicts (a fall any member
    // foresees is a fall the model cannot rule out).
    let per_member = (0..rollouts.members.max(1))
        .map(|k| {
            let predict =
                |s: &[f32], a: &[f32], o: &mut [f32]| model.predict_member(ctx, k, s, a, o);
            rollout(model, predict, task, obs, actions, horizon, discount)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let k = per_member.len() as f32;
    Ok((0..per_member[0].len())
        .map(|i| {
            let mean = per_member.iter().map(|m| m[i].score).sum::<f32>() / k;
            let var = per_member
                .iter()
                .map(|m| (m[i].score - mean) * (m[i].score - mean))
                .sum::<f32>()
                / k;
            Standing {
                lived: per_member.iter().map(|m| m[i].lived).min().unwrap_or(0),
                score: mean - rollouts.kappa * var.sqrt(),
                tie: 0.0,
            }
        })
        .collect())
}

/// [`sequence_returns`] through one prediction function.
fn rollout(
    model: &dyn DynamicsModel,
    predict: impl Fn(&[f32], &[f32], &mut [f32]) -> Result<(), ModelError>,
    task: &dyn crate::task::Task,
    obs: &[f32],
    actions: &[f32],
    horizon: usize,
    discount: f32,
) -> Result<Vec<Standing>, PlanError> {
    let (sd, ad) = (model.state_dim(), model.action_dim());
    let n = actions.len() / (horizon * ad).max(1);
    let mut s: Vec<f32> = obs.iter().copied().cycle().take(n * sd).collect();
    let mut s2 = vec![0.0f32; n * sd];
    let mut r = vec![0.0f32; n];
    let mut term = vec![false; n];
    let mut alive = vec![true; n];
    let mut out = vec![Standing::default(); n];
    let mut g = 1.0f32;
    for t in 0..horizon {
        let a = &actions[t * n * ad..(t + 1) * n * ad];
        predict(&s, a, &mut s2)?;
        task.reward_batch(&s, a, &s2, &mut r);
        task.terminated_batch(&s2, &mut term);
        for i in 0..n {
            if alive[i] {
                out[i].score += g * r[i];
                alive[i] = !term[i];
                out[i].lived += usize::from(alive[i]);
            }
        }
        g *= discount;
        std::mem::swap(&mut s, &mut s2);
    }
    Ok(out)
}

/// The plan shifted by one step, the freed last step set to `fill`.
pub(crate) fn shift_plan(plan: &[f32], fill: &[f32]) -> Vec<f32> {
    let ad = fill.len();
    let mut out = plan[ad.min(plan.len())..].to_vec();
    out.extend_from_slice(fill);
    out
}

/// The centre of the action bounds.
pub(crate) fn centre(low: &[f32], high: &[f32]) -> Vec<f32> {
    low.iter().zip(high).map(|(l, h)| 0.5 * (l + h)).collect()
}

/// CEM's update of a sampling distribution (`mean`, `std`, one value per horizon step and action
/// component `j`) towards its `m` elites: `μ ← αμ + (1−α)·mean(elites)`, the same for the
/// standard deviation. `value(i, j)` is component `j` of elite `i`.
pub(crate) fn refit_to_elites(
    mean: &mut [f32],
    std: &mut [f32],
    alpha: f32,
    m: usize,
    value: impl Fn(usize, usize) -> f32,
) {
    let count = m as f32;
    for j in 0..mean.len() {
        let vals = (0..m).map(|i| value(i, j));
        let mu = vals.clone().sum::<f32>() / count;
        let var = vals.map(|v| (v - mu) * (v - mu)).sum::<f32>() / count;
        mean[j] = alpha * mean[j] + (1.0 - alpha) * mu;
        std[j] = alpha * std[j] + (1.0 - alpha) * var.sqrt();
    }
}

/// Indices of the `k` best rows by [`Standing::rank`], best first; ties go to the lower index so
/// the result is deterministic.
pub fn top_k(rows: &[Standing], k: usize) -> Vec<usize> {
    let k = k.min(rows.len());
    let cmp = |a: &usize, b: &usize| rows[*b].rank(&rows[*a]).then(a.cmp(b));
    let mut idx: Vec<usize> = (0..rows.len()).collect();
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

    fn scores(v: &[f32]) -> Vec<Standing> {
        v.iter()
            .map(|&score| Standing {
                score,
                ..Standing::default()
            })
            .collect()
    }

    #[test]
    fn top_k_is_sorted_and_stable() {
        let s = scores(&[0.5, 2.0, 2.0, -1.0, 3.0]);
        assert_eq!(top_k(&s, 3), vec![4, 1, 2]);
        assert_eq!(top_k(&s, 10), vec![4, 1, 2, 0, 3]);
    }

    #[test]
    fn nan_scores_rank_last() {
        let s = scores(&[f32::NAN, -5.0, -f32::NAN, f32::NEG_INFINITY, 1.0]);
        assert_eq!(top_k(&s, 5), vec![4, 1, 3, 0, 2]);
        assert_eq!(top_k(&s, 1), vec![4]);
        // Even below rows that lived less.
        let mut rows = scores(&[f32::NAN, -1.0]);
        rows[0].lived = 5;
        assert_eq!(top_k(&rows, 2), vec![1, 0]);
    }

    #[test]
    fn a_fall_ranks_below_a_longer_life_whatever_its_score() {
        let rows = [
            Standing {
                lived: 2,
                score: 10.0,
                tie: 0.0,
            },
            Standing {
                lived: 5,
                score: -3.0,
                tie: 0.0,
            },
            Standing {
                lived: 5,
                score: -3.0,
                tie: 1.0,
            },
        ];
        assert_eq!(top_k(&rows, 3), vec![2, 1, 0]);
    }

    #[test]
    fn bad_observations_are_errors() {
        assert!(check_observation(&[0.0], 2).is_err());
        assert!(check_observation(&[0.0, f64::NAN], 2).is_err());
        assert!(check_observation(&[0.0, 1.0], 2).is_ok());
    }
}

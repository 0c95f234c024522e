//! Model-predictive path integral control (MPPI, Williams et al. 2017): the exponentially
//! weighted average of noisy perturbations of a nominal plan, warm-started by shifting.

use std::sync::Arc;

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::{
    PlanError, Planner, Standing, centre, check_observation, sequence_returns, shift_plan,
};
use crate::model::{Context, DynamicsModel};
use crate::task::Task;

/// MPPI settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MppiConfig {
    /// Sequences per iteration. Default 500.
    pub population: usize,
    /// Planning horizon. Default 10.
    pub horizon: usize,
    /// Weighted-average updates per control step. Default 1 (the original MPPI).
    pub iterations: usize,
    /// Temperature λ of the weights `exp((R − R_max) / λ)`, in units of the predicted
    /// discounted return: small λ follows the best sequence, large λ averages. Default 1.0.
    pub lambda: f32,
    /// Standard deviation of the perturbations, as a fraction of the half-range of the action
    /// bounds. Default 0.5.
    pub noise_std: f32,
    /// Weight of the old plan in the update (`μ ← αμ + (1−α) Σ wᵢ aᵢ`). Default 0.
    pub alpha: f32,
    /// Reward discount. Default 0.99.
    pub discount: f32,
    /// Start each control step from the previous plan shifted by one step. Default true.
    pub warm_start: bool,
    /// Sampler seed. Default 0.
    pub seed: u64,
}

impl Default for MppiConfig {
    fn default() -> Self {
        Self {
            population: 500,
            horizon: 10,
            iterations: 1,
            lambda: 1.0,
            noise_std: 0.5,
            alpha: 0.0,
            discount: 0.99,
            warm_start: true,
            seed: 0,
        }
    }
}

impl MppiConfig {
    /// Model rows scored per control step.
    pub fn rows_per_step(&self) -> usize {
        self.population * self.iterations
    }

    /// Checks the settings: positive sizes, a positive finite temperature `lambda` and
    /// `noise_std`, `alpha` in [0, 1).
    pub fn validate(&self) -> Result<(), PlanError> {
        if self.population == 0 || self.horizon == 0 || self.iterations == 0 {
            return Err(PlanError::Config(
                "MPPI: population, horizon and iterations must be positive".into(),
            ));
        }
        if !(self.lambda.is_finite() && self.lambda > 0.0) {
            return Err(PlanError::Config(format!(
                "MPPI: the temperature lambda must be positive and finite, got {}",
                self.lambda
            )));
        }
        if !(self.noise_std.is_finite() && self.noise_std > 0.0) {
            return Err(PlanError::Config(format!(
                "MPPI: noise_std must be positive and finite, got {}",
                self.noise_std
            )));
        }
        if !(0.0..1.0).contains(&self.alpha) {
            return Err(PlanError::Config(format!(
                "MPPI: alpha must be in [0, 1), got {}",
                self.alpha
            )));
        }
        Ok(())
    }
}

/// MPPI model-predictive control.
///
/// Falls and NaNs follow [`Standing`]: only the sequences of the longest predicted life with a
/// finite score carry weight, so a predicted fall never pulls the plan towards itself while any
/// sequence stays alive longer. The executed action is the first step of the updated plan.
pub struct Mppi {
    cfg: MppiConfig,
    task: Arc<dyn Task>,
    rng: StdRng,
    low: Vec<f32>,
    high: Vec<f32>,
    mean: Vec<f32>,
}

impl Mppi {
    /// An MPPI planner scoring sequences with `task`'s batched reward.
    pub fn new(cfg: MppiConfig, task: Arc<dyn Task>) -> Result<Self, PlanError> {
        cfg.validate()?;
        let (low, high) = task.action_bounds();
        Ok(Self {
            rng: StdRng::seed_from_u64(cfg.seed),
            low: low.iter().map(|&v| v as f32).collect(),
            high: high.iter().map(|&v| v as f32).collect(),
            mean: Vec::new(),
            cfg,
            task,
        })
    }
}

/// The normalised MPPI weights of `rows`: `exp((R − R_max) / λ)` over the rows that share the
/// best life with a finite score, zero elsewhere. All zero when no score is finite.
pub(crate) fn path_integral_weights(rows: &[Standing], lambda: f32) -> Vec<f32> {
    let alive = rows
        .iter()
        .filter(|r| r.score.is_finite())
        .map(|r| r.lived)
        .max();
    let mut w = vec![0.0f32; rows.len()];
    let Some(alive) = alive else { return w };
    let eligible = |r: &Standing| r.lived == alive && r.score.is_finite();
    let best = rows
        .iter()
        .filter(|r| eligible(r))
        .map(|r| r.score)
        .fold(f32::NEG_INFINITY, f32::max);
    let mut total = 0.0f32;
    for (wi, r) in w.iter_mut().zip(rows) {
        if eligible(r) {
            *wi = ((r.score - best) / lambda).exp();
            total += *wi;
        }
    }
    // total ≥ 1: the best row itself has weight exp(0).
    for wi in &mut w {
        *wi /= total;
    }
    w
}

impl Planner for Mppi {
    fn plan(
        &mut self,
        obs: &[f64],
        model: &dyn DynamicsModel,
        ctx: &Context,
    ) -> Result<Vec<f64>, PlanError> {
        check_observation(obs, model.state_dim())?;
        let (n, h, ad) = (self.cfg.population, self.cfg.horizon, model.action_dim());
        let centre = centre(&self.low, &self.high);
        if self.mean.len() != h * ad || !self.cfg.warm_start {
            self.mean = centre.iter().copied().cycle().take(h * ad).collect();
        }
        let std: Vec<f32> = (0..ad)
            .map(|k| self.cfg.noise_std * 0.5 * (self.high[k] - self.low[k]))
            .collect();
        let o: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
        let mut mean = self.mean.clone();
        let mut actions = vec![0.0f32; h * n * ad];
        for _ in 0..self.cfg.iterations {
            for t in 0..h {
                for i in 0..n {
                    for k in 0..ad {
                        let z: f32 = StandardNormal.sample(&mut self.rng);
                        actions[(t * n + i) * ad + k] =
                            (mean[t * ad + k] + std[k] * z).clamp(self.low[k], self.high[k]);
                    }
                }
            }
            // The unperturbed plan is one of the candidates, so a good plan is never lost to
            // noise alone.
            for t in 0..h {
                let dst = t * n * ad;
                actions[dst..dst + ad].copy_from_slice(&mean[t * ad..(t + 1) * ad]);
            }
            let rows = sequence_returns(
                model,
                ctx,
                self.task.as_ref(),
                &o,
                &actions,
                h,
                self.cfg.discount,
            )?;
            let w = path_integral_weights(&rows, self.cfg.lambda);
            if w.iter().all(|&v| v == 0.0) {
                continue; // every prediction is NaN: keep the plan
            }
            let a = self.cfg.alpha;
            for t in 0..h {
                for k in 0..ad {
                    let avg: f32 = (0..n).map(|i| w[i] * actions[(t * n + i) * ad + k]).sum();
                    let j = t * ad + k;
                    mean[j] = (a * mean[j] + (1.0 - a) * avg).clamp(self.low[k], self.high[k]);
                }
            }
        }
        self.mean = shift_plan(&mean, &centre);
        Ok(mean[..ad].iter().map(|&v| f64::from(v)).collect())
    }

    fn reset(&mut self) {
        self.mean.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(lived: usize, score: f32) -> Standing {
        Standing {
            lived,
            score,
            tie: 0.0,
        }
    }

    #[test]
    fn weights_follow_the_longest_life_and_skip_nans() {
        let rows = [row(3, 10.0), row(5, 1.0), row(5, 0.0), row(5, f32::NAN)];
        let w = path_integral_weights(&rows, 1.0);
        assert_eq!(w[0], 0.0, "a shorter life carries no weight");
        assert_eq!(w[3], 0.0, "a NaN carries no weight");
        let e = (-1.0f32).exp();
        assert!((w[1] - 1.0 / (1.0 + e)).abs() < 1e-6, "{w:?}");
        assert!((w[2] - e / (1.0 + e)).abs() < 1e-6, "{w:?}");
        assert!(path_integral_weights(&[row(1, f32::NAN)], 1.0)[0] == 0.0);
    }

    #[test]
    fn bad_configs_are_errors() {
        let task: Arc<dyn Task> = Arc::new(crate::testing::ToyReach::default());
        for cfg in [
            MppiConfig {
                lambda: 0.0,
                ..MppiConfig::default()
            },
            MppiConfig {
                lambda: -1.0,
                ..MppiConfig::default()
            },
            MppiConfig {
                noise_std: 0.0,
                ..MppiConfig::default()
            },
            MppiConfig {
                alpha: 1.0,
                ..MppiConfig::default()
            },
            MppiConfig {
                population: 0,
                ..MppiConfig::default()
            },
        ] {
            assert!(
                matches!(
                    Mppi::new(cfg.clone(), task.clone()),
                    Err(PlanError::Config(_))
                ),
                "{cfg:?} accepted"
            );
        }
        assert!(Mppi::new(MppiConfig::default(), task).is_ok());
    }

    #[test]
    fn temperature_moves_from_argmax_to_average() {
        let rows = [row(2, 1.0), row(2, 0.0)];
        let cold = path_integral_weights(&rows, 1e-3);
        let hot = path_integral_weights(&rows, 1e3);
        assert!(cold[0] > 0.999);
        assert!((hot[0] - 0.5).abs() < 1e-3);
    }
}

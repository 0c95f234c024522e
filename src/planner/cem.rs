//! The cross-entropy method (CEM) over action sequences, with smoothing and a warm start.

use std::sync::Arc;

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::{
    PlanError, Planner, Standing, centre, check_observation, refit_to_elites, sequence_returns,
    shift_plan, top_k,
};
use crate::model::{Context, DynamicsModel};
use crate::task::Task;

/// CEM settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CemConfig {
    /// Sequences per iteration. Default 500.
    pub population: usize,
    /// Planning horizon. Default 10.
    pub horizon: usize,
    /// Refinement iterations per control step. Default 5.
    pub iterations: usize,
    /// Elites kept per iteration. Default 50.
    pub elites: usize,
    /// Weight of the old distribution in the update (`μ ← αμ + (1−α)μ_elite`). Default 0.1.
    pub alpha: f32,
    /// Initial standard deviation, as a fraction of the half-range of the action bounds.
    /// Default 0.5.
    pub init_std: f32,
    /// Reward discount. Default 0.99.
    pub discount: f32,
    /// Start each control step from the previous plan shifted by one step. Default true.
    pub warm_start: bool,
    /// Sampler seed. Default 0.
    pub seed: u64,
}

impl Default for CemConfig {
    fn default() -> Self {
        Self {
            population: 500,
            horizon: 10,
            iterations: 5,
            elites: 50,
            alpha: 0.1,
            init_std: 0.5,
            discount: 0.99,
            warm_start: true,
            seed: 0,
        }
    }
}

/// CEM model-predictive control.
pub struct Cem {
    cfg: CemConfig,
    task: Arc<dyn Task>,
    rng: StdRng,
    low: Vec<f32>,
    high: Vec<f32>,
    mean: Vec<f32>,
}

impl Cem {
    /// A CEM planner scoring sequences with `task`'s batched reward.
    pub fn new(cfg: CemConfig, task: Arc<dyn Task>) -> Result<Self, PlanError> {
        if cfg.population == 0 || cfg.horizon == 0 || cfg.iterations == 0 {
            return Err(PlanError::Config(
                "population, horizon and iterations must be positive".into(),
            ));
        }
        if cfg.elites == 0 || cfg.elites > cfg.population {
            return Err(PlanError::Config(format!(
                "elites must be in 1..={} (the population), got {}",
                cfg.population, cfg.elites
            )));
        }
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

impl Planner for Cem {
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
        let mut mean = self.mean.clone();
        let mut std: Vec<f32> = (0..h * ad)
            .map(|j| self.cfg.init_std * 0.5 * (self.high[j % ad] - self.low[j % ad]))
            .collect();
        let o: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
        let mut actions = vec![0.0f32; h * n * ad];
        let mut best: (Option<Standing>, Vec<f32>) = (None, vec![0.0f32; h * ad]);
        for _ in 0..self.cfg.iterations {
            for t in 0..h {
                for i in 0..n {
                    for k in 0..ad {
                        let z: f32 = StandardNormal.sample(&mut self.rng);
                        let j = t * ad + k;
                        actions[(t * n + i) * ad + k] =
                            (mean[j] + std[j] * z).clamp(self.low[k], self.high[k]);
                    }
                }
            }
            let ret = sequence_returns(
                model,
                ctx,
                self.task.as_ref(),
                &o,
                &actions,
                h,
                self.cfg.discount,
            )?;
            let elites = top_k(&ret, self.cfg.elites);
            if best.0.is_none_or(|b| ret[elites[0]].rank(&b).is_gt()) {
                best.0 = Some(ret[elites[0]]);
                for t in 0..h {
                    let src = (t * n + elites[0]) * ad;
                    best.1[t * ad..(t + 1) * ad].copy_from_slice(&actions[src..src + ad]);
                }
            }
            refit_to_elites(&mut mean, &mut std, self.cfg.alpha, elites.len(), |i, j| {
                let (t, k) = (j / ad, j % ad);
                actions[(t * n + elites[i]) * ad + k]
            });
        }
        // Warm start: the next step begins from this plan shifted by one.
        self.mean = shift_plan(&mean, &centre);
        Ok(best.1[..ad].iter().map(|&v| f64::from(v)).collect())
    }

    fn reset(&mut self) {
        self.mean.clear();
    }
}

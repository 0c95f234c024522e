//! Random-shooting MPC: uniform random action sequences, execute the first action of the best.

use std::sync::Arc;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use super::{PlanError, Planner, check_observation, sequence_returns};
use crate::model::{Context, DynamicsModel};
use crate::task::Task;

/// Random-shooting settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShootingConfig {
    /// Number of sequences. Default 1024 (the paper: 4096).
    pub population: usize,
    /// Planning horizon. Default 10.
    pub horizon: usize,
    /// Reward discount per step. Default 0.99.
    pub discount: f32,
    /// Sampler seed. Default 0.
    pub seed: u64,
}

impl Default for ShootingConfig {
    fn default() -> Self {
        Self {
            population: 1024,
            horizon: 10,
            discount: 0.99,
            seed: 0,
        }
    }
}

/// Random-shooting MPC (the RMPC and FMPC planner of the paper).
pub struct RandomShooting {
    cfg: ShootingConfig,
    task: Arc<dyn Task>,
    rng: StdRng,
    low: Vec<f32>,
    high: Vec<f32>,
}

impl RandomShooting {
    /// A planner scoring sequences with `task`'s batched reward.
    pub fn new(cfg: ShootingConfig, task: Arc<dyn Task>) -> Result<Self, PlanError> {
        if cfg.population == 0 || cfg.horizon == 0 {
            return Err(PlanError::Config(
                "population and horizon must be positive".into(),
            ));
        }
        let (low, high) = task.action_bounds();
        Ok(Self {
            rng: StdRng::seed_from_u64(cfg.seed),
            low: low.iter().map(|&v| v as f32).collect(),
            high: high.iter().map(|&v| v as f32).collect(),
            cfg,
            task,
        })
    }
}

impl Planner for RandomShooting {
    fn plan(
        &mut self,
        obs: &[f64],
        model: &dyn DynamicsModel,
        ctx: &Context,
    ) -> Result<Vec<f64>, PlanError> {
        check_observation(obs, model.state_dim())?;
        let (n, h, ad) = (self.cfg.population, self.cfg.horizon, model.action_dim());
        let mut actions = vec![0.0f32; h * n * ad];
        for (j, a) in actions.iter_mut().enumerate() {
            let k = j % ad;
            *a = self.rng.random_range(self.low[k]..=self.high[k]);
        }
        let o: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
        let ret = sequence_returns(
            model,
            ctx,
            self.task.as_ref(),
            &o,
            &actions,
            h,
            self.cfg.discount,
        )?;
        let best = super::top_k(&ret, 1)[0];
        Ok(actions[best * ad..(best + 1) * ad]
            .iter()
            .map(|&v| f64::from(v))
            .collect())
    }

    fn reset(&mut self) {}
}

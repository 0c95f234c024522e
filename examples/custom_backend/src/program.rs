//! The meta-train-and-run program of the template, as a function that `src/main.rs` calls at
//! full size and a test at a small one.

use std::sync::Arc;

use mac_rl::planner::Similarity;
use mac_rl::prelude::*;

use super::{HoldAngle, pd_reference, pendulum_env, pendulum_family};

/// The sizes of one run.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// Random-action rollouts per training task (100 steps each).
    pub rollouts: usize,
    /// REPTILE meta-iterations.
    pub iterations: usize,
    /// Planner population.
    pub population: usize,
    /// Planner horizon, control steps.
    pub horizon: usize,
    /// MAC's comparison space.
    pub similarity: Similarity,
    /// Weight of the predicted reward in MAC's score.
    pub reward_weight: f32,
    /// Seed of the data, the networks, the planners and the resets.
    pub seed: u64,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            rollouts: 10,
            iterations: 400,
            population: 256,
            horizon: 8,
            similarity: Similarity::Delta,
            reward_weight: 0.1,
            seed: 0,
        }
    }
}

/// Total rewards of one run: `(test task, method, total over one episode)`.
#[derive(Debug, Clone)]
pub struct Report {
    /// One row per test task and method.
    pub rows: Vec<(String, &'static str, f64)>,
}

impl Report {
    /// The total of `method` on test task `task` (its index in the family's test list).
    pub fn total(&self, task: usize, method: &str) -> Option<f64> {
        let name = pendulum_family().test.get(task)?.name.clone();
        self.rows
            .iter()
            .find(|(t, m, _)| *t == name && *m == method)
            .map(|r| r.2)
    }
}

/// Collects random-action data on the training tasks, meta-trains an ENN with REPTILE, and runs
/// one episode of each method on each test task: the reference alone (the PD controller, no
/// model), FMPC (random shooting on the adapted ENN) and MAC (the PD controller's behaviour in
/// the reference task, reproduced through the adapted ENN).
pub fn run(
    cfg: &RunConfig,
    mut progress: impl FnMut(&str),
) -> Result<Report, Box<dyn std::error::Error>> {
    let task: Arc<dyn Task> = Arc::new(HoldAngle::default());
    let family = pendulum_family();
    progress("collecting random-action data");
    let data = family
        .train
        .iter()
        .enumerate()
        .map(|(i, mt)| {
            let collect = CollectConfig {
                rollouts: cfg.rollouts,
                rollout_len: 100,
                seed: cfg.seed.wrapping_add(i as u64),
                ..CollectConfig::default()
            };
            collect_random(
                &mut pendulum_env(task.clone(), &mt.params)?,
                &collect,
                |_, _| {},
            )
        })
        .collect::<Result<Vec<_>, _>>()?;

    progress("meta-training the ENN (REPTILE)");
    let model_cfg = ModelConfig {
        hidden: vec![64, 64],
        embedding_dim: 4,
        seed: cfg.seed,
        ..ModelConfig::default()
    };
    let mut enn = NeuralModel::new(3, 1, data.len(), model_cfg)?;
    let reptile = ReptileConfig {
        iterations: cfg.iterations,
        inner_steps: 10,
        inner_lr: 0.01,
        seed: cfg.seed,
        ..ReptileConfig::default()
    };
    reptile_train(&mut enn, &data, &reptile, 0, |_, _| true)?;

    let reference = pd_reference(HoldAngle::default().target);
    let reference_task = family.reference_index().unwrap_or(0);
    let mut rows = Vec::new();
    for mt in &family.test {
        progress(&format!("testing on `{}`", mt.name));
        for method in ["reference alone", "FMPC", "MAC"] {
            let mut planner: Box<dyn Planner> = match method {
                "reference alone" => Box::new(PolicyPlanner::new(task.clone(), reference.clone())?),
                "FMPC" => Box::new(RandomShooting::new(
                    ShootingConfig {
                        population: cfg.population,
                        horizon: cfg.horizon,
                        seed: cfg.seed,
                        ..ShootingConfig::default()
                    },
                    task.clone(),
                )?),
                _ => Box::new(Mac::for_model(
                    MacConfig {
                        population: cfg.population,
                        horizon: cfg.horizon,
                        elites: (cfg.population / 16).max(1),
                        similarity: cfg.similarity,
                        reward_weight: cfg.reward_weight,
                        seed: cfg.seed,
                        ..MacConfig::default()
                    },
                    task.clone(),
                    reference.clone(),
                    &enn,
                    reference_task,
                )?),
            };
            let mut env = pendulum_env(task.clone(), &mt.params)?;
            let obs = env.reset(Some(cfg.seed))?;
            let mut agent = Agent::new(&enn, planner.as_mut());
            let records = agent.run(&mut env, obs, 100, |_| {})?;
            rows.push((
                mt.name.clone(),
                method,
                records.iter().map(|r| r.reward).sum(),
            ));
        }
    }
    Ok(Report { rows })
}

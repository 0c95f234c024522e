//! REPTILE (Nichol et al.) over per-task datasets, paper Alg. 1: for each iteration one task,
//! `k` SGD steps from `(θ, h_i)`, then `θ ← θ + α(φ − θ)` (the embedding row `h_i` moves the same
//! way, since only row `i` received gradients).

use candle_core::Tensor;
use rand::Rng;
use rand::SeedableRng;
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

use crate::data::Dataset;
use crate::model::{ModelError, NeuralModel};
use crate::nn::SgdMomentum;

/// How the task of each iteration is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskOrder {
    /// Iteration `t` trains task `t mod n` (the released code).
    #[default]
    RoundRobin,
    /// A uniformly drawn task.
    Random,
}

/// REPTILE meta-training settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReptileConfig {
    /// Meta-iterations. Default 1000 (the paper: 100 000).
    pub iterations: usize,
    /// `k`: inner SGD steps per iteration. Default 20.
    pub inner_steps: usize,
    /// `β`: inner learning rate. Default 0.003.
    pub inner_lr: f64,
    /// Inner SGD momentum. Default 0.9.
    pub momentum: f64,
    /// Inner minibatch size. Default 32.
    pub batch_size: usize,
    /// `α` at the first iteration; it decays linearly to `final_outer_lr`. Default 0.5.
    pub outer_lr: f64,
    /// `α` at the last iteration. Default 0.
    pub final_outer_lr: f64,
    /// Task order. Default round robin.
    pub task_order: TaskOrder,
    /// Seed of minibatch and task sampling. Default 0.
    pub seed: u64,
}

impl Default for ReptileConfig {
    fn default() -> Self {
        Self {
            iterations: 1000,
            inner_steps: 20,
            inner_lr: 0.003,
            momentum: 0.9,
            batch_size: 32,
            outer_lr: 0.5,
            final_outer_lr: 0.0,
            task_order: TaskOrder::RoundRobin,
            seed: 0,
        }
    }
}

impl ReptileConfig {
    /// `α` at iteration `t` (linear decay).
    pub fn outer_lr_at(&self, t: usize) -> f64 {
        let frac = if self.iterations > 1 {
            t as f64 / (self.iterations - 1) as f64
        } else {
            0.0
        };
        self.outer_lr + (self.final_outer_lr - self.outer_lr) * frac
    }
}

/// Progress of meta-training, reported after every iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Iterations done (1-based).
    pub iteration: usize,
    /// Total iterations.
    pub iterations: usize,
    /// Task trained in this iteration.
    pub task: usize,
    /// Mean inner-loop loss of this iteration.
    pub loss: f32,
}

/// Meta-trains `model` on `data[i]` = transitions of training task `i`, iterations
/// `start..cfg.iterations` (pass `start > 0` to resume a checkpoint: sampling depends only on
/// the seed and the iteration index, so a resumed run equals an uninterrupted one).
///
/// The normaliser is fitted on all data first if it has seen none. Returns the mean inner loss
/// of every iteration run. `progress` may return `false` to stop early (the model then holds the
/// result of the last finished iteration).
pub fn reptile_train(
    model: &mut NeuralModel,
    data: &[Dataset],
    cfg: &ReptileConfig,
    start: usize,
    mut progress: impl FnMut(&NeuralModel, Progress) -> bool,
) -> Result<Vec<f32>, ModelError> {
    if data.is_empty() || data.iter().any(|d| d.is_empty()) {
        return Err(ModelError::NoData(
            "every training task needs transitions".into(),
        ));
    }
    if model.has_embeddings() && data.len() != model.n_tasks() {
        return Err(ModelError::Config(format!(
            "{} datasets for a model with {} task embeddings",
            data.len(),
            model.n_tasks()
        )));
    }
    if cfg.batch_size == 0 || cfg.inner_steps == 0 {
        return Err(ModelError::Config(
            "batch_size and inner_steps must be positive".into(),
        ));
    }
    if model.normalizer().input.count() == 0.0 {
        model.update_normalizer(data);
    }
    let prepared = data
        .iter()
        .map(|d| model.prepare(d))
        .collect::<Result<Vec<_>, _>>()?;
    let vars = model.vars();
    let mut opt = SgdMomentum::new(vars.clone(), cfg.inner_lr, cfg.momentum);
    let mut losses = Vec::with_capacity(cfg.iterations.saturating_sub(start));
    for t in start..cfg.iterations {
        let mut rng =
            StdRng::seed_from_u64(cfg.seed ^ (t as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let task = match cfg.task_order {
            TaskOrder::RoundRobin => t % data.len(),
            TaskOrder::Random => rng.random_range(0..data.len()),
        };
        let emb_task = if model.has_embeddings() { task } else { 0 };
        let p = &prepared[task];
        let theta: Vec<Tensor> = model.snapshot()?;
        opt.reset();
        let mut sum = 0.0f32;
        for _ in 0..cfg.inner_steps {
            let idx: Vec<u32> = (0..cfg.batch_size)
                .map(|_| rng.random_range(0..p.len() as u32))
                .collect();
            let idx = Tensor::from_vec(idx, cfg.batch_size, p.inputs.device())?;
            let x = p.inputs.index_select(&idx, 0)?;
            let y = p.targets.index_select(&idx, 0)?;
            let loss = model.loss(emb_task, &x, &y)?;
            sum += loss.to_scalar::<f32>()?;
            opt.backward_step(&loss)?;
        }
        let alpha = cfg.outer_lr_at(t);
        for (v, th) in vars.iter().zip(&theta) {
            // θ + α(φ − θ)
            let phi = v.as_tensor();
            v.set(&(th + ((phi - th)? * alpha)?)?)?;
        }
        let loss = sum / cfg.inner_steps as f32;
        losses.push(loss);
        let keep_going = progress(
            model,
            Progress {
                iteration: t + 1,
                iterations: cfg.iterations,
                task,
                loss,
            },
        );
        if !keep_going {
            break;
        }
    }
    Ok(losses)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outer_lr_decays_linearly() {
        let cfg = ReptileConfig {
            iterations: 11,
            outer_lr: 1.0,
            final_outer_lr: 0.0,
            ..ReptileConfig::default()
        };
        assert!((cfg.outer_lr_at(0) - 1.0).abs() < 1e-12);
        assert!((cfg.outer_lr_at(5) - 0.5).abs() < 1e-12);
        assert!(cfg.outer_lr_at(10).abs() < 1e-12);
    }
}

//! What the toy learning tests share: random-action datasets on the toy physics, the small ENN
//! and REPTILE settings, a meta-trained small ENN, and the cosine similarity of two vectors.

use std::sync::Arc;

use crate::env::EnvError;
use crate::task::{Task, TaskFamily};

use super::toy_env;

/// Random-action datasets, one per training task of `family`, collected on the toy physics
/// (`rollouts` × `len` steps each, seeded by `seed` and the task index).
pub fn toy_datasets(
    task: Arc<dyn Task>,
    family: &TaskFamily,
    rollouts: usize,
    len: usize,
    seed: u64,
) -> Result<Vec<crate::data::Dataset>, EnvError> {
    family
        .train
        .iter()
        .enumerate()
        .map(|(i, mt)| {
            let mut env = toy_env(task.clone(), &mt.params)?;
            let cfg = crate::data::CollectConfig {
                rollouts,
                rollout_len: len,
                seed: seed.wrapping_add(i as u64 * 7919),
                ..crate::data::CollectConfig::default()
            };
            crate::data::collect_random(&mut env, &cfg, |_, _| {})
        })
        .collect()
}

/// The small ENN the learning tests (toy and pendulum) share: 2 × 64 hidden units, a 4-dimensional embedding,
/// adaptation over a 16-transition window with `adapt_steps` Adam steps at 1e-3.
pub fn small_enn_config(adapt_steps: usize) -> crate::model::ModelConfig {
    crate::model::ModelConfig {
        hidden: vec![64, 64],
        embedding_dim: 4,
        seed: 5,
        adapt: crate::model::AdaptConfig {
            window: 16,
            steps: adapt_steps,
            lr: 1e-3,
            ..crate::model::AdaptConfig::default()
        },
        ..crate::model::ModelConfig::default()
    }
}

/// The REPTILE settings the toy learning tests share (10 inner SGD steps at 0.01, outer step
/// 0.5, seed 2), with `iterations` meta-iterations.
pub fn small_reptile_config(iterations: usize) -> crate::meta::ReptileConfig {
    crate::meta::ReptileConfig {
        iterations,
        inner_steps: 10,
        inner_lr: 0.01,
        outer_lr: 0.5,
        seed: 2,
        ..crate::meta::ReptileConfig::default()
    }
}

/// An ENN ([`small_enn_config`]) meta-trained with [`small_reptile_config`] on `data`, one dataset
/// per training task of a family over a task with `state_dim` / `action_dim`.
///
/// # Panics
/// If the model cannot be built or training fails (a test helper).
pub fn trained_small_enn(
    (state_dim, action_dim): (usize, usize),
    data: &[crate::data::Dataset],
    adapt_steps: usize,
    iterations: usize,
) -> crate::model::NeuralModel {
    let cfg = small_enn_config(adapt_steps);
    let mut model =
        crate::model::NeuralModel::new(state_dim, action_dim, data.len(), cfg).expect("toy ENN");
    crate::meta::reptile_train(
        &mut model,
        data,
        &small_reptile_config(iterations),
        0,
        |_, _| true,
    )
    .expect("toy REPTILE training");
    model
}

/// Cosine similarity of two vectors (1 when either is zero).
pub fn cosine(a: &[f64], b: &[f64]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na: f64 = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    let nb: f64 = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    if na * nb > 1e-12 {
        dot / (na * nb)
    } else {
        1.0
    }
}

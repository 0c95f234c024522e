//! Online adaptation (paper Alg. 2, FAMLE): the window of recent transitions, the most likely
//! training embedding, then gradient steps on both the weights and the embedding.

use std::collections::VecDeque;
use std::sync::Arc;

use candle_core::{Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use serde::{Deserialize, Serialize};

use super::{Context, ModelError, NeuralModel};
use crate::data::{Dataset, Transition};

/// How the starting embedding is chosen from the training embeddings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum EmbeddingSelection {
    /// The embedding with the highest window log-likelihood (lowest mean squared normalised
    /// error), paper eq. 13.
    Argmax,
    /// The softmax-weighted mean `Σ_i w_i h_i` with `w ∝ exp(−temperature · L_i)`, `L_i` the
    /// window loss of embedding `i` (the released code's variant; large temperatures approach
    /// `Argmax`).
    Softmax {
        /// Inverse temperature β.
        temperature: f32,
    },
}

/// Online adaptation settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdaptConfig {
    /// `o`: number of most recent transitions kept. Default 16.
    pub window: usize,
    /// Choice of the starting embedding. Default `Argmax`.
    pub selection: EmbeddingSelection,
    /// `g`: Adam steps on the window from `θ*` every control step (0 = embedding choice only).
    /// Default 10.
    pub steps: usize,
    /// Adam learning rate. Default 1e-3.
    pub lr: f64,
    /// Whether the network weights are adapted. Default true.
    pub adapt_weights: bool,
    /// Whether the embedding is adapted. Default true.
    pub adapt_embedding: bool,
    /// Training task whose embedding is used while the window is empty. Default 0.
    pub default_task: usize,
}

impl Default for AdaptConfig {
    fn default() -> Self {
        Self {
            window: 16,
            selection: EmbeddingSelection::Argmax,
            steps: 10,
            lr: 1e-3,
            adapt_weights: true,
            adapt_embedding: true,
            default_task: 0,
        }
    }
}

/// The `o` most recent transitions.
#[derive(Debug, Clone, Default)]
pub struct Window {
    capacity: usize,
    items: VecDeque<Transition>,
}

impl Window {
    /// An empty window keeping at most `capacity` transitions.
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(1),
            items: VecDeque::new(),
        }
    }

    /// Adds a transition, dropping the oldest beyond capacity.
    pub fn push(&mut self, state: &[f64], action: &[f64], next_state: &[f64]) {
        let f = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
        self.items.push_back(Transition {
            state: f(state),
            action: f(action),
            next_state: f(next_state),
        });
        while self.items.len() > self.capacity {
            self.items.pop_front();
        }
    }

    /// Forgets everything (a new task).
    pub fn clear(&mut self) {
        self.items.clear();
    }

    /// Number of transitions held.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Whether the window is empty.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// The transitions as a dataset.
    pub fn to_dataset(&self, state_dim: usize, action_dim: usize) -> Dataset {
        let mut d = Dataset::new(state_dim, action_dim);
        for t in &self.items {
            d.push_transition(t);
        }
        d
    }
}

fn check_window(model: &NeuralModel, window: &Window) -> Result<(), ModelError> {
    let (sd, ad) = (
        super::DynamicsModel::state_dim(model),
        super::DynamicsModel::action_dim(model),
    );
    for t in &window.items {
        if t.state.len() != sd || t.next_state.len() != sd || t.action.len() != ad {
            return Err(ModelError::Shape {
                what: "window transition",
                expected: sd,
                got: t.state.len(),
            });
        }
        if t.state
            .iter()
            .chain(&t.action)
            .chain(&t.next_state)
            .any(|v| !v.is_finite())
        {
            return Err(ModelError::NonFinite("window transition"));
        }
    }
    Ok(())
}

/// Picks the starting embedding from the window losses.
fn select(losses: &[f32], embeddings: &[Vec<f32>], how: EmbeddingSelection) -> (usize, Vec<f32>) {
    let best = losses
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, _)| i)
        .unwrap_or(0);
    match how {
        EmbeddingSelection::Argmax => (best, embeddings[best].clone()),
        EmbeddingSelection::Softmax { temperature } => {
            let lmin = losses[best];
            let w: Vec<f32> = losses
                .iter()
                .map(|l| (-(l - lmin) * temperature).exp())
                .collect();
            let z: f32 = w.iter().sum();
            let mut h = vec![0.0; embeddings[0].len()];
            for (wi, e) in w.iter().zip(embeddings) {
                for (hk, ek) in h.iter_mut().zip(e) {
                    *hk += wi / z * ek;
                }
            }
            (best, h)
        }
    }
}

/// FAMLE adaptation of `model` (`θ*`, `H*`) to `window`: returns the frozen `φ_test, h_test`.
pub(super) fn adapt(model: &NeuralModel, window: &Window) -> Result<Context, ModelError> {
    check_window(model, window)?;
    let cfg = &model.config().adapt;
    let embeddings = model.embeddings()?;
    if window.is_empty() {
        let task = cfg.default_task.min(model.n_tasks().saturating_sub(1));
        return model.task_context(task);
    }
    let (sd, ad) = (
        super::DynamicsModel::state_dim(model),
        super::DynamicsModel::action_dim(model),
    );
    let prepared = model.prepare(&window.to_dataset(sd, ad))?;
    let (likely, h0) = if model.has_embeddings() {
        let losses = model.embedding_losses(&prepared)?;
        let (i, h) = select(&losses, &embeddings, cfg.selection);
        (Some(i), Some(h))
    } else {
        (None, None)
    };
    let h_tensor = match &h0 {
        Some(h) => Some(Tensor::from_slice(h, h.len(), &candle_core::Device::Cpu)?),
        None => None,
    };
    let loss_before = model
        .forward(&prepared.inputs, h_tensor.as_ref())
        .and_then(|p| Ok(candle_nn::loss::mse(&p, &prepared.targets)?))?
        .to_scalar::<f32>()?;

    let train_weights = cfg.adapt_weights && cfg.steps > 0;
    let train_h = cfg.adapt_embedding && cfg.steps > 0 && h_tensor.is_some();
    if !train_weights && !train_h {
        return Ok(Context {
            net: Some(Arc::new(model.freeze(h0.as_deref())?)),
            embedding: h0,
            likely_task: likely,
            loss_before: Some(loss_before),
            loss_after: Some(loss_before),
        });
    }
    // φ starts from θ* (a copy: θ* itself stays untouched for the next control step).
    let phi = if train_weights {
        model.deep_clone()?
    } else {
        model.clone()
    };
    let h_var = match &h_tensor {
        Some(h) => Some(Var::from_tensor(&h.copy()?)?),
        None => None,
    };
    let mut params: Vec<Var> = Vec::new();
    if train_weights {
        params.extend(phi.net().vars());
    }
    if train_h {
        params.extend(h_var.clone());
    }
    let mut opt = AdamW::new(
        params,
        ParamsAdamW {
            lr: cfg.lr,
            weight_decay: 0.0,
            ..ParamsAdamW::default()
        },
    )?;
    let mut loss_after = loss_before;
    for step in 0..=cfg.steps {
        let h = h_var.as_ref().map(|v| v.as_tensor());
        let pred = phi.forward(&prepared.inputs, h)?;
        let loss = candle_nn::loss::mse(&pred, &prepared.targets)?;
        loss_after = loss.to_scalar::<f32>()?;
        if step == cfg.steps {
            break;
        }
        opt.backward_step(&loss)?;
    }
    let h_test = match &h_var {
        Some(v) => Some(v.as_tensor().to_vec1::<f32>()?),
        None => None,
    };
    Ok(Context {
        net: Some(Arc::new(phi.freeze(h_test.as_deref())?)),
        embedding: h_test,
        likely_task: likely,
        loss_before: Some(loss_before),
        loss_after: Some(loss_after),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_keeps_the_most_recent() {
        let mut w = Window::new(2);
        for i in 0..5 {
            let x = i as f64;
            w.push(&[x], &[0.0], &[x + 1.0]);
        }
        assert_eq!(w.len(), 2);
        let d = w.to_dataset(1, 1);
        assert_eq!(d.states, vec![3.0, 4.0]);
    }

    #[test]
    fn softmax_selection_weights_embeddings() {
        let e = vec![vec![1.0, 0.0], vec![0.0, 1.0]];
        let (i, h) = select(&[0.1, 5.0], &e, EmbeddingSelection::Argmax);
        assert_eq!((i, h), (0, vec![1.0, 0.0]));
        let (_, h) = select(
            &[1.0, 1.0],
            &e,
            EmbeddingSelection::Softmax { temperature: 2.0 },
        );
        assert!((h[0] - 0.5).abs() < 1e-6 && (h[1] - 0.5).abs() < 1e-6);
        let (_, h) = select(
            &[0.0, 10.0],
            &e,
            EmbeddingSelection::Softmax { temperature: 100.0 },
        );
        assert!(h[0] > 0.999);
    }
}

//! Online adaptation (paper Alg. 2, FAMLE): the window of recent transitions, the most likely
//! training embedding, then gradient steps on both the weights and the embedding.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::sync::Arc;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use super::{Context, FrozenNet, ModelError, NeuralModel};
use crate::data::{Dataset, Transition};
use crate::nn::{Adam, Grads, Mlp, Tape};

/// How the starting embedding is chosen from the training embeddings.
///
/// Whatever the rule, adaptation starts from *one* training embedding, and
/// [`Context::likely_task`] names the one actually used. No weighted mean of embeddings is ever
/// formed: with window losses within a few tenths of each other such a mean sits near the
/// average of all embeddings and names no task.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum EmbeddingSelection {
    /// The embedding with the highest window log-likelihood (lowest mean squared normalised
    /// error), paper eq. 13.
    Argmax,
    /// The released code's rule: likelihoods `w_i ∝ exp(−temperature · L_i)` of the window
    /// losses `L_i` (a softmax), then their argmax — the same embedding as `Argmax`, since the
    /// softmax is monotone — or, with `sample`, one embedding drawn from them (its
    /// `sample_model` flag, false in every stored configuration of the authors).
    Softmax {
        /// Inverse temperature β.
        temperature: f32,
        /// Draw the embedding from the softmax instead of taking its argmax. Default false.
        #[serde(default)]
        sample: bool,
        /// Seed of the draw. The draw is a function of the seed and the window losses, so
        /// episodes adapted in parallel stay reproducible. Default 0.
        #[serde(default)]
        seed: u64,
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
    /// Re-fit the normaliser (input and delta means and deviations) to the window at every
    /// control step before adapting, as the authors' released code does (its fine-tuning
    /// recomputes the statistics from the data it is given). An experiment switch for issue
    /// 11's hypothesis; the paper does not describe it. Default false.
    pub refit_normalizer: bool,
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
            refit_normalizer: false,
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

/// Picks the starting embedding from the window losses: its index and a copy of it.
fn select(losses: &[f32], embeddings: &[Vec<f32>], how: EmbeddingSelection) -> (usize, Vec<f32>) {
    // A NaN loss (a diverged prediction) never wins.
    let key = |l: f32| if l.is_nan() { f32::INFINITY } else { l };
    let best = losses
        .iter()
        .enumerate()
        .min_by(|a, b| key(*a.1).total_cmp(&key(*b.1)))
        .map(|(i, _)| i)
        .unwrap_or(0);
    let chosen = match how {
        EmbeddingSelection::Softmax {
            temperature,
            sample: true,
            seed,
        } => {
            let lmin = key(losses[best]);
            let w: Vec<f64> = losses
                .iter()
                .map(|&l| f64::from(-(key(l) - lmin) * temperature).exp())
                .collect();
            // The draw's generator is seeded from the seed and the losses' bits: reproducible for
            // a given window without state shared between parallel episodes.
            let mut h = seed ^ 0x9e37_79b9_7f4a_7c15;
            for l in losses {
                h = (h ^ u64::from(l.to_bits())).wrapping_mul(0x1000_0000_01b3);
            }
            let u: f64 = StdRng::seed_from_u64(h).random::<f64>() * w.iter().sum::<f64>();
            let mut acc = 0.0;
            w.iter()
                .position(|wi| {
                    acc += wi;
                    u < acc
                })
                .unwrap_or(best)
        }
        EmbeddingSelection::Argmax | EmbeddingSelection::Softmax { .. } => best,
    };
    (chosen, embeddings[chosen].clone())
}

/// Buffers of the adaptation, kept per thread so that a control step allocates nothing once
/// warm (episodes may adapt on several threads at once).
#[derive(Default)]
struct Work {
    phi: Option<Mlp>,
    tape: Tape,
    grad: Vec<f32>,
    dout: Vec<f32>,
    grad_h: Vec<f32>,
    adam_w: Option<Adam>,
    adam_h: Option<Adam>,
    /// The frozen network of the last control step, shared with its context: once that
    /// context is dropped this is its only owner and the next step refills it in place.
    frozen: Option<Arc<FrozenNet>>,
}

thread_local! {
    static WORK: RefCell<Work> = RefCell::new(Work::default());
}

/// `model` frozen with weights `net` and embedding `h`, into the network `slot` holds when no
/// context still uses it (else into a new one, which `slot` keeps from then on).
fn frozen(
    model: &NeuralModel,
    net: &Mlp,
    h: Option<&[f32]>,
    slot: &mut Option<Arc<FrozenNet>>,
) -> Result<Arc<FrozenNet>, ModelError> {
    let (sd, ad) = (
        super::DynamicsModel::state_dim(model),
        super::DynamicsModel::action_dim(model),
    );
    let reusable = slot
        .as_mut()
        .and_then(Arc::get_mut)
        .filter(|f| f.has_shape(sd, ad, net.activation(), &model.frozen_widths()));
    match reusable {
        Some(f) => model.freeze_into(net, h, f)?,
        None => *slot = Some(Arc::new(model.freeze_with(net, h)?)),
    }
    Ok(slot.clone().expect("filled above"))
}

/// `slot` holding an optimiser for `n` parameters with learning rate `lr` and fresh moments.
fn fresh_adam(slot: &mut Option<Adam>, n: usize, lr: f64) -> &mut Adam {
    if slot.as_ref().is_none_or(|a| a.len() != n) {
        *slot = Some(Adam::new(n, lr));
    }
    let adam = slot.get_or_insert_with(|| Adam::new(n, lr));
    adam.reset();
    adam.lr = lr;
    adam
}

/// FAMLE adaptation of `model` (`θ*`, `H*`) to `window`: returns the frozen `φ_test, h_test`.
pub(super) fn adapt(model: &NeuralModel, window: &Window) -> Result<Context, ModelError> {
    check_window(model, window)?;
    let cfg = &model.config().adapt;
    if window.is_empty() {
        let task = cfg.default_task.min(model.n_tasks().saturating_sub(1));
        return model.task_context(task);
    }
    let (sd, ad) = (
        super::DynamicsModel::state_dim(model),
        super::DynamicsModel::action_dim(model),
    );
    let data = window.to_dataset(sd, ad);
    if cfg.refit_normalizer {
        // A copy with the window's statistics (a few MB per control step: an experiment).
        let mut local = model.clone();
        local.refit_normalizer(&data);
        return adapt_prepared(&local, &local.prepare(&data));
    }
    adapt_prepared(model, &model.prepare(&data))
}

/// [`adapt`] once the window is checked, non-empty and normalised.
fn adapt_prepared(model: &NeuralModel, prepared: &super::Prepared) -> Result<Context, ModelError> {
    let cfg = &model.config().adapt;
    let (likely, h0) = if model.has_embeddings() {
        let losses = model.embedding_losses(prepared);
        let (i, h) = select(&losses, &model.embeddings(), cfg.selection);
        (Some(i), Some(h))
    } else {
        (None, None)
    };
    let train_weights = cfg.adapt_weights && cfg.steps > 0;
    let train_h = cfg.adapt_embedding && cfg.steps > 0 && h0.is_some();
    WORK.with(|cell| {
        let mut work = cell.borrow_mut();
        let Work {
            phi,
            tape,
            grad,
            dout,
            grad_h,
            adam_w,
            adam_h,
            frozen: slot,
        } = &mut *work;
        let mut h = h0.clone().unwrap_or_default();
        if !train_weights && !train_h {
            let loss_before = model.loss_with(tape, prepared, &h);
            return Ok(Context {
                net: Some(frozen(model, model.net(), h0.as_deref(), slot)?),
                embedding: h0,
                likely_task: likely,
                loss_before: Some(loss_before),
                loss_after: Some(loss_before),
                members: Vec::new(),
            });
        }
        // φ starts from θ*, which stays untouched for the next control step. It is not copied:
        // the first step's passes read θ* and its Adam step writes φ from it (`step_from`).
        let theta = model.net();
        let phi = match phi {
            Some(p) if p.sizes() == theta.sizes() && p.activation() == theta.activation() => p,
            _ => phi.insert(theta.clone()),
        };
        let n = phi.n_params();
        grad.resize(n, 0.0);
        dout.resize(prepared.rows * theta.output_dim(), 0.0);
        grad_h.resize(h.len(), 0.0);
        let adam_w = fresh_adam(adam_w, n, cfg.lr);
        let adam_h = fresh_adam(adam_h, h.len(), cfg.lr);
        // The first forward pass (φ = θ*) gives the loss before adaptation.
        let (mut loss_before, mut loss_after) = (f32::NAN, f32::NAN);
        for step in 0..=cfg.steps {
            let net: &Mlp = if step == 0 || !train_weights {
                theta
            } else {
                phi
            };
            let pred = tape.forward(net, &prepared.inputs, prepared.rows, &h);
            loss_after = model.loss_of(pred, &prepared.targets, Some(&mut dout[..]));
            if step == 0 {
                loss_before = loss_after;
            }
            if step == cfg.steps {
                break;
            }
            tape.backward(
                net,
                &prepared.inputs,
                &h,
                dout,
                Grads {
                    params: train_weights.then_some(&mut grad[..]),
                    tail: train_h.then_some(&mut grad_h[..]),
                    input: None,
                    keep: 0.0,
                },
            );
            if train_weights && step == 0 {
                adam_w.step_from(theta.params(), phi.params_mut(), grad);
            } else if train_weights {
                adam_w.step(phi.params_mut(), grad);
            }
            if train_h {
                adam_h.step(&mut h, grad_h);
            }
        }
        let h_test = h0.is_some().then_some(h);
        let adapted: &Mlp = if train_weights { phi } else { theta };
        Ok(Context {
            net: Some(frozen(model, adapted, h_test.as_deref(), slot)?),
            embedding: h_test,
            likely_task: likely,
            loss_before: Some(loss_before),
            loss_after: Some(loss_after),
            members: Vec::new(),
        })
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
    fn softmax_selection_is_the_argmax_unless_it_samples() {
        let e = vec![vec![1.0, 0.0], vec![0.0, 1.0], vec![0.5, 0.5]];
        let argmax = EmbeddingSelection::Argmax;
        assert_eq!(select(&[0.3, 0.1, 0.2], &e, argmax), (1, vec![0.0, 1.0]));
        // Losses within a few tenths: the released code still takes one embedding, never a mean.
        let softmax = EmbeddingSelection::Softmax {
            temperature: 0.9,
            sample: false,
            seed: 0,
        };
        assert_eq!(select(&[0.3, 0.1, 0.2], &e, softmax), (1, vec![0.0, 1.0]));
        // A NaN loss never wins.
        assert_eq!(select(&[f32::NAN, 0.5, 0.2], &e, argmax).0, 2);
    }

    #[test]
    fn sampled_selection_follows_the_softmax_and_is_seeded() {
        let e = vec![vec![1.0], vec![2.0]];
        let how = |seed| EmbeddingSelection::Softmax {
            temperature: 1.0,
            sample: true,
            seed,
        };
        // w ∝ (1, e^-1): embedding 0 with probability 1 / (1 + e^-1) ≈ 0.731.
        let mut zeros = 0;
        for k in 0..2000u32 {
            let losses = [0.0, 1.0 + k as f32 * 1e-6]; // a different window each time
            let (i, h) = select(&losses, &e, how(7));
            assert_eq!(h, e[i]);
            assert_eq!(select(&losses, &e, how(7)).0, i, "same seed, same draw");
            zeros += usize::from(i == 0);
        }
        let p = zeros as f64 / 2000.0;
        assert!((p - 0.731).abs() < 0.04, "embedding 0 drawn with rate {p}");
        let differ = (0..64u32)
            .filter(|&k| {
                let losses = [0.0, 1.0 + k as f32 * 1e-6];
                select(&losses, &e, how(1)).0 != select(&losses, &e, how(2)).0
            })
            .count();
        assert!(differ > 0, "the seed changes the draws");
    }
}

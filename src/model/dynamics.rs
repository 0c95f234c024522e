//! [`NeuralModel`]: the MLP (RMPC) and the Embedding Neural Network (ENN, FAMLE) dynamics model.

use rand::SeedableRng;
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

use super::adapt::AdaptConfig;
use super::frozen::NoiseHead;
use super::{Context, DynamicsModel, FrozenNet, ModelError, Normalizer, Window, check_batch};
use crate::data::Dataset;
use crate::nn::{Activation, LogVarBounds, Mlp, Tape, gaussian_nll, mse_grad, uniform};

mod file;

/// Architecture and adaptation settings of a [`NeuralModel`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelConfig {
    /// Hidden layer widths. Default `[512, 512, 512]` (the paper's 3 × 512).
    pub hidden: Vec<usize>,
    /// Hidden nonlinearity. Default relu.
    pub activation: Activation,
    /// Embedding size d; 0 gives a plain MLP (the RMPC model). Default 8.
    pub embedding_dim: usize,
    /// Seed of the weight and embedding initialisation. Default 0.
    pub seed: u64,
    /// Indices of state components the network does not see (their normalised input is held
    /// at 0), though their deltas are still predicted. For unbounded coordinates such as
    /// HalfCheetah's `rootx`: random-action data covers a few metres, a running robot leaves
    /// that range within seconds and would feed the network inputs it never saw, while the
    /// dynamics do not depend on them. Default none.
    pub ignored_inputs: Vec<usize>,
    /// A Gaussian head (PETS): the network predicts a mean and a log-variance per delta
    /// component and trains on the Gaussian negative log-likelihood, the log-variance
    /// soft-bounded ([`LogVarBounds::PETS`], fixed, not learned as in PETS). Planning uses the
    /// mean (the frozen network keeps only the mean columns: no extra cost per row), or draws
    /// around it after [`NeuralModel::set_sampling`] (the log-variance columns then frozen
    /// too); [`NeuralModel::aleatoric_std`] gives the predicted noise. Default false (the paper's
    /// mean-squared-error regression).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub gaussian: bool,
    /// β of the β-NLL a Gaussian head trains on ([`gaussian_nll`]), in `[0, 1]`: each output's
    /// gradient weighted by `σ^(2β)`. 0, the default, is PETS's plain likelihood, whose
    /// gradients grow as `1/σ²` and diverged under REPTILE's SGD at the presets' rates; 1 trains
    /// the mean as the squared error does and the variance to the same fixed point. The loss
    /// reported and used to choose embeddings is the plain NLL either way.
    #[serde(skip_serializing_if = "is_zero")]
    pub nll_beta: f64,
    /// Online adaptation (FAMLE) settings.
    pub adapt: AdaptConfig,
}

/// Whether a float setting is at its default 0 (kept out of saved configurations, so older
/// files and stage keys stay as they were).
fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            hidden: vec![512, 512, 512],
            activation: Activation::Relu,
            embedding_dim: 8,
            seed: 0,
            ignored_inputs: Vec::new(),
            gaussian: false,
            nll_beta: 0.0,
            adapt: AdaptConfig::default(),
        }
    }
}

/// Transitions normalised for training: inputs `(s, a)` and delta targets, row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Prepared {
    /// `rows × (state_dim + action_dim)` normalised inputs.
    pub inputs: Vec<f32>,
    /// `rows × state_dim` normalised delta targets.
    pub targets: Vec<f32>,
    /// Number of rows.
    pub rows: usize,
}

impl Prepared {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// Whether there is no row.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// Copies rows `idx` into `inputs` and `targets` (a minibatch).
    pub fn gather(&self, idx: &[usize], inputs: &mut [f32], targets: &mut [f32]) {
        let din = self.inputs.len() / self.rows.max(1);
        let dout = self.targets.len() / self.rows.max(1);
        for (k, &i) in idx.iter().enumerate() {
            inputs[k * din..(k + 1) * din].copy_from_slice(&self.inputs[i * din..(i + 1) * din]);
            targets[k * dout..(k + 1) * dout]
                .copy_from_slice(&self.targets[i * dout..(i + 1) * dout]);
        }
    }
}

/// An MLP dynamics model, with one learnable embedding per meta-training task when
/// `embedding_dim > 0` (the ENN). It predicts the normalised state delta.
#[derive(Debug, Clone)]
pub struct NeuralModel {
    config: ModelConfig,
    state_dim: usize,
    action_dim: usize,
    n_tasks: usize,
    net: Mlp,
    /// `n_tasks × embedding_dim`, row-major (ENN only).
    embeddings: Option<Vec<f32>>,
    normalizer: Normalizer,
    /// Seed of the draws from the Gaussian head when predictions sample it (a planning
    /// choice, not saved with the model).
    sample_seed: Option<u64>,
}

impl NeuralModel {
    /// A freshly initialised model for `n_tasks` meta-training tasks.
    pub fn new(
        state_dim: usize,
        action_dim: usize,
        n_tasks: usize,
        config: ModelConfig,
    ) -> Result<Self, ModelError> {
        if state_dim == 0 || action_dim == 0 {
            return Err(ModelError::Config(
                "state and action dimensions must be positive".into(),
            ));
        }
        if config.embedding_dim > 0 && n_tasks == 0 {
            return Err(ModelError::Config(
                "an ENN needs at least one training task".into(),
            ));
        }
        if config.hidden.contains(&0) {
            return Err(ModelError::Config(
                "hidden layer widths must be positive".into(),
            ));
        }
        if let Some(&i) = config.ignored_inputs.iter().find(|&&i| i >= state_dim) {
            return Err(ModelError::Config(format!(
                "ignored input {i} is not a state component (state has {state_dim})"
            )));
        }
        if !(0.0..=1.0).contains(&config.nll_beta) {
            return Err(ModelError::Config(format!(
                "nll_beta {} is outside [0, 1]",
                config.nll_beta
            )));
        }
        if config.nll_beta != 0.0 && !config.gaussian {
            return Err(ModelError::Config(
                "nll_beta weighs a Gaussian head's likelihood: it needs gaussian = true".into(),
            ));
        }
        let mut rng = StdRng::seed_from_u64(config.seed);
        let mut sizes = vec![state_dim + action_dim + config.embedding_dim];
        sizes.extend(&config.hidden);
        sizes.push(if config.gaussian {
            2 * state_dim
        } else {
            state_dim
        });
        let net = Mlp::new(&sizes, config.activation, &mut rng)
            .map_err(|e| ModelError::Config(e.to_string()))?;
        let embeddings = (config.embedding_dim > 0)
            .then(|| uniform(&mut rng, n_tasks * config.embedding_dim, 0.1));
        Ok(Self {
            state_dim,
            action_dim,
            n_tasks,
            net,
            embeddings,
            normalizer: Normalizer::new(state_dim, action_dim)
                .with_ignored(config.ignored_inputs.clone()),
            sample_seed: None,
            config,
        })
    }

    /// Makes the networks this model freezes (its contexts' and [`NeuralModel::task_context`]'s)
    /// predict draws `s + Δ + σ·ε` from its Gaussian head, seeded by `seed`, instead of the
    /// mean (PETS's trajectory sampling); `None` goes back to the mean. A model without a
    /// Gaussian head ([`ModelConfig::gaussian`]) refuses `Some`.
    pub fn set_sampling(&mut self, seed: Option<u64>) -> Result<(), ModelError> {
        if seed.is_some() && !self.config.gaussian {
            return Err(ModelError::Config(
                "sampling next states needs a Gaussian head (model.gaussian = true)".into(),
            ));
        }
        self.sample_seed = seed;
        Ok(())
    }

    /// The seed of the draws when predictions sample the Gaussian head
    /// ([`NeuralModel::set_sampling`]).
    pub fn sampling(&self) -> Option<u64> {
        self.sample_seed
    }

    /// The configuration.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// Mutable adaptation settings (they may differ between meta-training and meta-testing).
    pub fn adapt_config_mut(&mut self) -> &mut AdaptConfig {
        &mut self.config.adapt
    }

    /// Number of meta-training tasks (embeddings).
    pub fn n_tasks(&self) -> usize {
        self.n_tasks
    }

    /// Whether this is an ENN (has embeddings).
    pub fn has_embeddings(&self) -> bool {
        self.embeddings.is_some()
    }

    /// The normaliser.
    pub fn normalizer(&self) -> &Normalizer {
        &self.normalizer
    }

    /// Mean and standard deviation of the state part of the model input.
    pub fn state_stats(&self) -> (Vec<f32>, Vec<f32>) {
        let sd = self.state_dim;
        let m = self.normalizer.input.mean();
        let s = self.normalizer.input.std(self.normalizer.min_std);
        (m[..sd].to_vec(), s[..sd].to_vec())
    }

    /// Mean and standard deviation of the state delta.
    pub fn delta_stats(&self) -> (Vec<f32>, Vec<f32>) {
        (
            self.normalizer.delta.mean(),
            self.normalizer.delta.std(self.normalizer.min_std),
        )
    }

    /// Adds datasets to the normaliser's running statistics.
    pub fn update_normalizer(&mut self, data: &[Dataset]) {
        for d in data {
            self.normalizer
                .update(&d.states, &d.actions, &d.next_states);
        }
    }

    /// Replaces the normaliser's statistics by those of `data` alone (same floor and ignored
    /// inputs): the released code's per-step re-fit, see [`super::AdaptConfig::refit_normalizer`].
    pub fn refit_normalizer(&mut self, data: &Dataset) {
        let (sd, ad) = (self.state_dim, self.action_dim);
        let old = &self.normalizer;
        let mut fresh = Normalizer::new(sd, ad).with_ignored(old.ignored.clone());
        fresh.min_std = old.min_std;
        fresh.update(&data.states, &data.actions, &data.next_states);
        self.normalizer = fresh;
    }

    /// The network (input `[s, a, h]` normalised, output the normalised delta).
    pub fn net(&self) -> &Mlp {
        &self.net
    }

    /// The network, writable (REPTILE and adaptation train it in place).
    pub fn net_mut(&mut self) -> &mut Mlp {
        &mut self.net
    }

    /// Embedding size d (0 for a plain MLP).
    pub fn embedding_dim(&self) -> usize {
        if self.embeddings.is_some() {
            self.config.embedding_dim
        } else {
            0
        }
    }

    /// The learned embeddings, one row per training task (empty for a plain MLP).
    pub fn embeddings(&self) -> Vec<Vec<f32>> {
        match &self.embeddings {
            Some(e) => e
                .chunks_exact(self.config.embedding_dim)
                .map(<[f32]>::to_vec)
                .collect(),
            None => Vec::new(),
        }
    }

    /// The embedding matrix (`n_tasks × d`, row-major; empty for a plain MLP), writable.
    pub fn embeddings_mut(&mut self) -> &mut [f32] {
        self.embeddings.as_deref_mut().unwrap_or(&mut [])
    }

    /// Embedding row of training task `task` (empty for a plain MLP).
    pub fn task_embedding(&self, task: usize) -> Result<&[f32], ModelError> {
        match &self.embeddings {
            Some(e) => {
                let d = self.config.embedding_dim;
                e.get(task * d..(task + 1) * d).ok_or_else(|| {
                    ModelError::Config(format!(
                        "task index {task} but the model has {} embeddings",
                        self.n_tasks
                    ))
                })
            }
            None => Ok(&[]),
        }
    }

    /// Normalises a dataset for training.
    pub fn prepare(&self, data: &Dataset) -> Prepared {
        Prepared {
            inputs: self.normalizer.inputs(&data.states, &data.actions),
            targets: self.normalizer.targets(&data.states, &data.next_states),
            rows: data.len(),
        }
    }

    /// The training loss of network outputs `pred` against normalised delta `targets`: the
    /// mean squared error, or with a Gaussian head its negative log-likelihood
    /// ([`gaussian_nll`]). With `grad` it receives `∂L/∂pred`.
    pub fn loss_of(&self, pred: &[f32], targets: &[f32], grad: Option<&mut [f32]>) -> f32 {
        if self.config.gaussian {
            return gaussian_nll(
                pred,
                targets,
                self.state_dim,
                grad,
                LogVarBounds::PETS,
                self.config.nll_beta as f32,
            );
        }
        match grad {
            Some(g) => mse_grad(pred, targets, g),
            None => {
                let n = pred.len().max(1) as f64;
                let se: f64 = pred
                    .iter()
                    .zip(targets)
                    .map(|(p, t)| f64::from((p - t) * (p - t)))
                    .sum();
                (se / n) as f32
            }
        }
    }

    /// The training loss ([`NeuralModel::loss_of`]) on `data` with embedding `h` (empty for a
    /// plain MLP), by the fused forward pass on `tape`.
    pub fn loss_with(&self, tape: &mut Tape, data: &Prepared, h: &[f32]) -> f32 {
        let pred = tape.forward(&self.net, &data.inputs, data.rows, h);
        self.loss_of(pred, &data.targets, None)
    }

    /// Window loss under every training embedding at once (one forward pass of
    /// `n_tasks × window` rows): entry `i` is the loss ([`NeuralModel::loss_of`]) with `h_i`,
    /// i.e. the negative log-likelihood up to constants and scale.
    pub fn embedding_losses(&self, window: &Prepared) -> Vec<f32> {
        let Some(e) = &self.embeddings else {
            return Vec::new();
        };
        let (o, k, d) = (window.rows, self.n_tasks, self.config.embedding_dim);
        let din = self.state_dim + self.action_dim;
        let mut x = Vec::with_capacity(k * o * (din + d));
        for h in e.chunks_exact(d) {
            for row in window.inputs.chunks_exact(din) {
                x.extend_from_slice(row);
                x.extend_from_slice(h);
            }
        }
        let pred = self.net.forward(&x, k * o);
        let width = self.net.output_dim();
        pred.chunks_exact(o * width)
            .map(|p| self.loss_of(p, &window.targets, None))
            .collect()
    }

    /// Predicted noise of the next state (a Gaussian head's standard deviation, in state
    /// units) for each row of `states` and `actions` under embedding `h` (ignored for a plain
    /// MLP), from the meta-trained weights (adaptation refits the mean only). `None` without a
    /// Gaussian head.
    pub fn aleatoric_std(
        &self,
        states: &[f32],
        actions: &[f32],
        h: Option<&[f32]>,
    ) -> Result<Option<Vec<f32>>, ModelError> {
        if !self.config.gaussian {
            return Ok(None);
        }
        let (sd, ad) = (self.state_dim, self.action_dim);
        if !states.len().is_multiple_of(sd) || actions.len() != states.len() / sd * ad {
            return Err(ModelError::Shape {
                what: "actions",
                expected: states.len() / sd * ad,
                got: actions.len(),
            });
        }
        let rows = states.len() / sd;
        let mut x = self.normalizer.inputs(states, actions);
        let d = self.embedding_dim();
        if d > 0 {
            let h = h.ok_or_else(|| ModelError::Context("an ENN needs an embedding".into()))?;
            if h.len() != d {
                return Err(ModelError::Shape {
                    what: "embedding",
                    expected: d,
                    got: h.len(),
                });
            }
            let din = sd + ad;
            x = x
                .chunks_exact(din)
                .flat_map(|r| r.iter().chain(h).copied())
                .collect();
        }
        let out = self.net.forward(&x, rows);
        let (_, dsig) = self.delta_stats();
        Ok(Some(
            out.chunks_exact(2 * sd)
                .flat_map(|r| {
                    r[sd..]
                        .iter()
                        .zip(&dsig)
                        .map(|(&raw, &sig)| (0.5 * LogVarBounds::PETS.apply(raw).0).exp() * sig)
                        .collect::<Vec<_>>()
                })
                .collect(),
        ))
    }

    /// The widths of the frozen network's layers (the hidden widths, then the state delta:
    /// a Gaussian head's log-variance columns are frozen apart, when sampling).
    pub(crate) fn frozen_widths(&self) -> Vec<usize> {
        let mut w = self.net.sizes()[1..].to_vec();
        if let Some(last) = w.last_mut() {
            *last = self.state_dim;
        }
        w
    }

    /// Freezes the model with embedding `h` (ignored for a plain MLP) into the planner's fused
    /// network, folding normalisation, the embedding and the residual into the weights.
    pub fn freeze(&self, h: Option<&[f32]>) -> Result<FrozenNet, ModelError> {
        self.freeze_with(&self.net, h)
    }

    /// [`NeuralModel::freeze`] with other network weights of the same shape (an adapted copy).
    pub(crate) fn freeze_with(
        &self,
        net: &Mlp,
        h: Option<&[f32]>,
    ) -> Result<FrozenNet, ModelError> {
        // The model's own widths (its last layer is a state delta, which `zeros` requires);
        // `freeze_into` refuses a `net` of another shape.
        let widths = self.frozen_widths();
        let mut out = FrozenNet::zeros(self.state_dim, self.action_dim, net.activation(), &widths);
        self.freeze_into(net, h, &mut out)?;
        Ok(out)
    }

    /// [`NeuralModel::freeze_with`] into `out`, a frozen network of the same shape, without
    /// allocating: the adaptation refills one network every control step, and a fresh 2 MB
    /// (3 × 512) costs more in page faults than the copy itself (measured 4.2 ms against
    /// 0.3 ms for a clone of the model).
    pub(crate) fn freeze_into(
        &self,
        net: &Mlp,
        h: Option<&[f32]>,
        out: &mut FrozenNet,
    ) -> Result<(), ModelError> {
        let (sd, ad) = (self.state_dim, self.action_dim);
        let din = sd + ad;
        let widths = self.frozen_widths();
        if net.sizes() != self.net.sizes() || !out.has_shape(sd, ad, net.activation(), &widths) {
            return Err(ModelError::Context("network of another shape".into()));
        }
        let h = match (&self.embeddings, h) {
            (None, _) => None,
            (Some(_), None) => {
                return Err(ModelError::Context(
                    "an ENN needs an embedding to freeze".into(),
                ));
            }
            (Some(_), Some(h)) if h.len() != self.config.embedding_dim => {
                return Err(ModelError::Shape {
                    what: "embedding",
                    expected: self.config.embedding_dim,
                    got: h.len(),
                });
            }
            (Some(_), Some(h)) => Some(h),
        };
        let last = net.n_layers() - 1;
        let (mu, inv_sigma) = (self.normalizer.input.mean(), self.normalizer.input_scale());
        let (dmu, dsig) = self.delta_stats();
        *out.noise_mut() = match self.sample_seed.filter(|_| self.config.gaussian) {
            None => None,
            Some(seed) => {
                // The log-variance columns (the last `sd` of the last layer), in normalised
                // units; a network without hidden layers reads raw inputs, folded as below.
                let (wi, bi) = (net.weight(last), net.bias(last));
                let (full, inputs) = (bi.len(), wi.len() / bi.len());
                let mut w = vec![0.0f32; if last == 0 { din } else { inputs } * sd];
                let mut b = bi[sd..].to_vec();
                for (r, row) in w.chunks_exact_mut(sd).enumerate() {
                    let scale = if last == 0 { inv_sigma[r] } else { 1.0 };
                    for (j, v) in row.iter_mut().enumerate() {
                        let raw = wi[r * full + sd + j];
                        *v = raw * scale;
                        if last == 0 {
                            b[j] -= mu[r] * scale * raw;
                        }
                    }
                }
                if last == 0 {
                    for (k, hk) in h.unwrap_or_default().iter().enumerate() {
                        for (j, bj) in b.iter_mut().enumerate() {
                            *bj += hk * wi[(din + k) * full + sd + j];
                        }
                    }
                }
                Some(NoiseHead {
                    w,
                    b,
                    scale: dsig.clone(),
                    bounds: LogVarBounds::PETS,
                    seed,
                })
            }
        };
        for (i, (w, b)) in out.params_mut().enumerate() {
            // A Gaussian head's last layer: only its mean columns (the first `sd`) are frozen.
            let (wi, bi) = (net.weight(i), net.bias(i));
            let full = bi.len();
            b.copy_from_slice(&bi[..b.len()]);
            if i == 0 {
                // First layer: inputs were (x − μ) / σ, then the embedding rows.
                // (Without hidden layers it is also the last: strided by the full width.)
                let width0 = b.len();
                for r in 0..din {
                    for j in 0..width0 {
                        let v = wi[r * full + j];
                        w[r * width0 + j] = v * inv_sigma[r];
                        b[j] -= mu[r] * inv_sigma[r] * v;
                    }
                }
                for (k, hk) in h.unwrap_or_default().iter().enumerate() {
                    for j in 0..width0 {
                        b[j] += hk * wi[(din + k) * full + j];
                    }
                }
            } else if full == b.len() {
                w.copy_from_slice(wi);
            } else {
                let kept = b.len();
                for (dst, src) in w.chunks_exact_mut(kept).zip(wi.chunks_exact(full)) {
                    dst.copy_from_slice(&src[..kept]);
                }
            }
            if i == last {
                // Last layer: outputs were (Δ − μ_Δ) / σ_Δ.
                for (idx, v) in w.iter_mut().enumerate() {
                    *v *= dsig[idx % sd];
                }
                for (j, v) in b.iter_mut().enumerate() {
                    *v = *v * dsig[j] + dmu[j];
                }
            }
        }
        Ok(())
    }

    /// The context of training task `task` without adaptation (its learned embedding, `θ*`).
    pub fn task_context(&self, task: usize) -> Result<Context, ModelError> {
        let emb = self.embeddings().get(task).cloned();
        if self.has_embeddings() && emb.is_none() {
            return Err(ModelError::Config(format!("no embedding for task {task}")));
        }
        Ok(Context {
            net: Some(std::sync::Arc::new(self.freeze(emb.as_deref())?)),
            embedding: emb,
            likely_task: Some(task),
            ..Context::default()
        })
    }
}

impl DynamicsModel for NeuralModel {
    fn state_dim(&self) -> usize {
        self.state_dim
    }

    fn adapt_window(&self) -> usize {
        self.config().adapt.window
    }

    fn action_dim(&self) -> usize {
        self.action_dim
    }

    fn predict(
        &self,
        ctx: &Context,
        states: &[f32],
        actions: &[f32],
        out: &mut [f32],
    ) -> Result<(), ModelError> {
        check_batch(self.state_dim, self.action_dim, states, actions, out)?;
        let net = ctx.net.as_ref().ok_or_else(|| {
            ModelError::Context("no frozen network: build it with adapt() or task_context()".into())
        })?;
        if net.state_dim() != self.state_dim || net.action_dim() != self.action_dim {
            return Err(ModelError::Context(
                "the context was made for another model".into(),
            ));
        }
        net.predict(states, actions, out);
        Ok(())
    }

    fn adapt(&self, window: &Window) -> Result<Context, ModelError> {
        super::adapt::adapt(self, window)
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;

    fn data() -> Dataset {
        let mut d = Dataset::new(2, 1);
        for i in 0..64 {
            let x = i as f64 / 32.0 - 1.0;
            d.push(
                &[x, 2.0 * x],
                &[(x * 3.0).sin()],
                &[x + 0.1 * (x * 3.0).sin(), 2.0 * x - 0.05],
            );
        }
        d
    }

    fn small(emb: usize) -> NeuralModel {
        let cfg = ModelConfig {
            hidden: vec![16, 16],
            embedding_dim: emb,
            seed: 3,
            ..ModelConfig::default()
        };
        let mut m = NeuralModel::new(2, 1, 3, cfg).unwrap();
        m.update_normalizer(&[data()]);
        m
    }

    /// A window of the first `n` transitions of [`data`], shifted by `shift`.
    fn window(n: usize, shift: f64) -> Window {
        let d = data();
        let mut w = Window::new(n);
        let f = |v: &[f32]| {
            v.iter()
                .map(|&x| f64::from(x) + shift)
                .collect::<Vec<f64>>()
        };
        for i in 0..n {
            let s = &d.states[2 * i..2 * i + 2];
            let s2 = &d.next_states[2 * i..2 * i + 2];
            w.push(&f(s), &f(&d.actions[i..i + 1]), &f(s2));
        }
        w
    }

    #[test]
    fn freezing_weights_of_another_shape_is_an_error() {
        let m = small(0);
        let mut rng = StdRng::seed_from_u64(0);
        // Outputs 3 wide where the model predicts 2-dimensional state deltas.
        let other = Mlp::new(&[3, 16, 16, 3], m.net().activation(), &mut rng).unwrap();
        assert!(matches!(
            m.freeze_with(&other, None),
            Err(ModelError::Context(_))
        ));
        let mut frozen = m.freeze(None).unwrap();
        assert!(m.freeze_into(&other, None, &mut frozen).is_err());
    }

    #[test]
    fn adaptation_refills_its_network_only_when_no_context_holds_it() {
        for emb in [0, 4] {
            let mut m = small(emb);
            m.adapt_config_mut().steps = 3;
            let (a, b) = (window(8, 0.0), window(8, 0.3));
            let first = m.adapt(&a).unwrap();
            let kept = first.net.as_deref().unwrap().clone();
            // A context still alive is never overwritten by the next control step's.
            let second = m.adapt(&b).unwrap();
            assert_eq!(first.net.as_deref(), Some(&kept));
            assert_ne!(second.net.as_deref(), Some(&kept), "emb {emb}");
            let addr = Arc::as_ptr(second.net.as_ref().unwrap()) as usize;
            drop((first, second));
            // Once dropped, the next step refills the same network, to the same bits as new.
            let again = m.adapt(&a).unwrap();
            let net = again.net.as_ref().unwrap();
            assert_eq!(
                Arc::strong_count(net),
                2,
                "the adaptation keeps it for the next step"
            );
            assert_eq!(Arc::as_ptr(net) as usize, addr);
            assert_eq!(again.net.as_deref(), Some(&kept));
            // Without adaptation steps too (embedding choice only, or θ* for the MLP).
            drop(again);
            m.adapt_config_mut().steps = 0;
            let plain = m.adapt(&a).unwrap();
            assert_eq!(Arc::as_ptr(plain.net.as_ref().unwrap()) as usize, addr);
            let fresh = m.freeze(plain.embedding.as_deref()).unwrap();
            assert_eq!(plain.net.as_deref(), Some(&fresh));
        }
    }

    #[test]
    fn frozen_net_matches_the_training_forward() {
        for emb in [0, 4] {
            let m = small(emb);
            let d = data();
            let p = m.prepare(&d);
            let e = m.task_embedding(1).unwrap();
            let mut tape = Tape::new();
            let flat = tape.forward(m.net(), &p.inputs, p.rows, e).to_vec();
            let pred_n: Vec<&[f32]> = flat.chunks(2).collect();
            let (dmu, dsig) = m.delta_stats();
            let ctx = m.task_context(if emb > 0 { 1 } else { 0 }).unwrap();
            let mut out = vec![0.0; d.len() * 2];
            m.predict(&ctx, &d.states, &d.actions, &mut out).unwrap();
            for i in 0..d.len() {
                for j in 0..2 {
                    let want = d.states[i * 2 + j] + pred_n[i][j] * dsig[j] + dmu[j];
                    assert!(
                        (out[i * 2 + j] - want).abs() < 1e-4,
                        "emb {emb} row {i}: {} vs {want}",
                        out[i * 2 + j]
                    );
                }
            }
        }
    }

    #[test]
    fn ignored_inputs_do_not_change_predicted_deltas() {
        let cfg = ModelConfig {
            hidden: vec![16],
            embedding_dim: 2,
            ignored_inputs: vec![0],
            ..ModelConfig::default()
        };
        let mut m = NeuralModel::new(2, 1, 3, cfg).unwrap();
        m.update_normalizer(&[data()]);
        let ctx = m.task_context(0).unwrap();
        let delta = |x0: f32| {
            let mut out = [0.0f32; 2];
            m.predict(&ctx, &[x0, 0.3], &[0.5], &mut out).unwrap();
            [out[0] - x0, out[1] - 0.3]
        };
        let (near, far) = (delta(0.0), delta(1000.0));
        for j in 0..2 {
            assert!((near[j] - far[j]).abs() < 1e-3, "{near:?} vs {far:?}");
        }
        let bad = ModelConfig {
            ignored_inputs: vec![2],
            ..ModelConfig::default()
        };
        assert!(matches!(
            NeuralModel::new(2, 1, 3, bad),
            Err(ModelError::Config(_))
        ));
    }

    #[test]
    fn refit_normalizer_standardises_the_given_data_alone() {
        let mut m = small(2);
        let mut window = Dataset::new(2, 1);
        for i in 0..8 {
            let x = 5.0 + i as f64;
            window.push(&[x, -x], &[0.5], &[x + 0.3 * i as f64, -x]);
        }
        let before = m.prepare(&window);
        m.refit_normalizer(&window);
        let after = m.prepare(&window);
        let mean_std = |v: &[f32], dim: usize, c: usize| {
            let col: Vec<f64> = v
                .iter()
                .skip(c)
                .step_by(dim)
                .map(|&x| f64::from(x))
                .collect();
            let mu = col.iter().sum::<f64>() / col.len() as f64;
            let var = col.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / (col.len() - 1) as f64;
            (mu, var.sqrt())
        };
        // The window sits far outside the training data: standardised against the old
        // statistics its first input has mean ≈ 6, against its own ≈ 0 with unit deviation.
        assert!(mean_std(&before.inputs, 3, 0).0 > 3.0);
        let (mu, sd) = mean_std(&after.inputs, 3, 0);
        assert!(mu.abs() < 1e-5 && (sd - 1.0).abs() < 1e-4, "{mu} {sd}");
        let (mu, sd) = mean_std(&after.targets, 2, 0);
        assert!(mu.abs() < 1e-5 && (sd - 1.0).abs() < 1e-4, "{mu} {sd}");
    }

    #[test]
    fn save_load_round_trip_and_corruption() {
        let dir = std::env::temp_dir().join(format!("mac-rl-model-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("m.safetensors");
        let m = small(4);
        m.save(&path).unwrap();
        let back = NeuralModel::load(&path).unwrap();
        let d = data();
        let (c1, c2) = (m.task_context(2).unwrap(), back.task_context(2).unwrap());
        let (mut o1, mut o2) = (vec![0.0; d.len() * 2], vec![0.0; d.len() * 2]);
        m.predict(&c1, &d.states, &d.actions, &mut o1).unwrap();
        back.predict(&c2, &d.states, &d.actions, &mut o2).unwrap();
        assert_eq!(o1, o2);
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let err = NeuralModel::load(&path).unwrap_err().to_string();
        assert!(err.contains("m.safetensors"), "{err}");
        std::fs::write(&path, b"not a model").unwrap();
        assert!(NeuralModel::load(&path).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn wrong_sizes_are_errors() {
        let m = small(0);
        let ctx = m.task_context(0).unwrap();
        let mut out = vec![0.0; 2];
        assert!(matches!(
            m.predict(&ctx, &[0.0, 0.0], &[], &mut out),
            Err(ModelError::Shape { .. })
        ));
        assert!(matches!(
            m.predict(&Context::default(), &[0.0, 0.0], &[0.0], &mut out),
            Err(ModelError::Context(_))
        ));
        assert!(NeuralModel::new(0, 1, 1, ModelConfig::default()).is_err());
    }
}

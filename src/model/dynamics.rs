//! [`NeuralModel`]: the MLP (RMPC) and the Embedding Neural Network (ENN, FAMLE) dynamics model.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{D, DType, Device, Tensor, Var};
use rand::SeedableRng;
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

use super::adapt::AdaptConfig;
use super::{Context, DynamicsModel, FrozenNet, ModelError, Normalizer, Window, check_batch};
use crate::data::Dataset;
use crate::nn::{Activation, Mlp, uniform};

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
    /// Online adaptation (FAMLE) settings.
    pub adapt: AdaptConfig,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            hidden: vec![512, 512, 512],
            activation: Activation::Relu,
            embedding_dim: 8,
            seed: 0,
            ignored_inputs: Vec::new(),
            adapt: AdaptConfig::default(),
        }
    }
}

/// What a model file records besides the weights.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct ModelMeta {
    format: u32,
    state_dim: usize,
    action_dim: usize,
    n_tasks: usize,
    config: ModelConfig,
    normalizer: Normalizer,
}

const FORMAT: u32 = 1;
const META_KEY: &str = "mac-rl.model";

/// Training data of one task, normalised and on the device, ready for minibatches.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// `(n, state_dim + action_dim)` normalised inputs.
    pub inputs: Tensor,
    /// `(n, state_dim)` normalised delta targets.
    pub targets: Tensor,
}

impl Prepared {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.inputs.dims()[0]
    }

    /// Whether there is no row.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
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
    embeddings: Option<Var>,
    normalizer: Normalizer,
    device: Device,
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
        let device = Device::Cpu;
        let mut rng = StdRng::seed_from_u64(config.seed);
        let mut sizes = vec![state_dim + action_dim + config.embedding_dim];
        sizes.extend(&config.hidden);
        sizes.push(state_dim);
        let net = Mlp::new(&sizes, config.activation, &mut rng, &device)?;
        let embeddings = if config.embedding_dim > 0 {
            let d = config.embedding_dim;
            let init = uniform(&mut rng, n_tasks * d, 0.1);
            Some(Var::from_tensor(&Tensor::from_vec(
                init,
                (n_tasks, d),
                &device,
            )?)?)
        } else {
            None
        };
        Ok(Self {
            state_dim,
            action_dim,
            n_tasks,
            net,
            embeddings,
            normalizer: Normalizer::new(state_dim, action_dim)
                .with_ignored(config.ignored_inputs.clone()),
            device,
            config,
        })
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

    /// The network.
    pub fn net(&self) -> &Mlp {
        &self.net
    }

    /// All trainable parameters: network weights, then the embedding matrix.
    pub fn vars(&self) -> Vec<Var> {
        let mut v = self.net.vars();
        v.extend(self.embeddings.clone());
        v
    }

    /// The learned embeddings, one row per training task.
    pub fn embeddings(&self) -> Result<Vec<Vec<f32>>, ModelError> {
        match &self.embeddings {
            Some(e) => Ok(e.as_tensor().to_vec2()?),
            None => Ok(Vec::new()),
        }
    }

    /// Copies of all parameters (for REPTILE's `θ`).
    pub fn snapshot(&self) -> Result<Vec<Tensor>, ModelError> {
        Ok(self
            .vars()
            .iter()
            .map(|v| v.as_tensor().copy())
            .collect::<Result<_, _>>()?)
    }

    /// Overwrites all parameters with `values` (from [`NeuralModel::snapshot`]).
    pub fn load_snapshot(&self, values: &[Tensor]) -> Result<(), ModelError> {
        for (v, t) in self.vars().iter().zip(values) {
            v.set(t)?;
        }
        Ok(())
    }

    /// A copy with its own parameters (for online adaptation).
    pub fn deep_clone(&self) -> Result<Self, ModelError> {
        let embeddings = match &self.embeddings {
            Some(e) => Some(Var::from_tensor(&e.as_tensor().copy()?)?),
            None => None,
        };
        Ok(Self {
            net: self.net.deep_clone()?,
            embeddings,
            ..self.clone()
        })
    }

    /// Normalises a dataset into tensors.
    pub fn prepare(&self, data: &Dataset) -> Result<Prepared, ModelError> {
        let n = data.len();
        let x = self.normalizer.inputs(&data.states, &data.actions);
        let y = self.normalizer.targets(&data.states, &data.next_states);
        Ok(Prepared {
            inputs: Tensor::from_vec(x, (n, self.state_dim + self.action_dim), &self.device)?,
            targets: Tensor::from_vec(y, (n, self.state_dim), &self.device)?,
        })
    }

    /// Normalised delta predictions for normalised `inputs`, with `embedding` (`(d,)`) appended
    /// to every row for an ENN.
    pub fn forward(
        &self,
        inputs: &Tensor,
        embedding: Option<&Tensor>,
    ) -> Result<Tensor, ModelError> {
        let x = match embedding {
            Some(e) => {
                let n = inputs.dims()[0];
                let e = e
                    .reshape((1, ()))?
                    .broadcast_as((n, self.config.embedding_dim))?;
                Tensor::cat(&[inputs, &e], 1)?
            }
            None => inputs.clone(),
        };
        Ok(self.net.forward(&x)?)
    }

    /// The embedding row of training task `task` as a `(d,)` tensor (part of the graph, so
    /// gradients reach the embedding matrix).
    pub fn task_embedding(&self, task: usize) -> Result<Option<Tensor>, ModelError> {
        match &self.embeddings {
            Some(e) => {
                if task >= self.n_tasks {
                    return Err(ModelError::Config(format!(
                        "task index {task} but the model has {} embeddings",
                        self.n_tasks
                    )));
                }
                Ok(Some(e.as_tensor().get(task)?))
            }
            None => Ok(None),
        }
    }

    /// Mean squared error of the normalised delta on a batch, for training task `task`.
    pub fn loss(
        &self,
        task: usize,
        inputs: &Tensor,
        targets: &Tensor,
    ) -> Result<Tensor, ModelError> {
        let e = self.task_embedding(task)?;
        let pred = self.forward(inputs, e.as_ref())?;
        Ok(candle_nn::loss::mse(&pred, targets)?)
    }

    /// Window loss under every training embedding at once (one forward pass of
    /// `n_tasks × window` rows): entry `i` is the mean squared normalised error with `h_i`,
    /// i.e. the negative log-likelihood up to constants.
    pub fn embedding_losses(&self, window: &Prepared) -> Result<Vec<f32>, ModelError> {
        let Some(e) = &self.embeddings else {
            return Ok(Vec::new());
        };
        let (o, k) = (window.len(), self.n_tasks);
        let x = window.inputs.repeat((k, 1))?;
        let y = window.targets.repeat((k, 1))?;
        let idx: Vec<u32> = (0..k as u32)
            .flat_map(|i| std::iter::repeat_n(i, o))
            .collect();
        let idx = Tensor::from_vec(idx, k * o, &self.device)?;
        let emb = e.as_tensor().index_select(&idx, 0)?;
        let pred = self.net.forward(&Tensor::cat(&[&x, &emb], 1)?)?;
        let se = (pred - y)?
            .sqr()?
            .mean(D::Minus1)?
            .reshape((k, o))?
            .mean(1)?;
        Ok(se.to_vec1()?)
    }

    /// Freezes the model with embedding `h` (ignored for a plain MLP) into the planner's fused
    /// network, folding normalisation, the embedding and the residual into the weights.
    pub fn freeze(&self, h: Option<&[f32]>) -> Result<FrozenNet, ModelError> {
        let (sd, ad) = (self.state_dim, self.action_dim);
        let din = sd + ad;
        let mut weights: Vec<Vec<f32>> = Vec::new();
        let mut biases: Vec<Vec<f32>> = Vec::new();
        for (w, b) in self.net.weights.iter().zip(&self.net.biases) {
            weights.push(w.as_tensor().flatten_all()?.to_vec1()?);
            biases.push(b.as_tensor().to_vec1()?);
        }
        let width0 = biases[0].len();
        // First layer: inputs were (x − μ) / σ, then the embedding rows.
        let (mu, inv_sigma) = (self.normalizer.input.mean(), self.normalizer.input_scale());
        let w0 = &weights[0];
        let mut w0x = vec![0.0f32; din * width0];
        let mut b0 = biases[0].clone();
        for i in 0..din {
            for j in 0..width0 {
                let w = w0[i * width0 + j];
                w0x[i * width0 + j] = w * inv_sigma[i];
                b0[j] -= mu[i] * inv_sigma[i] * w;
            }
        }
        if self.embeddings.is_some() {
            let d = self.config.embedding_dim;
            let h =
                h.ok_or_else(|| ModelError::Context("an ENN needs an embedding to freeze".into()))?;
            if h.len() != d {
                return Err(ModelError::Shape {
                    what: "embedding",
                    expected: d,
                    got: h.len(),
                });
            }
            for (k, hk) in h.iter().enumerate() {
                for j in 0..width0 {
                    b0[j] += hk * w0[(din + k) * width0 + j];
                }
            }
        }
        weights[0] = w0x;
        biases[0] = b0;
        // Last layer: outputs were (Δ − μ_Δ) / σ_Δ.
        let (dmu, dsig) = self.delta_stats();
        let last = weights.len() - 1;
        let wl = &mut weights[last];
        for (idx, w) in wl.iter_mut().enumerate() {
            *w *= dsig[idx % sd];
        }
        for (j, b) in biases[last].iter_mut().enumerate() {
            *b = *b * dsig[j] + dmu[j];
        }
        Ok(FrozenNet::from_layers(
            sd,
            ad,
            self.config.activation,
            weights,
            biases,
        ))
    }

    /// The context of training task `task` without adaptation (its learned embedding, `θ*`).
    pub fn task_context(&self, task: usize) -> Result<Context, ModelError> {
        let emb = self.embeddings()?.get(task).cloned();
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

    /// Saves weights, embeddings, normaliser and configuration to one safetensors file,
    /// atomically (written beside the target, then renamed).
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let file_err = |m: String| ModelError::File {
            path: path.display().to_string(),
            message: m,
        };
        let mut tensors: Vec<(String, Tensor)> = self.net.named_tensors("net");
        if let Some(e) = &self.embeddings {
            tensors.push(("embeddings".into(), e.as_tensor().clone()));
        }
        let meta = ModelMeta {
            format: FORMAT,
            state_dim: self.state_dim,
            action_dim: self.action_dim,
            n_tasks: self.n_tasks,
            config: self.config.clone(),
            normalizer: self.normalizer.clone(),
        };
        let json = serde_json::to_string(&meta).map_err(|e| file_err(e.to_string()))?;
        let info = HashMap::from([(META_KEY.to_string(), json)]);
        let bytes = safetensors::tensor::serialize(tensors, Some(info))
            .map_err(|e| file_err(e.to_string()))?;
        crate::data::write_atomic(path, &bytes).map_err(|e| file_err(e.to_string()))
    }

    /// Loads a model written by [`NeuralModel::save`]; a truncated, foreign or inconsistent
    /// file is an error that names the file.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let file_err = |m: String| ModelError::File {
            path: path.display().to_string(),
            message: m,
        };
        let bytes = std::fs::read(path).map_err(|e| file_err(e.to_string()))?;
        let (_, st_meta) = safetensors::SafeTensors::read_metadata(&bytes)
            .map_err(|e| file_err(format!("not a safetensors file: {e}")))?;
        let json = st_meta
            .metadata()
            .as_ref()
            .and_then(|m| m.get(META_KEY))
            .ok_or_else(|| file_err("no mac-rl model metadata (not a model file?)".into()))?;
        let meta: ModelMeta =
            serde_json::from_str(json).map_err(|e| file_err(format!("bad metadata: {e}")))?;
        if meta.format != FORMAT {
            return Err(file_err(format!(
                "format {} but this build reads {FORMAT}",
                meta.format
            )));
        }
        let tensors = candle_core::safetensors::load_buffer(&bytes, &Device::Cpu)
            .map_err(|e| file_err(format!("corrupt tensors: {e}")))?;
        let mut model = Self::new(meta.state_dim, meta.action_dim, meta.n_tasks, meta.config)?;
        model.normalizer = meta.normalizer;
        model.net.load_named(&tensors, "net").map_err(file_err)?;
        if let Some(e) = &model.embeddings {
            let t = tensors
                .get("embeddings")
                .ok_or_else(|| file_err("tensor `embeddings` is missing".into()))?;
            if t.dims() != e.dims() {
                return Err(file_err(format!(
                    "embeddings have shape {:?}, expected {:?}",
                    t.dims(),
                    e.dims()
                )));
            }
            e.set(&t.to_dtype(DType::F32)?)?;
        }
        Ok(model)
    }
}

impl DynamicsModel for NeuralModel {
    fn state_dim(&self) -> usize {
        self.state_dim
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

    #[test]
    fn frozen_net_matches_candle_forward() {
        for emb in [0, 4] {
            let m = small(emb);
            let d = data();
            let p = m.prepare(&d).unwrap();
            let e = m.task_embedding(1).unwrap();
            let pred_n: Vec<Vec<f32>> =
                m.forward(&p.inputs, e.as_ref()).unwrap().to_vec2().unwrap();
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

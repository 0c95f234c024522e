//! [`SacPolicy`]: the trained actor as a deterministic, batched [`Policy`].

use std::path::Path;

use rayon::prelude::*;

use super::checkpoint::{read_data, read_meta};
use super::{SacError, file_err};
use crate::model::matmul_acc;
use crate::nn::{Activation, Mlp};
use crate::policy::Policy;

#[derive(Debug, Clone, PartialEq)]
struct Dense {
    inputs: usize,
    outputs: usize,
    /// `(inputs, outputs)` row-major.
    w: Vec<f32>,
    b: Vec<f32>,
}

/// Rows per block of [`SacPolicy::act_batch`]: enough for the GEMM kernel to run at speed, few
/// enough that a block's activations stay in L2; blocks are spread over rayon's threads.
const BLOCK_ROWS: usize = 128;

/// A trained SAC actor used deterministically: `a = low + (tanh(μ(s)) + 1)/2 · (high − low)`.
///
/// Made by [`Sac::policy`](super::Sac::policy) or loaded from a saved folder with [`SacPolicy::load`]; it holds
/// plain `f32` weights (only the mean head of the last layer), so it is cheap to clone and
/// share across threads. A wrong-length observation gives NaN actions, which an environment
/// rejects as non-finite.
#[derive(Debug, Clone, PartialEq)]
pub struct SacPolicy {
    observation_dim: usize,
    action_dim: usize,
    activation: Activation,
    layers: Vec<Dense>,
    low: Vec<f32>,
    high: Vec<f32>,
    masked: Vec<usize>,
}

impl SacPolicy {
    pub(super) fn from_actor(actor: &Mlp, low: &[f64], high: &[f64], masked: &[usize]) -> Self {
        let ad = low.len();
        let last = actor.n_layers() - 1;
        let sizes = actor.sizes();
        let layers = (0..actor.n_layers())
            .map(|i| {
                let (inputs, outputs) = (sizes[i], sizes[i + 1]);
                let (w, b) = (actor.weight(i), actor.bias(i));
                if i == last {
                    // Keep the mean half (the first `ad` columns) of the output layer.
                    Dense {
                        inputs,
                        outputs: ad,
                        w: w.chunks_exact(outputs)
                            .flat_map(|row| row[..ad].iter().copied())
                            .collect(),
                        b: b[..ad].to_vec(),
                    }
                } else {
                    Dense {
                        inputs,
                        outputs,
                        w: w.to_vec(),
                        b: b.to_vec(),
                    }
                }
            })
            .collect();
        Self {
            observation_dim: actor.input_dim(),
            action_dim: ad,
            activation: actor.activation(),
            layers,
            low: low.iter().map(|&v| v as f32).collect(),
            high: high.iter().map(|&v| v as f32).collect(),
            masked: masked.to_vec(),
        }
    }

    /// Loads the policy (the actor only) from a folder written by [`Sac::save`](super::Sac::save).
    pub fn load(dir: &Path) -> Result<Self, SacError> {
        let (meta, meta_path) = read_meta(dir)?;
        if meta.observation_dim == 0 || meta.action_dim == 0 {
            return Err(file_err(&meta_path, "dimensions must be positive"));
        }
        if meta
            .config
            .masked_observations
            .iter()
            .any(|&i| i >= meta.observation_dim)
        {
            return Err(file_err(&meta_path, "a masked observation is out of range"));
        }
        let mut sizes = vec![meta.observation_dim];
        sizes.extend(&meta.config.hidden);
        sizes.push(2 * meta.action_dim);
        let mut actor = Mlp::zeros(&sizes, meta.config.activation)
            .map_err(|e| file_err(&meta_path, e.to_string()))?;
        let wpath = dir.join(&meta.weights.file);
        let mut tensors = read_data(&wpath, &meta.weights)?;
        actor
            .load_named(&mut tensors, "actor")
            .map_err(|e| file_err(&wpath, e.to_string()))?;
        Ok(Self::from_actor(
            &actor,
            &meta.action_low,
            &meta.action_high,
            &meta.config.masked_observations,
        ))
    }

    fn forward_block(&self, obs: &[f32], out: &mut [f32]) {
        let n = obs.len() / self.observation_dim;
        let mut src = obs.to_vec();
        if !self.masked.is_empty() {
            for row in src.chunks_exact_mut(self.observation_dim) {
                for &i in &self.masked {
                    row[i] = 0.0;
                }
            }
        }
        let mut dst = Vec::new();
        for (li, l) in self.layers.iter().enumerate() {
            dst.clear();
            for _ in 0..n {
                dst.extend_from_slice(&l.b);
            }
            matmul_acc(n, l.outputs, l.inputs, &mut dst, &src, &l.w);
            if li + 1 < self.layers.len() {
                let act = self.activation;
                act.apply_in_place(&mut dst);
            }
            std::mem::swap(&mut src, &mut dst);
        }
        let ad = self.action_dim;
        for (row_out, row) in out.chunks_exact_mut(ad).zip(src.chunks_exact(ad)) {
            for (k, (o, m)) in row_out.iter_mut().zip(row).enumerate() {
                let (lo, hi) = (self.low[k], self.high[k]);
                *o = (lo + 0.5 * (m.tanh() + 1.0) * (hi - lo)).clamp(lo, hi);
            }
        }
    }
}

impl Policy for SacPolicy {
    fn observation_dim(&self) -> usize {
        self.observation_dim
    }

    fn action_dim(&self) -> usize {
        self.action_dim
    }

    fn act(&self, obs: &[f64]) -> Vec<f64> {
        if obs.len() != self.observation_dim {
            return vec![f64::NAN; self.action_dim];
        }
        let x: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
        let mut out = vec![0.0f32; self.action_dim];
        self.forward_block(&x, &mut out);
        out.into_iter().map(f64::from).collect()
    }

    fn act_batch(&self, obs: &[f32], out: &mut [f32]) {
        let (od, ad) = (self.observation_dim, self.action_dim);
        let rows = (obs.len() / od).min(out.len() / ad);
        let (obs, out) = (&obs[..rows * od], &mut out[..rows * ad]);
        if rows <= BLOCK_ROWS {
            self.forward_block(obs, out);
            return;
        }
        out.par_chunks_mut(BLOCK_ROWS * ad)
            .zip(obs.par_chunks(BLOCK_ROWS * od))
            .for_each(|(o, s)| self.forward_block(s, o));
    }
}

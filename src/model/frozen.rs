//! [`FrozenNet`]: the planner's fused inference path.
//!
//! A planner evaluates thousands of rows per horizon step, so this path does only what must be
//! done: normalisation, the task embedding and the residual `s' = s + Δ` are folded into the
//! weights when a model is frozen, each layer is one `gemm` call that accumulates into a buffer
//! pre-filled with its bias (so the bias add is free), and the activation runs in place on a
//! cache-sized block of rows. Rows are split into blocks that rayon spreads over the cores, each
//! block multiplied single-threaded, so no thread waits for another inside a layer.
//!
//! Why not candle here: a candle-nn `Linear` MLP reaches about 53 GFLOP/s on this machine's
//! 2 cores (transposed weights, separate bias add and activation passes, a fresh tensor for each),
//! against about 84 for a bare GEMM; `benches/planning.rs` measures both paths.

use std::cell::RefCell;

use rayon::prelude::*;

use crate::nn::Activation;
use crate::nn::gemm::{Threads, matmul};

/// One dense layer stored row-major as `(in, out)`.
#[derive(Debug, Clone, PartialEq)]
struct Dense {
    inputs: usize,
    outputs: usize,
    w: Vec<f32>,
    b: Vec<f32>,
}

/// A frozen MLP dynamics model over raw states and actions: `s' = s + net([s, a])`.
#[derive(Debug, Clone, PartialEq)]
pub struct FrozenNet {
    state_dim: usize,
    action_dim: usize,
    activation: Activation,
    layers: Vec<Dense>,
    block_rows: usize,
}

thread_local! {
    static SCRATCH: RefCell<(Vec<f32>, Vec<f32>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

/// Rows per block: big enough that packing the weights (which `gemm` redoes per call) is paid
/// over many rows, small enough that a block's activations (rows × 512 floats) stay in cache.
/// Measured on this machine (n = 8192, 3 × 512, quiet): 64 → 79, 128 → 81, 256 → 84,
/// 512 → 84 GFLOP/s.
pub const DEFAULT_BLOCK_ROWS: usize = 256;

impl FrozenNet {
    /// Builds the network from raw layer parameters: `weights[i]` is `(in_i, out_i)` row-major,
    /// the first layer's input is `[s, a]` in raw units and the last layer outputs the raw delta
    /// `Δ` (normalisation already folded in by the caller).
    pub fn from_layers(
        state_dim: usize,
        action_dim: usize,
        activation: Activation,
        weights: Vec<Vec<f32>>,
        biases: Vec<Vec<f32>>,
    ) -> Self {
        let mut layers = Vec::new();
        let mut inputs = state_dim + action_dim;
        for (w, b) in weights.into_iter().zip(biases) {
            let outputs = b.len();
            assert_eq!(w.len(), inputs * outputs, "layer shape mismatch");
            layers.push(Dense {
                inputs,
                outputs,
                w,
                b,
            });
            inputs = outputs;
        }
        assert_eq!(
            inputs, state_dim,
            "the last layer must output a state delta"
        );
        Self {
            state_dim,
            action_dim,
            activation,
            layers,
            block_rows: DEFAULT_BLOCK_ROWS,
        }
    }

    /// A network of `widths` (the outputs of each layer; the first layer reads `[s, a]`) with
    /// zero weights, to be filled through [`FrozenNet::params_mut`].
    pub(crate) fn zeros(
        state_dim: usize,
        action_dim: usize,
        activation: Activation,
        widths: &[usize],
    ) -> Self {
        let mut inputs = state_dim + action_dim;
        let (mut weights, mut biases) = (Vec::new(), Vec::new());
        for &outputs in widths {
            weights.push(vec![0.0; inputs * outputs]);
            biases.push(vec![0.0; outputs]);
            inputs = outputs;
        }
        Self::from_layers(state_dim, action_dim, activation, weights, biases)
    }

    /// Whether this network has `widths` (as [`FrozenNet::zeros`]) over the given state and
    /// action lengths and `activation`: then [`FrozenNet::params_mut`] can refill it.
    pub(crate) fn has_shape(
        &self,
        state_dim: usize,
        action_dim: usize,
        activation: Activation,
        widths: &[usize],
    ) -> bool {
        self.state_dim == state_dim
            && self.action_dim == action_dim
            && self.activation == activation
            && self
                .layers
                .iter()
                .map(|l| l.outputs)
                .eq(widths.iter().copied())
    }

    /// Every layer's `(weights, bias)`, for refilling in place.
    pub(crate) fn params_mut(&mut self) -> impl Iterator<Item = (&mut [f32], &mut [f32])> {
        self.layers
            .iter_mut()
            .map(|l| (l.w.as_mut_slice(), l.b.as_mut_slice()))
    }

    /// Sets the rows per parallel block (see `DEFAULT_BLOCK_ROWS`).
    pub fn with_block_rows(mut self, rows: usize) -> Self {
        self.block_rows = rows.max(1);
        self
    }

    /// State length.
    pub fn state_dim(&self) -> usize {
        self.state_dim
    }

    /// Action length.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// Multiply-add FLOPs per predicted row (2 per weight).
    pub fn flops_per_row(&self) -> usize {
        self.layers.iter().map(|l| 2 * l.inputs * l.outputs).sum()
    }

    /// Widest layer.
    fn max_width(&self) -> usize {
        self.layers
            .iter()
            .map(|l| l.outputs.max(l.inputs))
            .max()
            .unwrap_or(0)
    }

    /// Predicts `out = s + Δ(s, a)` for all rows (`states`: `n × state_dim`, `actions`:
    /// `n × action_dim`, `out`: `n × state_dim`). Sizes must agree (checked by the caller).
    pub fn predict(&self, states: &[f32], actions: &[f32], out: &mut [f32]) {
        let (sd, ad) = (self.state_dim, self.action_dim);
        let rows = self.block_rows;
        out.par_chunks_mut(rows * sd)
            .enumerate()
            .for_each(|(blk, out_blk)| {
                let n = out_blk.len() / sd;
                let r0 = blk * rows;
                self.predict_block(
                    &states[r0 * sd..(r0 + n) * sd],
                    &actions[r0 * ad..(r0 + n) * ad],
                    out_blk,
                );
            });
    }

    fn predict_block(&self, states: &[f32], actions: &[f32], out: &mut [f32]) {
        let (sd, ad) = (self.state_dim, self.action_dim);
        let n = states.len() / sd;
        let width = self.max_width();
        SCRATCH.with(|cell| {
            let mut guard = cell.borrow_mut();
            let (a, b) = &mut *guard;
            if a.len() < n * width {
                a.resize(n * width, 0.0);
                b.resize(n * width, 0.0);
            }
            // Input block [s, a].
            let din = sd + ad;
            for i in 0..n {
                a[i * din..i * din + sd].copy_from_slice(&states[i * sd..(i + 1) * sd]);
                a[i * din + sd..(i + 1) * din].copy_from_slice(&actions[i * ad..(i + 1) * ad]);
            }
            let (mut src, mut dst) = (a, b);
            let last = self.layers.len() - 1;
            for (li, layer) in self.layers.iter().enumerate() {
                let target: &mut [f32] = if li == last {
                    &mut *out
                } else {
                    &mut dst[..n * layer.outputs]
                };
                // Pre-fill with the bias (and the residual state on the last layer).
                for i in 0..n {
                    let row = &mut target[i * layer.outputs..(i + 1) * layer.outputs];
                    row.copy_from_slice(&layer.b);
                    if li == last {
                        for (o, s) in row.iter_mut().zip(&states[i * sd..(i + 1) * sd]) {
                            *o += s;
                        }
                    }
                }
                matmul_acc(
                    n,
                    layer.outputs,
                    layer.inputs,
                    target,
                    &src[..n * layer.inputs],
                    &layer.w,
                );
                if li != last {
                    let act = self.activation;
                    act.apply_in_place(target);
                    std::mem::swap(&mut src, &mut dst);
                }
            }
        });
    }
}

/// `dst (m×n) += lhs (m×k) · rhs (k×n)`, all row-major and contiguous, single-threaded (the
/// callers spread row blocks over rayon themselves). Shared with the SAC policy's forward pass.
pub(crate) fn matmul_acc(m: usize, n: usize, k: usize, dst: &mut [f32], lhs: &[f32], rhs: &[f32]) {
    matmul(m, n, k, dst, 1.0, lhs, false, rhs, false, Threads::One);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(net: &FrozenNet, s: &[f32], a: &[f32]) -> Vec<f32> {
        let mut x: Vec<f32> = s.iter().chain(a).copied().collect();
        for (li, l) in net.layers.iter().enumerate() {
            let mut y = l.b.clone();
            for (j, yj) in y.iter_mut().enumerate() {
                for (i, xi) in x.iter().enumerate() {
                    *yj += xi * l.w[i * l.outputs + j];
                }
            }
            if li + 1 < net.layers.len() {
                y.iter_mut().for_each(|v| *v = net.activation.scalar(*v));
            }
            x = y;
        }
        x.iter().zip(s).map(|(d, s)| d + s).collect()
    }

    #[test]
    fn fused_blocks_match_naive_per_row() {
        let (sd, ad, h) = (3, 2, 7);
        let w0: Vec<f32> = (0..(sd + ad) * h)
            .map(|i| ((i * 37 % 11) as f32 - 5.0) / 10.0)
            .collect();
        let w1: Vec<f32> = (0..h * sd)
            .map(|i| ((i * 17 % 7) as f32 - 3.0) / 5.0)
            .collect();
        let net = FrozenNet::from_layers(
            sd,
            ad,
            Activation::Silu,
            vec![w0, w1],
            vec![vec![0.1; h], vec![-0.2; sd]],
        )
        .with_block_rows(4);
        let n = 11;
        let s: Vec<f32> = (0..n * sd).map(|i| (i as f32 * 0.37).sin()).collect();
        let a: Vec<f32> = (0..n * ad).map(|i| (i as f32 * 0.71).cos()).collect();
        let mut out = vec![0.0; n * sd];
        net.predict(&s, &a, &mut out);
        for r in 0..n {
            let want = naive(&net, &s[r * sd..(r + 1) * sd], &a[r * ad..(r + 1) * ad]);
            for (x, y) in out[r * sd..(r + 1) * sd].iter().zip(&want) {
                assert!((x - y).abs() < 1e-5, "row {r}: {x} vs {y}");
            }
        }
        assert_eq!(net.flops_per_row(), 2 * ((sd + ad) * h + h * sd));
    }
}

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

use crate::nn::gemm::{Threads, matmul};
use crate::nn::{Activation, LogVarBounds};

/// One dense layer stored row-major as `(in, out)`.
#[derive(Debug, Clone, PartialEq)]
struct Dense {
    inputs: usize,
    outputs: usize,
    w: Vec<f32>,
    b: Vec<f32>,
}

/// The log-variance columns of a Gaussian head, frozen so that predictions are draws
/// `s + Δ + σ·ε` (PETS's trajectory sampling) instead of the mean.
///
/// `ε` is a standard normal drawn from a hash of the row's bits, the component and `seed`, so a
/// row's prediction still depends on that row alone (the `DynamicsModel` contract: planners
/// split populations freely) and repeats bit for bit; two rows that differ in any bit get
/// independent draws.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct NoiseHead {
    /// `(last hidden, state_dim)` row-major: the raw log-variance in normalised units.
    pub(crate) w: Vec<f32>,
    /// Bias of the raw log-variance.
    pub(crate) b: Vec<f32>,
    /// The delta's standard deviation per component (normalised σ to raw units).
    pub(crate) scale: Vec<f32>,
    /// The soft bounds applied to the raw log-variance.
    pub(crate) bounds: LogVarBounds,
    /// Seed of the draws.
    pub(crate) seed: u64,
}

/// A frozen MLP dynamics model over raw states and actions: `s' = s + net([s, a])`, or a draw
/// around it when the network keeps a Gaussian head's noise ([`FrozenNet::samples`]).
#[derive(Debug, Clone, PartialEq)]
pub struct FrozenNet {
    state_dim: usize,
    action_dim: usize,
    activation: Activation,
    layers: Vec<Dense>,
    block_rows: usize,
    noise: Option<NoiseHead>,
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
            noise: None,
        }
    }

    /// Whether predictions are draws from a Gaussian head rather than its mean.
    pub fn samples(&self) -> bool {
        self.noise.is_some()
    }

    /// The noise head, to fill or clear when the network is refilled.
    pub(crate) fn noise_mut(&mut self) -> &mut Option<NoiseHead> {
        &mut self.noise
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

    /// Multiply-add FLOPs per predicted row (2 per weight, the noise head's included).
    pub fn flops_per_row(&self) -> usize {
        let noise = self.noise.as_ref().map_or(0, |h| 2 * h.w.len());
        self.layers
            .iter()
            .map(|l| 2 * l.inputs * l.outputs)
            .sum::<usize>()
            + noise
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
                } else if let Some(head) = &self.noise {
                    // The raw log-variance from the same last hidden layer, into the free
                    // buffer, then the draw around the mean.
                    let raw = &mut dst[..n * sd];
                    for row in raw.chunks_exact_mut(sd) {
                        row.copy_from_slice(&head.b);
                    }
                    matmul_acc(n, sd, layer.inputs, raw, &src[..n * layer.inputs], &head.w);
                    for i in 0..n {
                        let h = row_hash(
                            head.seed,
                            &states[i * sd..(i + 1) * sd],
                            &actions[i * ad..(i + 1) * ad],
                        );
                        let rows = out[i * sd..(i + 1) * sd].iter_mut().zip(&raw[i * sd..]);
                        for (j, (o, &r)) in rows.enumerate() {
                            let sigma = (0.5 * head.bounds.apply(r).0).exp() * head.scale[j];
                            *o += sigma * normal(h, j);
                        }
                    }
                }
            }
        });
    }
}

/// A hash of a row's bits and `seed` (FNV-style over the words, then splitmix64's finaliser).
fn row_hash(seed: u64, state: &[f32], action: &[f32]) -> u64 {
    let mut h = seed ^ 0xCBF2_9CE4_8422_2325;
    for v in state.iter().chain(action) {
        h = (h ^ u64::from(v.to_bits())).wrapping_mul(0x0000_0100_0000_01B3);
    }
    crate::model::member_seed(h, 0)
}

/// A standard normal draw for component `j` of the row hashed to `h` (Box-Muller on two
/// 24-bit uniforms in (0, 1) from one 64-bit hash).
fn normal(h: u64, j: usize) -> f32 {
    let z = crate::model::member_seed(h, j + 1);
    let u1 = ((z >> 40) as f32 + 0.5) / (1u32 << 24) as f32;
    let u2 = (((z >> 8) & 0xFF_FFFF) as f32 + 0.5) / (1u32 << 24) as f32;
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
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

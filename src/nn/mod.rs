//! Neural networks on plain `f32` buffers: the project's MLP, a fused CPU trainer and in-place
//! optimisers.
//!
//! - [`Mlp`] holds all parameters of a fully connected network in one flat buffer
//!   (`w0, b0, w1, b1, …`, weights row-major `(in, out)` so a layer is `x·W + b`), which makes a
//!   REPTILE snapshot, an interpolation or an optimiser step one pass over one slice.
//! - [`Tape`] is the trainer: a forward pass that keeps the activations and a backward pass made
//!   of GEMMs (weight gradients `Xᵀ·dZ`, input gradients `dZ·Wᵀ`). A constant *tail* appended to
//!   every input row (the ENN's task embedding) is folded into the first layer's bias, and its
//!   gradient comes out of the bias gradient, so it costs no GEMM column.
//! - [`SgdMomentum`] and [`Adam`] update parameters in place; their state is plain data the
//!   caller can save and restore ([`AdamState`]).
//!
//! Every buffer is sized once and reused: a training step allocates nothing.
//!
//! # Why not a tensor framework
//! The project's networks are small (≤ 3 × 512) and trained on small batches (16-256 rows):
//! there a framework's per-operation cost (a fresh tensor per op, a graph, separate bias and
//! activation passes) outweighs the arithmetic. Measured on this project's 2-core machine, a
//! REPTILE inner step of the 3 × 512 ENN took 5.7 ms through candle and is several times faster
//! here (`benches/training.rs` reports the figures against the machine's GEMM roofline).
//!
//! # Devices
//! Everything here runs on the CPU through the [`gemm`](https://docs.rs/gemm) crate, whose
//! AVX-512 kernels are picked at run time where the CPU has them. The matrix products all go
//! through one module ([`gemm`]): that is the seam where another device would plug in.
//! The benchmarks (`benches/common`) time it, so they report shares of the machine's own roofline.
//! With the `candle` feature, `candle` converts networks to and from candle tensors (the
//! reference the trainer is tested against, and the way to a GPU device).

#[cfg(feature = "candle")]
pub mod candle;
pub mod gemm;
mod mlp;
mod optim;
mod simd;
mod tape;
pub mod tensors;

pub use gemm::Threads;
pub use mlp::Mlp;
pub use optim::{Adam, AdamState, SgdMomentum};
pub use simd::{uses_avx512, vector_isa};
pub use tape::{Grads, LogVarBounds, Tape, gaussian_nll, mse_grad};

use rand::Rng;
use serde::{Deserialize, Serialize};

/// Errors of network construction and parameter files.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NnError {
    /// Impossible layer sizes.
    #[error("invalid network: {0}")]
    Config(String),
    /// A buffer of the wrong length.
    #[error("{what}: expected {expected} values, got {got}")]
    Shape {
        /// Which buffer.
        what: String,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A tensor of a saved network is missing or damaged.
    #[error("tensor `{name}`: {message}")]
    Tensor {
        /// Tensor name.
        name: String,
        /// What is wrong.
        message: String,
    },
}

/// Hidden-layer nonlinearity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// max(0, x).
    #[default]
    Relu,
    /// x·σ(x).
    Silu,
    /// max(0.01·x, x) (PyTorch's default slope).
    LeakyRelu,
    /// tanh(x).
    Tanh,
}

impl Activation {
    /// Applies the nonlinearity to one value (SiLU's `exp` and `tanh` are the vectorisable
    /// versions of `nn::simd`, within one and two ulp of the exact values).
    #[inline(always)]
    pub fn scalar(self, x: f32) -> f32 {
        match self {
            Activation::Relu => x.max(0.0),
            Activation::Silu => x / (1.0 + simd::exp(-x)),
            Activation::LeakyRelu => {
                if x > 0.0 {
                    x
                } else {
                    0.01 * x
                }
            }
            Activation::Tanh => simd::tanh(x),
        }
    }

    /// `y = f(z)` element-wise. The match is outside the loop so that each arm is a plain loop
    /// the compiler vectorises (per element it was a tenth of a REPTILE step, measured).
    pub fn apply(self, z: &[f32], y: &mut [f32]) {
        fn each(z: &[f32], y: &mut [f32], f: impl Fn(f32) -> f32) {
            simd::widest(|| {
                for (y, &z) in y.iter_mut().zip(z) {
                    *y = f(z);
                }
            })
        }
        match self {
            Activation::Relu => each(z, y, |x| Activation::Relu.scalar(x)),
            Activation::Silu => each(z, y, |x| Activation::Silu.scalar(x)),
            Activation::LeakyRelu => each(z, y, |x| Activation::LeakyRelu.scalar(x)),
            Activation::Tanh => each(z, y, |x| Activation::Tanh.scalar(x)),
        }
    }

    /// `v = f(v)` in place, the match outside the loop as in [`Activation::apply`].
    pub fn apply_in_place(self, v: &mut [f32]) {
        fn each(v: &mut [f32], f: impl Fn(f32) -> f32) {
            simd::widest(|| {
                for x in v.iter_mut() {
                    *x = f(*x);
                }
            })
        }
        match self {
            Activation::Relu => each(v, |x| Activation::Relu.scalar(x)),
            Activation::Silu => each(v, |x| Activation::Silu.scalar(x)),
            Activation::LeakyRelu => each(v, |x| Activation::LeakyRelu.scalar(x)),
            Activation::Tanh => each(v, |x| Activation::Tanh.scalar(x)),
        }
    }

    /// `g = gy ⊙ f'(z)` element-wise (with `y = f(z)`), the match outside the loop as in
    /// [`Activation::apply`].
    pub fn backprop(self, gy: &[f32], z: &[f32], y: &[f32], g: &mut [f32]) {
        fn each(gy: &[f32], z: &[f32], y: &[f32], g: &mut [f32], d: impl Fn(f32, f32) -> f32) {
            simd::widest(|| {
                for (((g, &gy), &z), &y) in g.iter_mut().zip(gy).zip(z).zip(y) {
                    *g = gy * d(z, y);
                }
            })
        }
        match self {
            Activation::Relu => each(gy, z, y, g, |z, y| Activation::Relu.derivative(z, y)),
            Activation::Silu => each(gy, z, y, g, |z, y| Activation::Silu.derivative(z, y)),
            Activation::LeakyRelu => {
                each(gy, z, y, g, |z, y| Activation::LeakyRelu.derivative(z, y))
            }
            Activation::Tanh => each(gy, z, y, g, |z, y| Activation::Tanh.derivative(z, y)),
        }
    }

    /// The derivative at pre-activation `z`, given also the output `y = f(z)` (tanh's
    /// derivative is cheapest from `y`, silu's needs `z`).
    #[inline(always)]
    pub fn derivative(self, z: f32, y: f32) -> f32 {
        match self {
            Activation::Relu => {
                if z > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            Activation::LeakyRelu => {
                if z > 0.0 {
                    1.0
                } else {
                    0.01
                }
            }
            Activation::Tanh => 1.0 - y * y,
            Activation::Silu => {
                let s = 1.0 / (1.0 + simd::exp(-z));
                s * (1.0 + z * (1.0 - s))
            }
        }
    }
}

/// Draws `n` values uniformly from `[-bound, bound]`.
pub fn uniform(rng: &mut impl Rng, n: usize, bound: f32) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(-bound..=bound)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_finite_differences() {
        for act in [
            Activation::Relu,
            Activation::Silu,
            Activation::LeakyRelu,
            Activation::Tanh,
        ] {
            for z in [-2.3f32, -0.4, 0.3, 1.7] {
                let h = 1e-3f32;
                let fd = (act.scalar(z + h) - act.scalar(z - h)) / (2.0 * h);
                let d = act.derivative(z, act.scalar(z));
                assert!((fd - d).abs() < 1e-3, "{act:?} at {z}: {d} vs {fd}");
            }
        }
    }
}

//! [`Mlp`]: a fully connected network whose parameters live in one flat buffer.

use rand::Rng;

use super::gemm::{Threads, matmul};
use super::tensors::{Named, TensorMap, take};
use super::{Activation, NnError, uniform};

/// A fully connected network `sizes[0] → … → sizes[last]`, the activation after every layer but
/// the last. Parameters are one flat buffer `w0, b0, w1, b1, …`, each weight matrix row-major
/// `(in, out)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    sizes: Vec<usize>,
    activation: Activation,
    params: Vec<f32>,
}

impl Mlp {
    /// A network with PyTorch's default `Linear` initialisation (`U(±1/√fan_in)` for weights and
    /// biases) drawn from `rng`, layer by layer, weights before biases.
    pub fn new(
        sizes: &[usize],
        activation: Activation,
        rng: &mut impl Rng,
    ) -> Result<Self, NnError> {
        let mut net = Self::zeros(sizes, activation)?;
        let mut at = 0;
        for w in sizes.windows(2) {
            let (fan_in, fan_out) = (w[0], w[1]);
            let bound = 1.0 / (fan_in as f32).sqrt();
            let n = fan_in * fan_out + fan_out;
            let wv = uniform(rng, fan_in * fan_out, bound);
            let bv = uniform(rng, fan_out, bound);
            net.params[at..at + fan_in * fan_out].copy_from_slice(&wv);
            net.params[at + fan_in * fan_out..at + n].copy_from_slice(&bv);
            at += n;
        }
        Ok(net)
    }

    /// A network of the given shape with every parameter 0.
    pub fn zeros(sizes: &[usize], activation: Activation) -> Result<Self, NnError> {
        if sizes.len() < 2 || sizes.contains(&0) {
            return Err(NnError::Config(format!(
                "layer sizes must be at least two positive widths, got {sizes:?}"
            )));
        }
        let n = sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum();
        Ok(Self {
            sizes: sizes.to_vec(),
            activation,
            params: vec![0.0; n],
        })
    }

    /// A network of the given shape with the given flat parameters.
    pub fn from_params(
        sizes: &[usize],
        activation: Activation,
        params: Vec<f32>,
    ) -> Result<Self, NnError> {
        let mut net = Self::zeros(sizes, activation)?;
        if params.len() != net.params.len() {
            return Err(NnError::Shape {
                what: "network parameters".into(),
                expected: net.params.len(),
                got: params.len(),
            });
        }
        net.params = params;
        Ok(net)
    }

    /// Layer widths including input and output.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// Hidden nonlinearity.
    pub fn activation(&self) -> Activation {
        self.activation
    }

    /// Number of layers (weight matrices).
    pub fn n_layers(&self) -> usize {
        self.sizes.len() - 1
    }

    /// Input width.
    pub fn input_dim(&self) -> usize {
        self.sizes[0]
    }

    /// Output width.
    pub fn output_dim(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Widest layer (input included).
    pub fn max_width(&self) -> usize {
        self.sizes.iter().copied().max().unwrap_or(0)
    }

    /// Number of parameters.
    pub fn n_params(&self) -> usize {
        self.params.len()
    }

    /// All parameters, flat.
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    /// All parameters, flat and writable.
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// Offsets of layer `i`'s weights and bias in the flat buffer.
    pub fn offsets(&self, i: usize) -> (usize, usize) {
        let at: usize = self.sizes[..=i]
            .windows(2)
            .map(|w| w[0] * w[1] + w[1])
            .sum();
        (at, at + self.sizes[i] * self.sizes[i + 1])
    }

    /// Layer `i`'s `(in, out)` weights.
    pub fn weight(&self, i: usize) -> &[f32] {
        let (w, b) = self.offsets(i);
        &self.params[w..b]
    }

    /// Layer `i`'s bias.
    pub fn bias(&self, i: usize) -> &[f32] {
        let (_, b) = self.offsets(i);
        &self.params[b..b + self.sizes[i + 1]]
    }

    /// Multiply-add FLOPs of one row's forward pass (2 per weight).
    pub fn flops_per_row(&self) -> usize {
        self.sizes.windows(2).map(|w| 2 * w[0] * w[1]).sum()
    }

    /// Forward pass on `rows` rows of `x` (`rows × input_dim`), returning `rows × output_dim`.
    /// For occasional use (it allocates); training goes through [`super::Tape`].
    pub fn forward(&self, x: &[f32], rows: usize) -> Vec<f32> {
        assert_eq!(x.len(), rows * self.input_dim(), "Mlp::forward: input size");
        let mut src = x.to_vec();
        let mut dst = Vec::new();
        for i in 0..self.n_layers() {
            let (din, dout) = (self.sizes[i], self.sizes[i + 1]);
            dst.clear();
            for _ in 0..rows {
                dst.extend_from_slice(self.bias(i));
            }
            matmul(
                rows,
                dout,
                din,
                &mut dst,
                1.0,
                &src,
                false,
                self.weight(i),
                false,
                Threads::Auto,
            );
            if i + 1 < self.n_layers() {
                let act = self.activation;
                act.apply_in_place(&mut dst);
            }
            std::mem::swap(&mut src, &mut dst);
        }
        src
    }

    /// Named parameter tensors (`{prefix}.w{i}` of shape `(in, out)`, `{prefix}.b{i}` of shape
    /// `(out,)`), for safetensors files ([`super::tensors::serialize`]).
    pub fn named_tensors(&self, prefix: &str) -> Vec<Named> {
        let mut out = Vec::new();
        for i in 0..self.n_layers() {
            let (din, dout) = (self.sizes[i], self.sizes[i + 1]);
            out.push((
                format!("{prefix}.w{i}"),
                vec![din, dout],
                self.weight(i).to_vec(),
            ));
            out.push((format!("{prefix}.b{i}"), vec![dout], self.bias(i).to_vec()));
        }
        out
    }

    /// Loads parameters saved by [`Mlp::named_tensors`] from `tensors`, checking every name and
    /// shape (the tensors used are taken out of the map).
    pub fn load_named(&mut self, tensors: &mut TensorMap, prefix: &str) -> Result<(), NnError> {
        for i in 0..self.n_layers() {
            let (din, dout) = (self.sizes[i], self.sizes[i + 1]);
            let (wo, bo) = self.offsets(i);
            let w = take(tensors, &format!("{prefix}.w{i}"), &[din, dout])?;
            let b = take(tensors, &format!("{prefix}.b{i}"), &[dout])?;
            self.params[wo..bo].copy_from_slice(&w);
            self.params[bo..bo + dout].copy_from_slice(&b);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    #[test]
    fn same_seed_same_weights_and_layout() {
        let a = Mlp::new(&[3, 8, 2], Activation::Relu, &mut StdRng::seed_from_u64(7)).unwrap();
        let b = Mlp::new(&[3, 8, 2], Activation::Relu, &mut StdRng::seed_from_u64(7)).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.n_params(), 3 * 8 + 8 + 8 * 2 + 2);
        assert_eq!(a.offsets(1), (32, 48));
        assert_eq!(a.weight(1).len(), 16);
        assert_eq!(a.bias(1).len(), 2);
        assert!(a.weight(0).iter().all(|w| w.abs() <= 1.0 / 3f32.sqrt()));
        assert!(Mlp::zeros(&[3], Activation::Relu).is_err());
        assert!(Mlp::zeros(&[3, 0, 1], Activation::Relu).is_err());
        assert!(Mlp::from_params(&[2, 1], Activation::Relu, vec![0.0; 2]).is_err());
    }

    #[test]
    fn forward_matches_a_row_by_row_evaluation() {
        let net = Mlp::new(&[3, 5, 2], Activation::Tanh, &mut StdRng::seed_from_u64(1)).unwrap();
        let x: Vec<f32> = (0..12).map(|i| (i as f32 * 0.3).sin()).collect();
        let y = net.forward(&x, 4);
        for r in 0..4 {
            let mut h = net.bias(0).to_vec();
            for (j, hj) in h.iter_mut().enumerate() {
                for i in 0..3 {
                    *hj += x[r * 3 + i] * net.weight(0)[i * 5 + j];
                }
                *hj = hj.tanh();
            }
            for k in 0..2 {
                let mut o = net.bias(1)[k];
                for (j, hj) in h.iter().enumerate() {
                    o += hj * net.weight(1)[j * 2 + k];
                }
                assert!((o - y[r * 2 + k]).abs() < 1e-5);
            }
        }
    }
}

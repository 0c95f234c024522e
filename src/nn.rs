//! Small neural-network building blocks on candle, initialised from a seeded generator.
//!
//! candle's CPU device cannot be seeded, so weights are drawn here with a [`rand`] generator the
//! caller owns: the same seed gives bit-identical networks and, with the same data order,
//! bit-identical training. Weights are stored as `(in, out)` so a layer is `x·W + b`.

use candle_core::{DType, Device, Tensor, Var};
use rand::Rng;
use serde::{Deserialize, Serialize};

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
    /// Applies the nonlinearity to a tensor (differentiable).
    pub fn forward(self, x: &Tensor) -> candle_core::Result<Tensor> {
        match self {
            Activation::Relu => x.relu(),
            Activation::Silu => candle_nn::ops::silu(x),
            Activation::LeakyRelu => candle_nn::ops::leaky_relu(x, 0.01),
            Activation::Tanh => x.tanh(),
        }
    }

    /// Applies the nonlinearity to one value (used by the fused inference path).
    #[inline(always)]
    pub fn scalar(self, x: f32) -> f32 {
        match self {
            Activation::Relu => x.max(0.0),
            Activation::Silu => x / (1.0 + (-x).exp()),
            Activation::LeakyRelu => {
                if x > 0.0 {
                    x
                } else {
                    0.01 * x
                }
            }
            Activation::Tanh => x.tanh(),
        }
    }
}

/// Draws `n` values uniformly from `[-bound, bound]`.
pub fn uniform(rng: &mut impl Rng, n: usize, bound: f32) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(-bound..=bound)).collect()
}

/// A fully connected network: `sizes[0] → … → sizes[last]`, activation after every layer but the
/// last. Parameters are candle [`Var`]s in a fixed order (`w0, b0, w1, b1, …`).
#[derive(Debug, Clone)]
pub struct Mlp {
    /// Layer widths including input and output.
    pub sizes: Vec<usize>,
    /// Hidden nonlinearity.
    pub activation: Activation,
    /// `(in, out)` weight matrices.
    pub weights: Vec<Var>,
    /// `(out,)` biases.
    pub biases: Vec<Var>,
}

impl Mlp {
    /// A network with PyTorch's default `Linear` initialisation (`U(±1/√fan_in)` for weights
    /// and biases) drawn from `rng`.
    pub fn new(
        sizes: &[usize],
        activation: Activation,
        rng: &mut impl Rng,
        device: &Device,
    ) -> candle_core::Result<Self> {
        let mut weights = Vec::new();
        let mut biases = Vec::new();
        for w in sizes.windows(2) {
            let (fan_in, fan_out) = (w[0], w[1]);
            let bound = 1.0 / (fan_in as f32).sqrt();
            let wt = Tensor::from_vec(
                uniform(rng, fan_in * fan_out, bound),
                (fan_in, fan_out),
                device,
            )?;
            let bt = Tensor::from_vec(uniform(rng, fan_out, bound), fan_out, device)?;
            weights.push(Var::from_tensor(&wt)?);
            biases.push(Var::from_tensor(&bt)?);
        }
        Ok(Self {
            sizes: sizes.to_vec(),
            activation,
            weights,
            biases,
        })
    }

    /// Input width.
    pub fn input_dim(&self) -> usize {
        self.sizes[0]
    }

    /// Output width.
    pub fn output_dim(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Forward pass on a `(batch, in)` tensor.
    pub fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let mut h = x.clone();
        let last = self.weights.len() - 1;
        for (i, (w, b)) in self.weights.iter().zip(&self.biases).enumerate() {
            h = h.matmul(w.as_tensor())?.broadcast_add(b.as_tensor())?;
            if i < last {
                h = self.activation.forward(&h)?;
            }
        }
        Ok(h)
    }

    /// All parameters in order `w0, b0, w1, b1, …`.
    pub fn vars(&self) -> Vec<Var> {
        self.weights
            .iter()
            .zip(&self.biases)
            .flat_map(|(w, b)| [w.clone(), b.clone()])
            .collect()
    }

    /// Copies of the current parameter values, in [`Mlp::vars`] order.
    pub fn snapshot(&self) -> candle_core::Result<Vec<Tensor>> {
        self.vars().iter().map(|v| v.as_tensor().copy()).collect()
    }

    /// Overwrites the parameters with `values` (in [`Mlp::vars`] order).
    pub fn load(&self, values: &[Tensor]) -> candle_core::Result<()> {
        for (v, t) in self.vars().iter().zip(values) {
            v.set(t)?;
        }
        Ok(())
    }

    /// A deep copy with its own parameters.
    pub fn deep_clone(&self) -> candle_core::Result<Self> {
        let copy = |vs: &[Var]| -> candle_core::Result<Vec<Var>> {
            vs.iter()
                .map(|v| Var::from_tensor(&v.as_tensor().copy()?))
                .collect()
        };
        Ok(Self {
            sizes: self.sizes.clone(),
            activation: self.activation,
            weights: copy(&self.weights)?,
            biases: copy(&self.biases)?,
        })
    }

    /// Named parameter tensors (`{prefix}.w{i}`, `{prefix}.b{i}`) for safetensors files.
    pub fn named_tensors(&self, prefix: &str) -> Vec<(String, Tensor)> {
        let mut out = Vec::new();
        for (i, (w, b)) in self.weights.iter().zip(&self.biases).enumerate() {
            out.push((format!("{prefix}.w{i}"), w.as_tensor().clone()));
            out.push((format!("{prefix}.b{i}"), b.as_tensor().clone()));
        }
        out
    }

    /// Loads parameters saved by [`Mlp::named_tensors`], checking every shape.
    pub fn load_named(
        &self,
        tensors: &std::collections::HashMap<String, Tensor>,
        prefix: &str,
    ) -> Result<(), String> {
        for (i, (w, b)) in self.weights.iter().zip(&self.biases).enumerate() {
            for (name, var) in [(format!("{prefix}.w{i}"), w), (format!("{prefix}.b{i}"), b)] {
                let t = tensors
                    .get(&name)
                    .ok_or_else(|| format!("tensor `{name}` is missing"))?;
                if t.dims() != var.dims() {
                    return Err(format!(
                        "tensor `{name}` has shape {:?}, expected {:?}",
                        t.dims(),
                        var.dims()
                    ));
                }
                let t = t.to_dtype(DType::F32).map_err(|e| e.to_string())?;
                var.set(&t).map_err(|e| e.to_string())?;
            }
        }
        Ok(())
    }
}

/// Stochastic gradient descent with (PyTorch-style) momentum over a list of [`Var`]s.
///
/// candle-nn's `SGD` has no momentum, which REPTILE's inner loop uses (0.9 in the paper's code).
#[derive(Debug)]
pub struct SgdMomentum {
    vars: Vec<Var>,
    velocity: Vec<Option<Tensor>>,
    /// Learning rate.
    pub lr: f64,
    /// Momentum coefficient.
    pub momentum: f64,
}

impl SgdMomentum {
    /// An optimiser over `vars`.
    pub fn new(vars: Vec<Var>, lr: f64, momentum: f64) -> Self {
        let velocity = vec![None; vars.len()];
        Self {
            vars,
            velocity,
            lr,
            momentum,
        }
    }

    /// Clears the momentum buffers (a new inner loop).
    pub fn reset(&mut self) {
        self.velocity.iter_mut().for_each(|v| *v = None);
    }

    /// One step on the gradients of `loss`.
    pub fn backward_step(&mut self, loss: &Tensor) -> candle_core::Result<()> {
        let grads = loss.backward()?;
        for (var, vel) in self.vars.iter().zip(self.velocity.iter_mut()) {
            let Some(g) = grads.get(var.as_tensor()) else {
                continue;
            };
            let v = match vel.take() {
                Some(v) if self.momentum != 0.0 => ((v * self.momentum)? + g)?,
                _ => g.clone(),
            };
            var.set(&(var.as_tensor() - (&v * self.lr)?)?)?;
            *vel = Some(v);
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
    fn same_seed_same_weights() {
        let d = Device::Cpu;
        let a = Mlp::new(
            &[3, 8, 2],
            Activation::Relu,
            &mut StdRng::seed_from_u64(7),
            &d,
        )
        .unwrap();
        let b = Mlp::new(
            &[3, 8, 2],
            Activation::Relu,
            &mut StdRng::seed_from_u64(7),
            &d,
        )
        .unwrap();
        let wa: Vec<f32> = a.weights[0].flatten_all().unwrap().to_vec1().unwrap();
        let wb: Vec<f32> = b.weights[0].flatten_all().unwrap().to_vec1().unwrap();
        assert_eq!(wa, wb);
    }

    #[test]
    fn sgd_fits_a_line() {
        let d = Device::Cpu;
        let mut rng = StdRng::seed_from_u64(1);
        let net = Mlp::new(&[1, 16, 1], Activation::Tanh, &mut rng, &d).unwrap();
        let xs: Vec<f32> = (0..32).map(|i| i as f32 / 16.0 - 1.0).collect();
        let ys: Vec<f32> = xs.iter().map(|x| 0.5 * x + 0.2).collect();
        let x = Tensor::from_vec(xs, (32, 1), &d).unwrap();
        let y = Tensor::from_vec(ys, (32, 1), &d).unwrap();
        let mut opt = SgdMomentum::new(net.vars(), 0.05, 0.9);
        let loss0 = candle_nn::loss::mse(&net.forward(&x).unwrap(), &y)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        for _ in 0..200 {
            let loss = candle_nn::loss::mse(&net.forward(&x).unwrap(), &y).unwrap();
            opt.backward_step(&loss).unwrap();
        }
        let loss1 = candle_nn::loss::mse(&net.forward(&x).unwrap(), &y)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!(loss1 < 0.05 * loss0, "{loss0} -> {loss1}");
    }

    #[test]
    fn scalar_activation_matches_tensor() {
        let d = Device::Cpu;
        let xs = [-2.0f32, -0.3, 0.0, 0.7, 3.0];
        let t = Tensor::new(&xs, &d).unwrap();
        for act in [
            Activation::Relu,
            Activation::Silu,
            Activation::LeakyRelu,
            Activation::Tanh,
        ] {
            let y: Vec<f32> = act.forward(&t).unwrap().to_vec1().unwrap();
            for (x, y) in xs.iter().zip(y) {
                assert!((act.scalar(*x) - y).abs() < 1e-6, "{act:?} {x}");
            }
        }
    }
}

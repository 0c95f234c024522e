//! The project's networks as candle tensors (feature `candle`): the reference the fused
//! trainer is tested against, and the way to candle's other devices (its `cuda` feature).
//!
//! [`CandleMlp`] holds the same parameters as a [`super::Mlp`] as candle [`Var`]s (weights
//! `(in, out)`, so a layer is `x·W + b`); [`CandleMlp::from_mlp`] and [`CandleMlp::to_mlp`]
//! convert without loss. [`CandleSgd`] is SGD with PyTorch-style momentum over `Var`s.

use candle_core::{Device, Tensor, Var};

use super::{Activation, Mlp, NnError};

/// Applies `act` to a tensor (differentiable).
pub fn activation_forward(act: Activation, x: &Tensor) -> candle_core::Result<Tensor> {
    match act {
        Activation::Relu => x.relu(),
        Activation::Silu => candle_nn::ops::silu(x),
        Activation::LeakyRelu => candle_nn::ops::leaky_relu(x, 0.01),
        Activation::Tanh => x.tanh(),
    }
}

/// A fully connected network: `sizes[0] → … → sizes[last]`, activation after every layer but the
/// last. Parameters are candle [`Var`]s in a fixed order (`w0, b0, w1, b1, …`).
#[derive(Debug, Clone)]
pub struct CandleMlp {
    /// Layer widths including input and output.
    pub sizes: Vec<usize>,
    /// Hidden nonlinearity.
    pub activation: Activation,
    /// `(in, out)` weight matrices.
    pub weights: Vec<Var>,
    /// `(out,)` biases.
    pub biases: Vec<Var>,
}

impl CandleMlp {
    /// The candle copy of `net`, on `device`.
    pub fn from_mlp(net: &Mlp, device: &Device) -> candle_core::Result<Self> {
        let mut weights = Vec::new();
        let mut biases = Vec::new();
        let sizes = net.sizes();
        for i in 0..net.n_layers() {
            let w = Tensor::from_slice(net.weight(i), (sizes[i], sizes[i + 1]), device)?;
            let b = Tensor::from_slice(net.bias(i), sizes[i + 1], device)?;
            weights.push(Var::from_tensor(&w)?);
            biases.push(Var::from_tensor(&b)?);
        }
        Ok(Self {
            sizes: sizes.to_vec(),
            activation: net.activation(),
            weights,
            biases,
        })
    }

    /// The parameters back as an [`Mlp`].
    pub fn to_mlp(&self) -> Result<Mlp, NnError> {
        let mut params = Vec::new();
        let err = |e: candle_core::Error| NnError::Config(e.to_string());
        for (w, b) in self.weights.iter().zip(&self.biases) {
            params.extend(
                w.as_tensor()
                    .flatten_all()
                    .and_then(|t| t.to_vec1::<f32>())
                    .map_err(err)?,
            );
            params.extend(b.as_tensor().to_vec1::<f32>().map_err(err)?);
        }
        Mlp::from_params(&self.sizes, self.activation, params)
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
                h = activation_forward(self.activation, &h)?;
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

    /// Copies of the current parameter values, in [`CandleMlp::vars`] order.
    pub fn snapshot(&self) -> candle_core::Result<Vec<Tensor>> {
        self.vars().iter().map(|v| v.as_tensor().copy()).collect()
    }

    /// Overwrites the parameters with `values` (in [`CandleMlp::vars`] order).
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
}

/// Stochastic gradient descent with (PyTorch-style) momentum over a list of [`Var`]s.
///
/// candle-nn's `SGD` has no momentum, which REPTILE's inner loop uses (0.9 in the paper's code).
#[derive(Debug)]
pub struct CandleSgd {
    vars: Vec<Var>,
    velocity: Vec<Option<Tensor>>,
    /// Learning rate.
    pub lr: f64,
    /// Momentum coefficient.
    pub momentum: f64,
}

impl CandleSgd {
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
    fn conversion_round_trips_and_forward_agrees() {
        let d = Device::Cpu;
        for act in [
            Activation::Relu,
            Activation::Silu,
            Activation::LeakyRelu,
            Activation::Tanh,
        ] {
            let net = Mlp::new(&[3, 8, 2], act, &mut StdRng::seed_from_u64(7)).unwrap();
            let c = CandleMlp::from_mlp(&net, &d).unwrap();
            assert_eq!(c.to_mlp().unwrap(), net);
            let xs: Vec<f32> = (0..15).map(|i| (i as f32 * 0.41).sin() * 2.0).collect();
            let x = Tensor::from_vec(xs.clone(), (5, 3), &d).unwrap();
            let yc: Vec<f32> = c
                .forward(&x)
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1()
                .unwrap();
            for (a, b) in yc.iter().zip(net.forward(&xs, 5)) {
                assert!((a - b).abs() < 1e-5, "{act:?}: {a} vs {b}");
            }
        }
    }
}

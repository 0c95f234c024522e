//! In-place optimisers over flat parameter buffers.

use rayon::prelude::*;

use super::simd::widest;

/// Buffers at least this long are updated by rayon's pool in chunks of this size (element-wise
/// work, so the result does not depend on the thread count).
const PAR_CHUNK: usize = 1 << 15;

/// Stochastic gradient descent with PyTorch-style momentum: `v ← μ·v + g`, `θ ← θ − lr·v`.
///
/// The velocity can receive gradients directly from [`super::Tape::backward`] (pass
/// [`SgdMomentum::velocity_mut`] as the parameter gradient with `keep = momentum`), which saves
/// a pass over a separate gradient buffer; [`SgdMomentum::apply`] then moves the parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct SgdMomentum {
    /// Learning rate.
    pub lr: f32,
    /// Momentum coefficient μ.
    pub momentum: f32,
    velocity: Vec<f32>,
}

impl SgdMomentum {
    /// An optimiser for `n` parameters with zero velocity.
    pub fn new(n: usize, lr: f32, momentum: f32) -> Self {
        Self {
            lr,
            momentum,
            velocity: vec![0.0; n],
        }
    }

    /// Clears the velocity (a new inner loop); the first step then uses the plain gradient.
    pub fn reset(&mut self) {
        self.velocity.fill(0.0);
    }

    /// The velocity, to be filled as `μ·v + g` by the caller.
    pub fn velocity_mut(&mut self) -> &mut [f32] {
        &mut self.velocity
    }

    /// The velocity.
    pub fn velocity(&self) -> &[f32] {
        &self.velocity
    }

    /// `θ ← θ − lr·v` (after the velocity was updated).
    pub fn apply(&self, params: &mut [f32]) {
        assert_eq!(
            params.len(),
            self.velocity.len(),
            "SgdMomentum: parameter count"
        );
        let lr = self.lr;
        for_chunks2(params, &self.velocity, |p, v| {
            widest(|| {
                for (p, v) in p.iter_mut().zip(v) {
                    *p -= lr * v;
                }
            })
        });
    }

    /// One full step from a separate gradient: `v ← μ·v + g`, then `θ ← θ − lr·v`.
    pub fn step(&mut self, params: &mut [f32], grad: &[f32]) {
        assert_eq!(
            grad.len(),
            self.velocity.len(),
            "SgdMomentum: gradient size"
        );
        let mu = self.momentum;
        widest(|| {
            for (v, g) in self.velocity.iter_mut().zip(grad) {
                *v = mu * *v + g;
            }
        });
        self.apply(params);
    }
}

/// The moments and step count of an [`Adam`] optimiser: plain data, saved with a checkpoint so
/// a resumed run continues exactly. While `step` is 0 the moments count as zero whatever they
/// hold.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AdamState {
    /// Steps taken (the bias correction's `t`).
    pub step: u64,
    /// First moments.
    pub m: Vec<f32>,
    /// Second moments.
    pub v: Vec<f32>,
}

/// Adam (Kingma & Ba) without weight decay, as PyTorch's `Adam` and candle-nn's `AdamW` with
/// `weight_decay = 0`: `m ← β₁m + (1−β₁)g`, `v ← β₂v + (1−β₂)g²`,
/// `θ ← θ − lr·m̂/(√v̂ + ε)` with the bias-corrected `m̂`, `v̂`.
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    /// Learning rate.
    pub lr: f64,
    /// β₁. Default 0.9.
    pub beta1: f64,
    /// β₂. Default 0.999.
    pub beta2: f64,
    /// ε. Default 1e-8.
    pub eps: f64,
    /// Moments and step count.
    pub state: AdamState,
}

impl Adam {
    /// An optimiser for `n` parameters with zero moments and the usual betas and ε.
    pub fn new(n: usize, lr: f64) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            state: AdamState {
                step: 0,
                m: vec![0.0; n],
                v: vec![0.0; n],
            },
        }
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.state.m.len()
    }

    /// Whether the optimiser has no parameter.
    pub fn is_empty(&self) -> bool {
        self.state.m.is_empty()
    }

    /// A fresh start: step count 0. The moments are not cleared (the next step overwrites
    /// them without reading, see [`AdamState`]), which saves two passes over them per
    /// adaptation.
    pub fn reset(&mut self) {
        self.state.step = 0;
    }

    /// Replaces the state (from a checkpoint), checking its size.
    pub fn set_state(&mut self, state: AdamState) -> Result<(), String> {
        if state.m.len() != self.len() || state.v.len() != self.len() {
            return Err(format!(
                "Adam moments of {} / {} values for {} parameters",
                state.m.len(),
                state.v.len(),
                self.len()
            ));
        }
        self.state = state;
        Ok(())
    }

    /// One step on `params` with gradient `grad`.
    pub fn step(&mut self, params: &mut [f32], grad: &[f32]) {
        let n = self.len();
        assert!(params.len() == n && grad.len() == n, "Adam: sizes");
        self.state.step += 1;
        let t = self.state.step as i32;
        // Coefficients are formed in f64 and rounded once, as PyTorch and candle do.
        let (b1, c1) = (self.beta1 as f32, (1.0 - self.beta1) as f32);
        let (b2, c2) = (self.beta2 as f32, (1.0 - self.beta2) as f32);
        let scale_m = (1.0 / (1.0 - self.beta1.powi(t))) as f32;
        let scale_v = (1.0 / (1.0 - self.beta2.powi(t))) as f32;
        let (lr, eps) = (self.lr as f32, self.eps as f32);
        // The first step writes the moments without reading them (they count as zero): the
        // same values as `0·β + g·c`, one pass less over each.
        let first = t == 1;
        let update = |p: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32]| {
            widest(|| {
                for (((p, m), v), g) in p.iter_mut().zip(m.iter_mut()).zip(v.iter_mut()).zip(g) {
                    if first {
                        *m = g * c1;
                        *v = (g * g) * c2;
                    } else {
                        *m = *m * b1 + g * c1;
                        *v = *v * b2 + (g * g) * c2;
                    }
                    *p -= (*m * scale_m) / ((*v * scale_v).sqrt() + eps) * lr;
                }
            })
        };
        let AdamState { m, v, .. } = &mut self.state;
        if n < 2 * PAR_CHUNK {
            update(params, m, v, grad);
        } else {
            params
                .par_chunks_mut(PAR_CHUNK)
                .zip(m.par_chunks_mut(PAR_CHUNK))
                .zip(v.par_chunks_mut(PAR_CHUNK))
                .zip(grad.par_chunks(PAR_CHUNK))
                .for_each(|(((p, m), v), g)| update(p, m, v, g));
        }
    }
}

/// Runs `f` over matching chunks of `a` and `b`, on rayon's pool when they are long.
fn for_chunks2(a: &mut [f32], b: &[f32], f: impl Fn(&mut [f32], &[f32]) + Sync) {
    if a.len() < 2 * PAR_CHUNK {
        f(a, b);
    } else {
        a.par_chunks_mut(PAR_CHUNK)
            .zip(b.par_chunks(PAR_CHUNK))
            .for_each(|(a, b)| f(a, b));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sgd_momentum_matches_the_recurrence() {
        let mut opt = SgdMomentum::new(1, 0.1, 0.9);
        let mut p = [1.0f32];
        opt.step(&mut p, &[2.0]);
        assert!(
            (p[0] - 0.8).abs() < 1e-6,
            "first step uses the plain gradient"
        );
        opt.step(&mut p, &[1.0]);
        // v = 0.9·2 + 1 = 2.8
        assert!((p[0] - (0.8 - 0.28)).abs() < 1e-6);
        opt.reset();
        assert_eq!(opt.velocity(), &[0.0]);
    }

    #[test]
    fn adam_first_step_moves_by_lr_and_state_round_trips() {
        let mut opt = Adam::new(2, 0.01);
        let mut p = [0.0f32, 1.0];
        opt.step(&mut p, &[3.0, -0.5]);
        // Bias correction makes the first step ±lr whatever the gradient's size.
        assert!(
            (p[0] + 0.01).abs() < 1e-6 && (p[1] - 1.01).abs() < 1e-6,
            "{p:?}"
        );
        let saved = opt.state.clone();
        let mut q = p;
        opt.step(&mut p, &[1.0, 1.0]);
        let mut other = Adam::new(2, 0.01);
        other.set_state(saved).unwrap();
        other.step(&mut q, &[1.0, 1.0]);
        assert_eq!(p, q);
        assert!(other.set_state(AdamState::default()).is_err());
        // After a reset the old moments no longer count: the same step as a fresh optimiser.
        other.reset();
        let mut fresh = Adam::new(2, 0.01);
        let (mut a, mut b) = ([0.3f32, -0.2], [0.3f32, -0.2]);
        other.step(&mut a, &[0.7, -1.1]);
        fresh.step(&mut b, &[0.7, -1.1]);
        assert_eq!(a, b);
        assert_eq!(other.state, fresh.state);
    }

    #[test]
    fn chunked_updates_equal_serial_ones() {
        let n = 5 * PAR_CHUNK + 17;
        let g: Vec<f32> = (0..n)
            .map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0)
            .collect();
        let mut a = Adam::new(n, 1e-3);
        let mut p = vec![0.5f32; n];
        a.step(&mut p, &g);
        a.step(&mut p, &g);
        let mut serial = vec![0.5f32; n];
        for (chunk, gc) in serial.chunks_mut(7).zip(g.chunks(7)) {
            let mut b = Adam::new(chunk.len(), 1e-3);
            b.step(chunk, gc);
            b.step(chunk, gc);
        }
        assert_eq!(p, serial);
    }
}

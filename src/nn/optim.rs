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
        let k = self.advance();
        let AdamState { m, v, .. } = &mut self.state;
        let update = |p: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32]| {
            widest(|| {
                for (((p, m), v), g) in p.iter_mut().zip(m.iter_mut()).zip(v.iter_mut()).zip(g) {
                    *p -= k.delta(m, v, *g);
                }
            })
        };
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

    /// One step from parameters `from` into `params` (`params ← from − Δ`): the same values as
    /// copying `from` into `params` and calling [`Adam::step`], one pass over the parameters less
    /// (online adaptation starts every control step from `θ*` this way).
    pub fn step_from(&mut self, from: &[f32], params: &mut [f32], grad: &[f32]) {
        let n = self.len();
        assert!(
            from.len() == n && params.len() == n && grad.len() == n,
            "Adam: sizes"
        );
        let k = self.advance();
        let AdamState { m, v, .. } = &mut self.state;
        let update = |f: &[f32], p: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32]| {
            widest(|| {
                for ((((f, p), m), v), g) in f
                    .iter()
                    .zip(p.iter_mut())
                    .zip(m.iter_mut())
                    .zip(v.iter_mut())
                    .zip(g)
                {
                    *p = *f - k.delta(m, v, *g);
                }
            })
        };
        if n < 2 * PAR_CHUNK {
            update(from, params, m, v, grad);
        } else {
            from.par_chunks(PAR_CHUNK)
                .zip(params.par_chunks_mut(PAR_CHUNK))
                .zip(m.par_chunks_mut(PAR_CHUNK))
                .zip(v.par_chunks_mut(PAR_CHUNK))
                .zip(grad.par_chunks(PAR_CHUNK))
                .for_each(|((((f, p), m), v), g)| update(f, p, m, v, g));
        }
    }

    /// Counts a step and returns its coefficients.
    fn advance(&mut self) -> AdamCoefficients {
        self.state.step += 1;
        let t = self.state.step as i32;
        // Coefficients are formed in f64 and rounded once, as PyTorch and candle do.
        AdamCoefficients {
            b1: self.beta1 as f32,
            c1: (1.0 - self.beta1) as f32,
            b2: self.beta2 as f32,
            c2: (1.0 - self.beta2) as f32,
            scale_m: (1.0 / (1.0 - self.beta1.powi(t))) as f32,
            scale_v: (1.0 / (1.0 - self.beta2.powi(t))) as f32,
            lr: self.lr as f32,
            eps: self.eps as f32,
            first: t == 1,
        }
    }
}

/// The `f32` coefficients of one Adam step.
#[derive(Clone, Copy)]
struct AdamCoefficients {
    b1: f32,
    c1: f32,
    b2: f32,
    c2: f32,
    scale_m: f32,
    scale_v: f32,
    lr: f32,
    eps: f32,
    /// The first step writes the moments without reading them (they count as zero): the same
    /// values as `0·β + g·c`, one pass less over each.
    first: bool,
}

impl AdamCoefficients {
    /// Updates one parameter's moments and returns its step `lr·m̂/(√v̂ + ε)`.
    #[inline(always)]
    fn delta(self, m: &mut f32, v: &mut f32, g: f32) -> f32 {
        if self.first {
            *m = g * self.c1;
            *v = (g * g) * self.c2;
        } else {
            *m = *m * self.b1 + g * self.c1;
            *v = *v * self.b2 + (g * g) * self.c2;
        }
        (*m * self.scale_m) / ((*v * self.scale_v).sqrt() + self.eps) * self.lr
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
    fn a_step_from_other_parameters_equals_a_copy_and_a_step() {
        for n in [5, 3 * PAR_CHUNK + 5] {
            let g: Vec<f32> = (0..n).map(|i| ((i * 31) % 17) as f32 / 8.0 - 1.0).collect();
            let from: Vec<f32> = (0..n).map(|i| (i % 7) as f32 * 0.1).collect();
            let (mut a, mut b) = (Adam::new(n, 1e-2), Adam::new(n, 1e-2));
            let mut copied = from.clone();
            a.step(&mut copied, &g);
            let mut moved = vec![f32::NAN; n];
            b.step_from(&from, &mut moved, &g);
            assert_eq!(copied, moved);
            // And again from a state with moments.
            a.step(&mut copied, &from);
            let start = moved.clone();
            b.step_from(&start, &mut moved, &from);
            assert_eq!(copied, moved);
            assert_eq!(a.state, b.state);
        }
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

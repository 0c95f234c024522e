//! [`Tape`]: the fused trainer's forward pass (keeping activations) and backward pass (GEMMs).

use super::Mlp;
use super::gemm::{Threads, matmul};

/// Where [`Tape::backward`] writes its gradients. Parameter and tail gradients are accumulated
/// as `buffer = keep·buffer + ∂L/∂·` (so SGD's momentum buffer can receive them directly with
/// `keep = μ`, or a plain gradient buffer with `keep = 0`); the input gradient is overwritten.
#[derive(Debug, Default)]
pub struct Grads<'a> {
    /// Gradient of the flat parameters (same layout as [`Mlp::params`]); `None` skips the weight
    /// GEMMs (only the tail or input gradient is wanted).
    pub params: Option<&'a mut [f32]>,
    /// Gradient of the tail appended to every input row (the ENN's embedding).
    pub tail: Option<&'a mut [f32]>,
    /// Gradient of the input rows (`rows × (input_dim − tail length)`).
    pub input: Option<&'a mut [f32]>,
    /// Factor on the old content of `params` and `tail`.
    pub keep: f32,
}

/// Activations of one forward pass and the scratch of its backward pass, sized on first use and
/// reused, so a training step allocates nothing. One tape serves one network shape at a time
/// (a different shape or more rows just grows the buffers).
#[derive(Debug, Clone)]
pub struct Tape {
    rows: usize,
    out_len: usize,
    threads: Threads,
    /// Pre-activations of every layer (`rows × out_l`); the last one is the output.
    z: Vec<Vec<f32>>,
    /// Activations of every hidden layer.
    y: Vec<Vec<f32>>,
    gz: Vec<f32>,
    gy: Vec<f32>,
    colsum: Vec<f32>,
    bias0: Vec<f32>,
}

impl Default for Tape {
    fn default() -> Self {
        Self::new()
    }
}

/// Mean squared error of `pred` against `target`, writing `∂L/∂pred = 2(pred − target)/N` into
/// `grad`; returns the loss.
pub fn mse_grad(pred: &[f32], target: &[f32], grad: &mut [f32]) -> f32 {
    assert!(
        pred.len() == target.len() && grad.len() >= pred.len(),
        "mse_grad: sizes"
    );
    let n = pred.len().max(1) as f32;
    let mut sum = 0.0f64;
    for ((g, p), t) in grad.iter_mut().zip(pred).zip(target) {
        let d = p - t;
        sum += f64::from(d * d);
        *g = 2.0 * d / n;
    }
    (sum / f64::from(n)) as f32
}

/// Soft bounds of a Gaussian head's log-variance (PETS): the raw output `r` becomes
/// `v = max − softplus(max − r)`, then `min + softplus(v − min)`, smooth and inside
/// `(min, max)` (up to softplus's tail), so the variance can neither vanish nor explode where
/// the data says nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogVarBounds {
    /// Upper bound of the log-variance.
    pub max: f32,
    /// Lower bound of the log-variance.
    pub min: f32,
}

impl LogVarBounds {
    /// PETS's initial bounds, for unit-variance targets: log-variance in (−10, 0.5).
    pub const PETS: LogVarBounds = LogVarBounds {
        max: 0.5,
        min: -10.0,
    };

    /// The bounded log-variance of raw output `r` and its derivative `dv/dr`.
    pub fn apply(self, r: f32) -> (f32, f32) {
        let (a, da) = softplus(self.max - r);
        let v = self.max - a;
        let (b, db) = softplus(v - self.min);
        // dv/dr = σ(max − r) (from the first softplus), then σ(v − min).
        (self.min + b, da * db)
    }
}

/// `softplus(x) = ln(1 + eˣ)` and its derivative `σ(x)`, stable for large |x|.
fn softplus(x: f32) -> (f32, f32) {
    let sig = 1.0 / (1.0 + (-x).exp());
    let sp = if x > 20.0 {
        x
    } else if x < -20.0 {
        x.exp()
    } else {
        x.exp().ln_1p()
    };
    (sp, sig)
}

/// Gaussian negative log-likelihood of `target` (`rows × d`) under a head whose rows of `pred`
/// are `[μ (d), raw log-variance (d)]`, the log-variance soft-bounded by `bounds`: the mean over
/// the `rows × d` outputs of `(μ − y)²·e^(−v) + v` (twice the NLL without its constant), as
/// PETS trains its members. Returns this loss.
///
/// With `grad` (`rows × 2d`) it receives the gradient of the β-NLL (Seitzer et al. 2022): each
/// output's term weighted by `σ^(2β) = e^(βv)`, the weight held constant (a stopped gradient).
/// `beta = 0` is the plain NLL's gradient; `beta = 1` gives the mean the mean-squared error's
/// gradient `2(μ − y)/N` and the log-variance `(σ² − (μ − y)²)·∂v/∂r/N`, both bounded as
/// `σ → 0`, where the plain NLL's grow as `1/σ²` (up to `e¹⁰` at PETS's lower bound). The
/// variance it converges to is the same (`σ² = (μ − y)²` on average).
pub fn gaussian_nll(
    pred: &[f32],
    target: &[f32],
    d: usize,
    mut grad: Option<&mut [f32]>,
    bounds: LogVarBounds,
    beta: f32,
) -> f32 {
    assert!(
        d > 0
            && target.len().is_multiple_of(d)
            && pred.len() == 2 * target.len()
            && grad.as_ref().is_none_or(|g| g.len() >= pred.len()),
        "gaussian_nll: sizes"
    );
    let n = target.len().max(1) as f32;
    let mut sum = 0.0f64;
    for (r, (p, t)) in pred
        .chunks_exact(2 * d)
        .zip(target.chunks_exact(d))
        .enumerate()
    {
        for j in 0..d {
            let (v, dv) = bounds.apply(p[d + j]);
            let e = p[j] - t[j];
            let inv = (-v).exp();
            sum += f64::from(e * e * inv + v);
            if let Some(g) = grad.as_deref_mut() {
                // β = 0 skips the weight (its bits are the plain NLL's either way).
                let w = if beta == 0.0 { 1.0 } else { (beta * v).exp() };
                g[r * 2 * d + j] = w * (2.0 * e * inv) / n;
                g[r * 2 * d + d + j] = w * ((1.0 - e * e * inv) * dv) / n;
            }
        }
    }
    (sum / f64::from(n)) as f32
}

impl Tape {
    /// An empty tape whose large products may use rayon's pool.
    pub fn new() -> Self {
        Self {
            rows: 0,
            out_len: 0,
            threads: Threads::Auto,
            z: Vec::new(),
            y: Vec::new(),
            gz: Vec::new(),
            gy: Vec::new(),
            colsum: Vec::new(),
            bias0: Vec::new(),
        }
    }

    /// Keeps every product on the calling thread (for callers that spread independent work over
    /// the cores themselves).
    pub fn single_threaded(mut self) -> Self {
        self.threads = Threads::One;
        self
    }

    fn ensure(&mut self, net: &Mlp, rows: usize) {
        let layers = net.n_layers();
        let sizes = net.sizes();
        self.z.resize_with(layers, Vec::new);
        self.y.resize_with(layers.saturating_sub(1), Vec::new);
        for l in 0..layers {
            grow(&mut self.z[l], rows * sizes[l + 1]);
            if l + 1 < layers {
                grow(&mut self.y[l], rows * sizes[l + 1]);
            }
        }
        let w = net.max_width();
        grow(&mut self.gz, rows * w);
        grow(&mut self.gy, rows * w);
        grow(&mut self.colsum, w);
        grow(&mut self.bias0, w);
        self.rows = rows;
    }

    /// Forward pass of `net` on `rows` input rows `x` (`rows × (input_dim − tail.len())`), each
    /// followed by the same `tail` (the ENN's embedding; empty for a plain network). Returns the
    /// output (`rows × output_dim`), also kept for [`Tape::backward`].
    pub fn forward(&mut self, net: &Mlp, x: &[f32], rows: usize, tail: &[f32]) -> &[f32] {
        let sizes = net.sizes();
        let cols0 = sizes[0] - tail.len();
        assert!(
            tail.len() <= sizes[0],
            "Tape::forward: tail wider than the input"
        );
        assert_eq!(x.len(), rows * cols0, "Tape::forward: input size");
        self.ensure(net, rows);
        let layers = net.n_layers();
        let act = net.activation();
        // The tail is the same in every row: fold `tailᵀ·W0[tail rows]` into the first bias.
        let out0 = sizes[1];
        let bias0 = &mut self.bias0[..out0];
        bias0.copy_from_slice(net.bias(0));
        let w0 = net.weight(0);
        for (k, &t) in tail.iter().enumerate() {
            let row = &w0[(cols0 + k) * out0..(cols0 + k + 1) * out0];
            for (b, w) in bias0.iter_mut().zip(row) {
                *b += t * w;
            }
        }
        for l in 0..layers {
            let (din, dout) = (if l == 0 { cols0 } else { sizes[l] }, sizes[l + 1]);
            let (before, rest) = self.y.split_at_mut(l);
            let input: &[f32] = if l == 0 {
                x
            } else {
                &before[l - 1][..rows * din]
            };
            let z = &mut self.z[l][..rows * dout];
            let bias = if l == 0 {
                &self.bias0[..dout]
            } else {
                net.bias(l)
            };
            for row in z.chunks_exact_mut(dout) {
                row.copy_from_slice(bias);
            }
            matmul(
                rows,
                dout,
                din,
                z,
                1.0,
                input,
                false,
                net.weight(l),
                false,
                self.threads,
            );
            if l + 1 < layers {
                act.apply(z, &mut rest[0][..rows * dout]);
            }
        }
        self.out_len = rows * sizes[layers];
        &self.z[layers - 1][..self.out_len]
    }

    /// The output of the last forward pass.
    pub fn output(&self) -> &[f32] {
        self.z.last().map_or(&[], |z| &z[..self.out_len])
    }

    /// Backward pass after [`Tape::forward`] with the same `net`, `x` and `tail`: `dout` is
    /// `∂L/∂output` (`rows × output_dim`); gradients go where `grads` says.
    pub fn backward(&mut self, net: &Mlp, x: &[f32], tail: &[f32], dout: &[f32], grads: Grads<'_>) {
        let Grads {
            mut params,
            tail: mut dtail,
            input: mut dinput,
            keep,
        } = grads;
        let sizes = net.sizes();
        let rows = self.rows;
        let layers = net.n_layers();
        let cols0 = sizes[0] - tail.len();
        assert_eq!(x.len(), rows * cols0, "Tape::backward: input size");
        assert_eq!(
            dout.len(),
            rows * sizes[layers],
            "Tape::backward: output gradient size"
        );
        if let Some(p) = &params {
            assert_eq!(
                p.len(),
                net.n_params(),
                "Tape::backward: parameter gradient size"
            );
        }
        let act = net.activation();
        self.gz[..dout.len()].copy_from_slice(dout);
        for l in (0..layers).rev() {
            let (din, dout) = (if l == 0 { cols0 } else { sizes[l] }, sizes[l + 1]);
            let gz = &self.gz[..rows * dout];
            let colsum = &mut self.colsum[..dout];
            colsum.fill(0.0);
            for row in gz.chunks_exact(dout) {
                for (c, g) in colsum.iter_mut().zip(row) {
                    *c += g;
                }
            }
            let input: &[f32] = if l == 0 {
                x
            } else {
                &self.y[l - 1][..rows * din]
            };
            let (wo, bo) = net.offsets(l);
            if let Some(p) = params.as_deref_mut() {
                matmul(
                    din,
                    dout,
                    rows,
                    &mut p[wo..],
                    keep,
                    input,
                    true,
                    gz,
                    false,
                    self.threads,
                );
                for (b, c) in p[bo..bo + dout].iter_mut().zip(colsum.iter()) {
                    *b = keep * *b + c;
                }
            }
            let w = net.weight(l);
            if l == 0 {
                // Tail rows of W0: ∂L/∂W0[t_k] = t_k·Σ_rows dZ, ∂L/∂t_k = W0[t_k]·Σ_rows dZ.
                for (k, &t) in tail.iter().enumerate() {
                    let wrow = &w[(cols0 + k) * dout..(cols0 + k + 1) * dout];
                    if let Some(p) = params.as_deref_mut() {
                        let grow = &mut p[wo + (cols0 + k) * dout..wo + (cols0 + k + 1) * dout];
                        for (g, c) in grow.iter_mut().zip(colsum.iter()) {
                            *g = keep * *g + t * c;
                        }
                    }
                    if let Some(dt) = dtail.as_deref_mut() {
                        let s: f32 = wrow.iter().zip(colsum.iter()).map(|(w, c)| w * c).sum();
                        dt[k] = keep * dt[k] + s;
                    }
                }
                if let Some(dx) = dinput.as_deref_mut() {
                    matmul(
                        rows,
                        din,
                        dout,
                        dx,
                        0.0,
                        gz,
                        false,
                        &w[..din * dout],
                        true,
                        self.threads,
                    );
                }
            } else {
                let gy = &mut self.gy[..rows * din];
                matmul(rows, din, dout, gy, 0.0, gz, false, w, true, self.threads);
                let (z, y) = (&self.z[l - 1][..rows * din], &self.y[l - 1][..rows * din]);
                act.backprop(gy, z, y, &mut self.gz[..rows * din]);
            }
        }
    }
}

fn grow(v: &mut Vec<f32>, n: usize) {
    if v.len() < n {
        v.resize(n, 0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::Activation;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    /// Loss `Σ c ⊙ f(x)` for a fixed random `c`, so every output element matters.
    fn loss(net: &Mlp, x: &[f32], rows: usize, tail: &[f32], c: &[f32]) -> f64 {
        let mut t = Tape::new();
        let out = t.forward(net, x, rows, tail);
        out.iter().zip(c).map(|(o, c)| f64::from(o * c)).sum()
    }

    #[allow(clippy::needless_range_loop)]
    fn fd_check(act: Activation, tail_len: usize) {
        let mut rng = StdRng::seed_from_u64(11);
        let sizes = [3 + tail_len, 6, 5, 2];
        let mut net = Mlp::new(&sizes, act, &mut rng).unwrap();
        let rows = 4;
        let x: Vec<f32> = crate::nn::uniform(&mut rng, rows * 3, 1.5);
        let tail: Vec<f32> = crate::nn::uniform(&mut rng, tail_len, 1.0);
        let c: Vec<f32> = crate::nn::uniform(&mut rng, rows * 2, 1.0);
        let mut tape = Tape::new();
        tape.forward(&net, &x, rows, &tail);
        let (mut gp, mut gt, mut gx) = (
            vec![0.0; net.n_params()],
            vec![0.0; tail_len],
            vec![0.0; x.len()],
        );
        tape.backward(
            &net,
            &x,
            &tail,
            &c,
            Grads {
                params: Some(&mut gp),
                tail: Some(&mut gt),
                input: Some(&mut gx),
                keep: 0.0,
            },
        );
        // Small enough that no relu kink lies within ±h of these random points, large enough
        // for f32 round-off.
        let h = 1e-3f32;
        let tol = |a: f64, b: f64| (a - b).abs() <= 2e-3 * (1.0 + b.abs());
        for i in 0..net.n_params() {
            let p0 = net.params()[i];
            net.params_mut()[i] = p0 + h;
            let up = loss(&net, &x, rows, &tail, &c);
            net.params_mut()[i] = p0 - h;
            let down = loss(&net, &x, rows, &tail, &c);
            net.params_mut()[i] = p0;
            let fd = (up - down) / (2.0 * f64::from(h));
            assert!(
                tol(f64::from(gp[i]), fd),
                "{act:?} param {i}: {} vs {fd}",
                gp[i]
            );
        }
        for i in 0..x.len() {
            let mut xp = x.clone();
            xp[i] += h;
            let up = loss(&net, &xp, rows, &tail, &c);
            xp[i] -= 2.0 * h;
            let down = loss(&net, &xp, rows, &tail, &c);
            let fd = (up - down) / (2.0 * f64::from(h));
            assert!(
                tol(f64::from(gx[i]), fd),
                "{act:?} input {i}: {} vs {fd}",
                gx[i]
            );
        }
        for k in 0..tail_len {
            let mut tp = tail.clone();
            tp[k] += h;
            let up = loss(&net, &x, rows, &tp, &c);
            tp[k] -= 2.0 * h;
            let down = loss(&net, &x, rows, &tp, &c);
            let fd = (up - down) / (2.0 * f64::from(h));
            assert!(
                tol(f64::from(gt[k]), fd),
                "{act:?} tail {k}: {} vs {fd}",
                gt[k]
            );
        }
    }

    #[test]
    fn gradients_match_finite_differences_for_every_activation() {
        for act in [
            Activation::Relu,
            Activation::Silu,
            Activation::LeakyRelu,
            Activation::Tanh,
        ] {
            fd_check(act, 0);
            fd_check(act, 2);
        }
    }

    #[test]
    fn mse_gradient_matches_finite_differences() {
        let p = [0.3f32, -1.2, 2.0];
        let t = [0.1f32, 0.4, 1.0];
        let mut g = [0.0f32; 3];
        let l = mse_grad(&p, &t, &mut g);
        assert!((l - (0.04 + 2.56 + 1.0) / 3.0).abs() < 1e-6);
        for i in 0..3 {
            let mut q = p;
            q[i] += 1e-3;
            let mut scratch = [0.0f32; 3];
            let up = mse_grad(&q, &t, &mut scratch);
            q[i] -= 2e-3;
            let down = mse_grad(&q, &t, &mut scratch);
            assert!((g[i] - (up - down) / 2e-3).abs() < 1e-3);
        }
    }

    #[test]
    fn gaussian_nll_gradient_matches_finite_differences_and_bounds_hold() {
        // Two rows of d = 2: means, then raw log-variances (one far outside the bounds).
        let p = [0.3f32, -1.2, 0.2, -0.4, 2.0, 0.1, 3.0, -14.0];
        // The last mean lies close to its target: at a log-variance near −10 a larger error
        // would make the loss too large for f32 finite differences.
        let t = [0.1f32, 0.4, 1.0, 0.098];
        let b = LogVarBounds::PETS;
        let mut g = [0.0f32; 8];
        let l = gaussian_nll(&p, &t, 2, Some(&mut g), b, 0.0);
        assert!(l.is_finite());
        assert_eq!(l, gaussian_nll(&p, &t, 2, None, b, 0.0));
        for i in 0..8 {
            let mut q = p;
            q[i] += 1e-3;
            let up = gaussian_nll(&q, &t, 2, None, b, 0.0);
            q[i] -= 2e-3;
            let down = gaussian_nll(&q, &t, 2, None, b, 0.0);
            let fd = (up - down) / 2e-3;
            assert!(
                (g[i] - fd).abs() < 2e-3 * (1.0 + fd.abs()),
                "{i}: {} vs {fd}",
                g[i]
            );
        }
        for r in [-1e3f32, -14.0, 0.0, 3.0, 1e3] {
            let (v, dv) = b.apply(r);
            // Up to softplus's tail: 0.5 − 10.5 + softplus(10.5) exceeds 0.5 by 3e-5.
            assert!(
                v > b.min - 1e-3 && v < b.max + 1e-3 && (0.0..=1.0).contains(&dv),
                "{r}"
            );
        }
        // Inside the bounds the head's log-variance is nearly the raw output.
        assert!((b.apply(-3.0).0 + 3.0).abs() < 0.25);

        // β-NLL: the same loss, each output's gradient weighted by e^(βv); at β = 1 the mean's
        // gradient is the squared error's, 2(μ − y)/N, whatever the variance.
        for beta in [0.5f32, 1.0] {
            let mut gb = [0.0f32; 8];
            assert_eq!(gaussian_nll(&p, &t, 2, Some(&mut gb), b, beta), l);
            for r in 0..2 {
                for j in 0..2 {
                    let w = (beta * b.apply(p[r * 4 + 2 + j]).0).exp();
                    for c in [r * 4 + j, r * 4 + 2 + j] {
                        assert!((gb[c] - w * g[c]).abs() <= 1e-6 * (1.0 + g[c].abs() * w));
                    }
                    if beta == 1.0 {
                        let mse = 2.0 * (p[r * 4 + j] - t[r * 2 + j]) / 4.0;
                        assert!(
                            (gb[r * 4 + j] - mse).abs() < 1e-5,
                            "{} vs {mse}",
                            gb[r * 4 + j]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn keep_accumulates_and_a_tail_equals_explicit_columns() {
        // A network fed [x, tail] explicitly gives the same output and weight gradients as the
        // folded tail.
        let mut rng = StdRng::seed_from_u64(5);
        let net = Mlp::new(&[4, 7, 3], Activation::Silu, &mut rng).unwrap();
        let rows = 3;
        let x: Vec<f32> = crate::nn::uniform(&mut rng, rows * 2, 1.0);
        let tail = [0.4f32, -0.7];
        let full: Vec<f32> = x
            .chunks(2)
            .flat_map(|r| [r[0], r[1], tail[0], tail[1]])
            .collect();
        let d: Vec<f32> = crate::nn::uniform(&mut rng, rows * 3, 1.0);
        let (mut t1, mut t2) = (Tape::new(), Tape::new());
        let o1 = t1.forward(&net, &x, rows, &tail).to_vec();
        let o2 = t2.forward(&net, &full, rows, &[]).to_vec();
        for (a, b) in o1.iter().zip(&o2) {
            assert!((a - b).abs() < 1e-5);
        }
        let mut g1 = vec![1.0; net.n_params()];
        let mut g2 = vec![0.0; net.n_params()];
        let mut gx = vec![0.0; full.len()];
        let mut gt = [0.0f32; 2];
        t1.backward(
            &net,
            &x,
            &tail,
            &d,
            Grads {
                params: Some(&mut g1),
                tail: Some(&mut gt),
                keep: 0.5,
                ..Grads::default()
            },
        );
        t2.backward(
            &net,
            &full,
            &[],
            &d,
            Grads {
                params: Some(&mut g2),
                input: Some(&mut gx),
                ..Grads::default()
            },
        );
        for (a, b) in g1.iter().zip(&g2) {
            assert!((a - (0.5 + b)).abs() < 1e-5, "{a} vs 0.5 + {b}");
        }
        for k in 0..2 {
            let s: f32 = (0..rows).map(|r| gx[r * 4 + 2 + k]).sum();
            assert!(
                (gt[k] - s).abs() < 1e-5,
                "tail gradient = summed input-gradient slice"
            );
        }
    }
}

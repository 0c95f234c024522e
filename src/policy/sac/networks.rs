//! SAC's networks and one gradient step on the fused trainer ([`crate::nn::Tape`]).
//!
//! [`SacNets`] owns the actor, the twin critics, their Polyak targets, the temperature and the
//! four Adam optimisers, and the buffers of an update, so [`SacNets::update`] allocates nothing.
//! It is public so that the update can be tested on given minibatches and noise without an
//! environment.

use rand::Rng;

use super::UpdateStats;
use crate::nn::{Activation, Adam, Grads, Mlp, NnError, Tape, mse_grad};

const LN_2PI: f32 = 1.837_877_1;
const LN_2: f32 = std::f32::consts::LN_2;

/// Sizes and rates of [`SacNets`].
#[derive(Debug, Clone, PartialEq)]
pub struct NetConfig {
    /// Observation length.
    pub observation_dim: usize,
    /// Action length.
    pub action_dim: usize,
    /// Hidden widths of the actor and of each critic.
    pub hidden: Vec<usize>,
    /// Hidden nonlinearity.
    pub activation: Activation,
    /// Adam learning rates of the actor, the critics and `log α`.
    pub lr: [f64; 3],
    /// Bounds of the actor's log standard deviation.
    pub log_std: (f32, f32),
    /// Initial temperature α.
    pub initial_alpha: f64,
}

/// What one update needs besides the minibatch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateSettings {
    /// Discount γ.
    pub gamma: f32,
    /// Polyak rate τ.
    pub tau: f32,
    /// Target entropy of the squashed policy.
    pub target_entropy: f32,
    /// Whether `log α` is trained.
    pub learn_alpha: bool,
}

/// A minibatch of transitions (row-major, `rows` rows; masked observations already zeroed).
#[derive(Debug, Clone, Copy)]
pub struct Minibatch<'a> {
    /// `rows × observation_dim`.
    pub obs: &'a [f32],
    /// `rows × action_dim`, squashed actions in `[-1, 1]`.
    pub actions: &'a [f32],
    /// `rows` rewards.
    pub rewards: &'a [f32],
    /// `rows × observation_dim`.
    pub next_obs: &'a [f32],
    /// `rows` flags, 1 for a true termination.
    pub terminated: &'a [f32],
}

impl Minibatch<'_> {
    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rewards.len()
    }
}

/// What the squashed-Gaussian head keeps for its backward pass.
#[derive(Debug, Clone, Default)]
struct Squash {
    /// `tanh(u)`, `rows × A`.
    a: Vec<f32>,
    /// `σ·ε`.
    std_eps: Vec<f32>,
    /// `tanh` of the raw log-σ output.
    t_raw: Vec<f32>,
    /// Per-row `log π(a|s)`.
    logp: Vec<f32>,
}

/// Buffers of one update.
#[derive(Debug, Clone, Default)]
struct Work {
    actor: Tape,
    c1: Tape,
    c2: Tape,
    squash: Squash,
    sa: Vec<f32>,
    y: Vec<f32>,
    d1: Vec<f32>,
    d2: Vec<f32>,
    dx1: Vec<f32>,
    dx2: Vec<f32>,
    dactor: Vec<f32>,
    grad_actor: Vec<f32>,
    grad_q1: Vec<f32>,
    grad_q2: Vec<f32>,
}

/// The actor, twin critics, targets, temperature and optimisers of SAC.
#[derive(Debug, Clone)]
pub struct SacNets {
    cfg: NetConfig,
    /// Actor: observation → `[μ, raw log σ]` (`2·A` outputs).
    pub actor: Mlp,
    /// First critic: `[observation, action]` → Q.
    pub q1: Mlp,
    /// Second critic.
    pub q2: Mlp,
    /// Polyak copy of `q1`.
    pub q1_target: Mlp,
    /// Polyak copy of `q2`.
    pub q2_target: Mlp,
    /// `log α`.
    pub log_alpha: f32,
    /// Adam of the actor.
    pub actor_opt: Adam,
    /// Adam of `q1`.
    pub q1_opt: Adam,
    /// Adam of `q2`.
    pub q2_opt: Adam,
    /// Adam of `log α`.
    pub alpha_opt: Adam,
    work: Work,
}

impl SacNets {
    /// Fresh networks drawn from `rng` (actor, then `q1`, then `q2`; targets copy the critics).
    pub fn new(cfg: NetConfig, rng: &mut impl Rng) -> Result<Self, NnError> {
        let (od, ad) = (cfg.observation_dim, cfg.action_dim);
        let sizes = |input: usize, output: usize| {
            let mut s = vec![input];
            s.extend(&cfg.hidden);
            s.push(output);
            s
        };
        let actor = Mlp::new(&sizes(od, 2 * ad), cfg.activation, rng)?;
        let q1 = Mlp::new(&sizes(od + ad, 1), cfg.activation, rng)?;
        let q2 = Mlp::new(&sizes(od + ad, 1), cfg.activation, rng)?;
        let [lr_actor, lr_critic, lr_alpha] = cfg.lr;
        Ok(Self {
            actor_opt: Adam::new(actor.n_params(), lr_actor),
            q1_opt: Adam::new(q1.n_params(), lr_critic),
            q2_opt: Adam::new(q2.n_params(), lr_critic),
            alpha_opt: Adam::new(1, lr_alpha),
            log_alpha: cfg.initial_alpha.ln() as f32,
            q1_target: q1.clone(),
            q2_target: q2.clone(),
            actor,
            q1,
            q2,
            work: Work::default(),
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &NetConfig {
        &self.cfg
    }

    /// The temperature `α = exp(log α)`.
    pub fn alpha(&self) -> f32 {
        self.log_alpha.exp()
    }

    /// Squashed Gaussian samples `a = tanh(μ + σ ε)` for `rows` observations and noise `ε`
    /// (`rows × A`), with their log-densities: returns `(a, log π)`. The actor's activations
    /// stay on the tape for a backward pass.
    pub fn sample(&mut self, obs: &[f32], rows: usize, noise: &[f32]) -> (&[f32], &[f32]) {
        let out = self.work.actor.forward(&self.actor, obs, rows, &[]);
        squash(
            out,
            noise,
            self.cfg.action_dim,
            self.cfg.log_std,
            &mut self.work.squash,
        );
        (&self.work.squash.a, &self.work.squash.logp)
    }

    /// One gradient step on the critics, the actor and the temperature, then the Polyak update
    /// of the targets. `noise_next` and `noise_pi` (`rows × A` standard normals) drive the
    /// target's and the actor loss's samples.
    ///
    /// - critics: `Σ_j mean (Q_j(s, a) − y)²`, `y = r + γ(1 − terminated)(min Q'(s', a') − α log π(a'|s'))`;
    /// - actor, through the just-updated critics: `mean(α log π(ã|s) − min_j Q_j(s, ã))`;
    /// - temperature: `−mean(log α · (log π + target entropy))`.
    pub fn update(
        &mut self,
        b: &Minibatch<'_>,
        noise_next: &[f32],
        noise_pi: &[f32],
        s: &UpdateSettings,
    ) -> UpdateStats {
        let n = b.rows();
        let (od, ad) = (self.cfg.observation_dim, self.cfg.action_dim);
        let w = od + ad;
        let alpha = self.alpha();
        let nf = n as f32;
        let work = &mut self.work;
        grow(&mut work.sa, n * w);
        for v in [&mut work.y, &mut work.d1, &mut work.d2] {
            grow(v, n);
        }
        for v in [&mut work.dx1, &mut work.dx2] {
            grow(v, n * w);
        }
        grow(&mut work.dactor, n * 2 * ad);
        grow(&mut work.grad_actor, self.actor.n_params());
        grow(&mut work.grad_q1, self.q1.n_params());
        grow(&mut work.grad_q2, self.q2.n_params());

        // TD target: nothing here is differentiated.
        let out = work.actor.forward(&self.actor, b.next_obs, n, &[]);
        squash(out, noise_next, ad, self.cfg.log_std, &mut work.squash);
        concat(b.next_obs, &work.squash.a, od, ad, &mut work.sa[..n * w]);
        let qt1 = work.c1.forward(&self.q1_target, &work.sa[..n * w], n, &[]);
        let qt2 = work.c2.forward(&self.q2_target, &work.sa[..n * w], n, &[]);
        for i in 0..n {
            let soft = qt1[i].min(qt2[i]) - alpha * work.squash.logp[i];
            work.y[i] = td_target(b.rewards[i], b.terminated[i], soft, s.gamma);
        }

        // Critics.
        concat(b.obs, b.actions, od, ad, &mut work.sa[..n * w]);
        let q = work.c1.forward(&self.q1, &work.sa[..n * w], n, &[]);
        let e1 = mse_grad(q, &work.y[..n], &mut work.d1[..n]);
        let q = work.c2.forward(&self.q2, &work.sa[..n * w], n, &[]);
        let e2 = mse_grad(q, &work.y[..n], &mut work.d2[..n]);
        for (tape, net, d, g, opt) in [
            (
                &mut work.c1,
                &mut self.q1,
                &work.d1,
                &mut work.grad_q1,
                &mut self.q1_opt,
            ),
            (
                &mut work.c2,
                &mut self.q2,
                &work.d2,
                &mut work.grad_q2,
                &mut self.q2_opt,
            ),
        ] {
            let grads = Grads {
                params: Some(&mut g[..]),
                ..Grads::default()
            };
            tape.backward(net, &work.sa[..n * w], &[], &d[..n], grads);
            opt.step(net.params_mut(), g);
        }

        // Actor: sample ã, score it with both (updated) critics, gradient of min Q w.r.t. ã.
        let out = work.actor.forward(&self.actor, b.obs, n, &[]);
        squash(out, noise_pi, ad, self.cfg.log_std, &mut work.squash);
        concat(b.obs, &work.squash.a, od, ad, &mut work.sa[..n * w]);
        let q1 = work.c1.forward(&self.q1, &work.sa[..n * w], n, &[]);
        let q2 = work.c2.forward(&self.q2, &work.sa[..n * w], n, &[]);
        let mut actor_loss = 0.0f64;
        for i in 0..n {
            let (a, c) = (q1[i], q2[i]);
            actor_loss += f64::from(alpha * work.squash.logp[i] - a.min(c));
            // ∂ min(a, c): the smaller branch, half each on a tie.
            let (w1, w2) = match a.partial_cmp(&c) {
                Some(std::cmp::Ordering::Less) => (1.0, 0.0),
                Some(std::cmp::Ordering::Greater) => (0.0, 1.0),
                _ => (0.5, 0.5),
            };
            work.d1[i] = -w1 / nf;
            work.d2[i] = -w2 / nf;
        }
        for (tape, net, d, dx) in [
            (&mut work.c1, &self.q1, &work.d1, &mut work.dx1),
            (&mut work.c2, &self.q2, &work.d2, &mut work.dx2),
        ] {
            let grads = Grads {
                input: Some(&mut dx[..n * w]),
                ..Grads::default()
            };
            tape.backward(net, &work.sa[..n * w], &[], &d[..n], grads);
        }
        let (lo, hi) = self.cfg.log_std;
        let half_range = 0.5 * (hi - lo);
        let g_logp = alpha / nf;
        let sq = &work.squash;
        for i in 0..n {
            for k in 0..ad {
                let j = i * ad + k;
                let g_a = work.dx1[i * w + od + k] + work.dx2[i * w + od + k];
                let a = sq.a[j];
                // log π depends on u through −log(1 − tanh²u), whose derivative is 2 tanh u.
                let g_u = g_a * (1.0 - a * a) + g_logp * 2.0 * a;
                let g_log_std = g_u * sq.std_eps[j] - g_logp;
                work.dactor[i * 2 * ad + k] = g_u;
                work.dactor[i * 2 * ad + ad + k] =
                    g_log_std * half_range * (1.0 - sq.t_raw[j] * sq.t_raw[j]);
            }
        }
        let grads = Grads {
            params: Some(&mut work.grad_actor[..]),
            ..Grads::default()
        };
        work.actor
            .backward(&self.actor, b.obs, &[], &work.dactor[..n * 2 * ad], grads);
        self.actor_opt
            .step(self.actor.params_mut(), &work.grad_actor);

        // Temperature.
        let mean_logp = work.squash.logp[..n]
            .iter()
            .map(|&l| f64::from(l))
            .sum::<f64>()
            / n as f64;
        if s.learn_alpha {
            let (_, g) = temperature_loss(self.log_alpha, mean_logp as f32, s.target_entropy);
            let mut la = [self.log_alpha];
            self.alpha_opt.step(&mut la, &[g]);
            self.log_alpha = la[0];
        }

        polyak(&mut self.q1_target, &self.q1, s.tau);
        polyak(&mut self.q2_target, &self.q2, s.tau);
        UpdateStats {
            critic_loss: e1 + e2,
            actor_loss: (actor_loss / n as f64) as f32,
            alpha,
            entropy: -mean_logp as f32,
        }
    }
}

/// `y = r + γ (1 − terminated) · soft_next`: truncated transitions have `terminated = 0` and are
/// bootstrapped; only true terminal states cut the return.
pub(super) fn td_target(reward: f32, terminated: f32, soft_next: f32, gamma: f32) -> f32 {
    reward + gamma * (1.0 - terminated) * soft_next
}

/// The temperature loss `−log α · (mean log π + target entropy)` and its derivative in `log α`:
/// it raises α while the policy's entropy is below the target and lowers it above.
pub fn temperature_loss(log_alpha: f32, mean_logp: f32, target_entropy: f32) -> (f32, f32) {
    let gap = mean_logp + target_entropy;
    (-log_alpha * gap, -gap)
}

/// `target ← (1 − τ)·target + τ·source`.
fn polyak(target: &mut Mlp, source: &Mlp, tau: f32) {
    for (t, s) in target.params_mut().iter_mut().zip(source.params()) {
        *t = *t * (1.0 - tau) + s * tau;
    }
}

/// Rows `[x_i, a_i]` into `out`.
fn concat(x: &[f32], a: &[f32], xd: usize, ad: usize, out: &mut [f32]) {
    for ((row, x), a) in out
        .chunks_exact_mut(xd + ad)
        .zip(x.chunks_exact(xd))
        .zip(a.chunks_exact(ad))
    {
        row[..xd].copy_from_slice(x);
        row[xd..].copy_from_slice(a);
    }
}

/// The squashed Gaussian head on actor outputs `out` (`rows × 2A`: means, then raw log σ):
/// `log σ = lo + (hi − lo)(tanh(raw) + 1)/2` (smoothly bounded, no dead gradient at a clamp),
/// `u = μ + σε`, `a = tanh u`, and
/// `log π = Σ_k [−ε²/2 − log σ − ln(2π)/2 − 2(ln 2 − u − softplus(−2u))]`, the last term being
/// `log(1 − tanh²u)` written so it stays finite for large `|u|`.
fn squash(out: &[f32], noise: &[f32], ad: usize, (lo, hi): (f32, f32), sq: &mut Squash) {
    let rows = out.len() / (2 * ad);
    assert_eq!(noise.len(), rows * ad, "SAC: noise size");
    for v in [&mut sq.a, &mut sq.std_eps, &mut sq.t_raw] {
        v.resize(rows * ad, 0.0);
    }
    sq.logp.resize(rows, 0.0);
    let (half, mid) = (0.5 * (hi - lo), 0.5 * (hi + lo));
    for i in 0..rows {
        let mut logp = 0.0f32;
        for k in 0..ad {
            let (mean, raw) = (out[i * 2 * ad + k], out[i * 2 * ad + ad + k]);
            let e = noise[i * ad + k];
            let t_raw = raw.tanh();
            let log_std = half * t_raw + mid;
            let std_eps = log_std.exp() * e;
            let u = mean + std_eps;
            let j = i * ad + k;
            sq.a[j] = u.tanh();
            sq.std_eps[j] = std_eps;
            sq.t_raw[j] = t_raw;
            let log_det = 2.0 * (LN_2 - u - softplus(-2.0 * u));
            logp += -0.5 * e * e - log_std - 0.5 * LN_2PI - log_det;
        }
        sq.logp[i] = logp;
    }
}

/// `log(1 + eˣ)` without overflow.
fn softplus(x: f32) -> f32 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

fn grow(v: &mut Vec<f32>, n: usize) {
    if v.len() < n {
        v.resize(n, 0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    fn nets(ad: usize) -> SacNets {
        let cfg = NetConfig {
            observation_dim: 3,
            action_dim: ad,
            hidden: vec![8, 8],
            activation: Activation::Tanh,
            lr: [3e-4; 3],
            log_std: (-5.0, 2.0),
            initial_alpha: 0.5,
        };
        SacNets::new(cfg, &mut StdRng::seed_from_u64(2)).unwrap()
    }

    #[test]
    fn log_prob_matches_change_of_variables() {
        // One action dimension: compare with log N(u; μ, σ) − log(1 − tanh² u) in f64.
        let mut s = nets(1);
        let obs = [0.3f32, -1.0, 2.0, 0.0, 0.5, -0.2];
        let out = s.actor.forward(&obs, 2);
        let (a, logp) = s.sample(&obs, 2, &[0.7, -2.5]);
        for (i, e) in [0.7f64, -2.5].iter().enumerate() {
            let mu = f64::from(out[i * 2]);
            let log_std = -5.0 + 0.5 * 7.0 * (f64::from(out[i * 2 + 1]).tanh() + 1.0);
            let u = mu + log_std.exp() * e;
            let want = -0.5 * e * e
                - log_std
                - 0.5 * (2.0 * std::f64::consts::PI).ln()
                - (1.0 - u.tanh().powi(2)).ln();
            assert!((f64::from(a[i]) - u.tanh()).abs() < 1e-5);
            assert!(
                (f64::from(logp[i]) - want).abs() < 1e-3,
                "row {i}: {} vs {want}",
                logp[i]
            );
        }
    }

    /// The actor's analytic gradient against finite differences of the actor loss, with the
    /// critics and noise fixed (learning rates 0 so that nothing moves during the check).
    #[test]
    fn actor_and_temperature_gradients_match_finite_differences() {
        let mut s = nets(2);
        s.actor_opt.lr = 0.0;
        s.q1_opt.lr = 0.0;
        s.q2_opt.lr = 0.0;
        s.alpha_opt.lr = 0.0;
        let n = 5;
        let mut rng = StdRng::seed_from_u64(9);
        let obs = crate::nn::uniform(&mut rng, n * 3, 1.0);
        let acts = crate::nn::uniform(&mut rng, n * 2, 1.0);
        let rew = crate::nn::uniform(&mut rng, n, 1.0);
        let term = vec![0.0; n];
        let noise = crate::nn::uniform(&mut rng, n * 2, 1.5);
        let b = Minibatch {
            obs: &obs,
            actions: &acts,
            rewards: &rew,
            next_obs: &obs,
            terminated: &term,
        };
        let set = UpdateSettings {
            gamma: 0.99,
            tau: 0.005,
            target_entropy: -2.0,
            learn_alpha: true,
        };
        s.update(&b, &noise, &noise, &set);
        let analytic = s.work.grad_actor.clone();
        let loss = |s: &mut SacNets| -> f64 {
            let alpha = s.alpha();
            let (a, logp) = s.sample(&obs, n, &noise);
            let (a, logp) = (a.to_vec(), logp.to_vec());
            let mut sa = vec![0.0; n * 5];
            concat(&obs, &a, 3, 2, &mut sa);
            let (q1, q2) = (s.q1.forward(&sa, n), s.q2.forward(&sa, n));
            (0..n)
                .map(|i| f64::from(alpha * logp[i] - q1[i].min(q2[i])))
                .sum::<f64>()
                / n as f64
        };
        let h = 1e-2f32;
        for i in (0..s.actor.n_params()).step_by(7) {
            let p0 = s.actor.params()[i];
            s.actor.params_mut()[i] = p0 + h;
            let up = loss(&mut s);
            s.actor.params_mut()[i] = p0 - h;
            let down = loss(&mut s);
            s.actor.params_mut()[i] = p0;
            let fd = (up - down) / (2.0 * f64::from(h));
            let g = f64::from(analytic[i]);
            assert!(
                (g - fd).abs() < 2e-3 * (1.0 + fd.abs()),
                "param {i}: {g} vs {fd}"
            );
        }
    }

    #[test]
    fn temperature_gradient_matches_finite_differences_and_moves_alpha_the_right_way() {
        for (la, logp, target) in [(0.3f32, 1.5f32, -2.0f32), (-1.0, -4.0, -2.0)] {
            let (_, g) = temperature_loss(la, logp, target);
            let h = 1e-2;
            let fd = (temperature_loss(la + h, logp, target).0
                - temperature_loss(la - h, logp, target).0)
                / (2.0 * h);
            assert!((g - fd).abs() < 1e-3, "{g} vs {fd}");
        }
        // Entropy −log π far below the target (log π high): α must grow.
        let mut s = nets(2);
        s.alpha_opt.lr = 0.1;
        let n = 4;
        let obs = vec![0.1f32; n * 3];
        let zeros = vec![0.0f32; n * 2];
        let b = Minibatch {
            obs: &obs,
            actions: &zeros,
            rewards: &[0.0; 4],
            next_obs: &obs,
            terminated: &[0.0; 4],
        };
        let before = s.log_alpha;
        let set = UpdateSettings {
            gamma: 0.9,
            tau: 0.5,
            target_entropy: 100.0,
            learn_alpha: true,
        };
        s.update(&b, &zeros, &zeros, &set);
        assert!(
            (s.log_alpha - (before + 0.1)).abs() < 1e-4,
            "{before} -> {}",
            s.log_alpha
        );
    }
}

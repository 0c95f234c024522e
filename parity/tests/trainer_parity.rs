//! The fused trainer against candle: on the same initial weights, batches and
//! noise, 100 steps of REPTILE's inner loop (ENN, SGD with momentum), of online adaptation
//! (Adam on weights and embedding) and of SAC's update give the same losses within 1e-4
//! relative.

use candle_core::{D, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use mac_rl::nn::candle::{CandleMlp, CandleSgd, activation_forward};
use mac_rl::nn::{Activation, Adam, Grads, Mlp, SgdMomentum, Tape, mse_grad, uniform};
use mac_rl::policy::sac::{Minibatch, NetConfig, SacNets, UpdateSettings};
use rand::SeedableRng;
use rand::rngs::StdRng;

const STEPS: usize = 100;

fn close(what: &str, step: usize, fused: f32, reference: f32) {
    let scale = fused.abs().max(reference.abs()).max(1e-3);
    assert!(
        (fused - reference).abs() <= 1e-4 * scale,
        "{what}, step {step}: fused {fused} vs candle {reference}"
    );
}

fn tensor(v: &[f32], rows: usize, cols: usize) -> Tensor {
    Tensor::from_slice(v, (rows, cols), &Device::Cpu).expect("tensor")
}

fn scalar(t: &Tensor) -> f32 {
    t.to_scalar::<f32>().expect("scalar")
}

/// Input rows `[x, h]` for the candle ENN.
fn with_embedding(x: &Tensor, h: &Tensor) -> Tensor {
    let n = x.dims()[0];
    let e = h
        .reshape((1, ()))
        .and_then(|e| e.broadcast_as((n, h.dims()[0])))
        .expect("broadcast");
    Tensor::cat(&[x, &e], 1).expect("cat")
}

struct Problem {
    net: Mlp,
    h: Vec<f32>,
    x: Vec<f32>,
    y: Vec<f32>,
    rows: usize,
    din: usize,
    dout: usize,
}

fn problem(act: Activation, rows: usize, seed: u64) -> Problem {
    let (din, d, dout) = (24, 10, 18);
    let mut rng = StdRng::seed_from_u64(seed);
    let net = Mlp::new(&[din + d, 64, 64, dout], act, &mut rng).expect("net");
    Problem {
        h: uniform(&mut rng, d, 0.1),
        x: uniform(&mut rng, 4 * rows * din, 1.5),
        y: uniform(&mut rng, 4 * rows * dout, 1.0),
        net,
        rows,
        din,
        dout,
    }
}

/// The candle twin of a problem's ENN: its network, its embedding, and all its variables.
fn candle_enn(p: &Problem) -> (CandleMlp, Var, Vec<Var>) {
    let cnet = CandleMlp::from_mlp(&p.net, &Device::Cpu).expect("candle net");
    let ch = Var::from_tensor(&Tensor::from_slice(&p.h, p.h.len(), &Device::Cpu).expect("h"))
        .expect("var");
    let mut vars = cnet.vars();
    vars.push(ch.clone());
    (cnet, ch, vars)
}

/// candle's MSE of the ENN on one batch.
fn candle_loss(cnet: &CandleMlp, ch: &Var, p: &Problem, x: &[f32], y: &[f32]) -> Tensor {
    let pred = cnet
        .forward(&with_embedding(&tensor(x, p.rows, p.din), ch.as_tensor()))
        .expect("forward");
    candle_nn::loss::mse(&pred, &tensor(y, p.rows, p.dout)).expect("mse")
}

/// The fused forward and backward of the ENN on one batch, gradients into `grads`; the loss.
#[allow(clippy::too_many_arguments)]
fn fused_loss(
    tape: &mut Tape,
    net: &Mlp,
    h: &[f32],
    p: &Problem,
    x: &[f32],
    y: &[f32],
    dout: &mut [f32],
    grads: Grads<'_>,
) -> f32 {
    let out = tape.forward(net, x, p.rows, h);
    let loss = mse_grad(out, y, dout);
    tape.backward(net, x, h, dout, grads);
    loss
}

#[test]
fn reptile_inner_loop_matches_candle() {
    for act in [
        Activation::Relu,
        Activation::LeakyRelu,
        Activation::Silu,
        Activation::Tanh,
    ] {
        let p = problem(act, 32, 1);
        let (lr, mu) = (0.003f32, 0.9f32);
        let (cnet, ch, vars) = candle_enn(&p);
        let mut copt = CandleSgd::new(vars, f64::from(lr), f64::from(mu));
        // fused
        let mut net = p.net.clone();
        let mut h = p.h.clone();
        let mut opt = SgdMomentum::new(net.n_params(), lr, mu);
        let mut opt_h = SgdMomentum::new(h.len(), lr, mu);
        let mut tape = Tape::new();
        let mut dout = vec![0.0; p.rows * p.dout];
        for step in 0..STEPS {
            // Four different minibatches in turn.
            let b = step % 4;
            let x = &p.x[b * p.rows * p.din..(b + 1) * p.rows * p.din];
            let y = &p.y[b * p.rows * p.dout..(b + 1) * p.rows * p.dout];
            let loss = candle_loss(&cnet, &ch, &p, x, y);
            let reference = scalar(&loss);
            copt.backward_step(&loss).expect("step");

            let grads = Grads {
                params: Some(opt.velocity_mut()),
                tail: Some(opt_h.velocity_mut()),
                input: None,
                keep: mu,
            };
            let fused = fused_loss(&mut tape, &net, &h, &p, x, y, &mut dout, grads);
            opt.apply(net.params_mut());
            opt_h.apply(&mut h);
            close(&format!("{act:?} inner loss"), step, fused, reference);
        }
    }
}

#[test]
fn adaptation_adam_matches_candle() {
    let p = problem(Activation::LeakyRelu, 16, 2);
    let lr = 1e-3;
    let (cnet, ch, vars) = candle_enn(&p);
    let params = ParamsAdamW {
        lr,
        weight_decay: 0.0,
        ..ParamsAdamW::default()
    };
    let mut copt = AdamW::new(vars, params).expect("adam");
    let mut net = p.net.clone();
    let mut h = p.h.clone();
    let mut adam = Adam::new(net.n_params(), lr);
    let mut adam_h = Adam::new(h.len(), lr);
    let (mut grad, mut grad_h) = (vec![0.0; net.n_params()], vec![0.0; h.len()]);
    let mut tape = Tape::new();
    let mut dout = vec![0.0; p.rows * p.dout];
    let x = &p.x[..p.rows * p.din];
    let y = &p.y[..p.rows * p.dout];
    for step in 0..STEPS {
        let loss = candle_loss(&cnet, &ch, &p, x, y);
        let reference = scalar(&loss);
        copt.backward_step(&loss).expect("step");

        let grads = Grads {
            params: Some(&mut grad),
            tail: Some(&mut grad_h),
            input: None,
            keep: 0.0,
        };
        let fused = fused_loss(&mut tape, &net, &h, &p, x, y, &mut dout, grads);
        adam.step(net.params_mut(), &grad);
        adam_h.step(&mut h, &grad_h);
        close("adaptation loss", step, fused, reference);
    }
}

/// The update of the candle SAC this project had before the fused trainer, step for step.
struct CandleSac {
    actor: CandleMlp,
    q1: CandleMlp,
    q2: CandleMlp,
    q1t: CandleMlp,
    q2t: CandleMlp,
    log_alpha: Var,
    actor_opt: AdamW,
    critic_opt: AdamW,
    alpha_opt: AdamW,
    ad: usize,
    log_std: (f64, f64),
}

fn cforward(net: &CandleMlp, x: &Tensor, track: bool) -> Tensor {
    let last = net.weights.len() - 1;
    let mut h = x.clone();
    for (i, (w, b)) in net.weights.iter().zip(&net.biases).enumerate() {
        let (w, b) = if track {
            (w.as_tensor().clone(), b.as_tensor().clone())
        } else {
            (w.as_tensor().detach(), b.as_tensor().detach())
        };
        h = h
            .matmul(&w)
            .and_then(|t| t.broadcast_add(&b))
            .expect("layer");
        if i < last {
            h = activation_forward(net.activation, &h).expect("activation");
        }
    }
    h
}

impl CandleSac {
    fn new(nets: &SacNets, lr: f64) -> Self {
        let d = Device::Cpu;
        let c = |m: &Mlp| CandleMlp::from_mlp(m, &d).expect("candle");
        let (actor, q1, q2) = (c(&nets.actor), c(&nets.q1), c(&nets.q2));
        let log_alpha =
            Var::from_tensor(&Tensor::new(&[nets.log_alpha], &d).expect("t")).expect("var");
        let adam = |v| {
            let p = ParamsAdamW {
                lr,
                weight_decay: 0.0,
                ..ParamsAdamW::default()
            };
            AdamW::new(v, p).expect("adam")
        };
        let mut cv = q1.vars();
        cv.extend(q2.vars());
        Self {
            actor_opt: adam(actor.vars()),
            critic_opt: adam(cv),
            alpha_opt: adam(vec![log_alpha.clone()]),
            q1t: c(&nets.q1_target),
            q2t: c(&nets.q2_target),
            actor,
            q1,
            q2,
            log_alpha,
            ad: nets.config().action_dim,
            log_std: (
                f64::from(nets.config().log_std.0),
                f64::from(nets.config().log_std.1),
            ),
        }
    }

    fn sample_pi(&self, obs: &Tensor, noise: &Tensor, track: bool) -> (Tensor, Tensor) {
        let run = || -> candle_core::Result<(Tensor, Tensor)> {
            let ad = self.ad;
            let out = cforward(&self.actor, obs, track);
            let mean = out.narrow(1, 0, ad)?;
            let (lo, hi) = self.log_std;
            let log_std = out
                .narrow(1, ad, ad)?
                .tanh()?
                .affine(0.5 * (hi - lo), 0.5 * (hi + lo))?;
            let u = (mean + (log_std.exp()? * noise)?)?;
            let a = u.tanh()?;
            let gauss =
                ((noise.sqr()? * -0.5)? - &log_std)?.affine(1.0, -0.5 * 1.837_877_066_409_345_5)?;
            let sp = {
                let x = u.affine(-2.0, 0.0)?;
                (x.relu()? + (x.abs()?.neg()?.exp()? + 1.0)?.log()?)?
            };
            let log_det = (u.neg()? - sp)?.affine(2.0, 2.0 * std::f64::consts::LN_2)?;
            let logp = (gauss - log_det)?.sum_keepdim(1)?;
            Ok((a, logp))
        };
        run().expect("sample")
    }

    /// Returns (critic loss, actor loss, alpha used, entropy).
    fn update(
        &mut self,
        b: &Minibatch<'_>,
        noise_next: &[f32],
        noise_pi: &[f32],
        s: &UpdateSettings,
    ) -> [f32; 4] {
        let n = b.rows();
        let ad = self.ad;
        let od = b.obs.len() / n;
        let mut run = || -> candle_core::Result<[f32; 4]> {
            let obs = tensor(b.obs, n, od);
            let act = tensor(b.actions, n, ad);
            let rew = tensor(b.rewards, n, 1);
            let next = tensor(b.next_obs, n, od);
            let term = tensor(b.terminated, n, 1);
            let alpha = f64::from(self.log_alpha.as_tensor().exp()?.to_vec1::<f32>()?[0]);
            let (a2, logp2) = self.sample_pi(&next, &tensor(noise_next, n, ad), false);
            let sa2 = Tensor::cat(&[&next, &a2], 1)?;
            let q_next =
                cforward(&self.q1t, &sa2, false).minimum(&cforward(&self.q2t, &sa2, false))?;
            let soft = (q_next - (logp2 * alpha)?)?;
            let gamma = f64::from(s.gamma);
            let y = (rew + (term.affine(-gamma, gamma)? * soft)?)?.detach();
            let sa = Tensor::cat(&[&obs, &act], 1)?;
            let e1 = (cforward(&self.q1, &sa, true) - &y)?.sqr()?.mean_all()?;
            let e2 = (cforward(&self.q2, &sa, true) - &y)?.sqr()?.mean_all()?;
            let critic_loss = (e1 + e2)?;
            self.critic_opt.backward_step(&critic_loss)?;
            let (a_pi, logp) = self.sample_pi(&obs, &tensor(noise_pi, n, ad), true);
            let sap = Tensor::cat(&[&obs, &a_pi], 1)?;
            let q_pi = cforward(&self.q1, &sap, false).minimum(&cforward(&self.q2, &sap, false))?;
            let actor_loss = ((&logp * alpha)? - q_pi)?.mean_all()?;
            self.actor_opt.backward_step(&actor_loss)?;
            let logp = logp.detach();
            if s.learn_alpha {
                let gap = logp.affine(1.0, f64::from(s.target_entropy))?;
                let loss = self
                    .log_alpha
                    .as_tensor()
                    .broadcast_mul(&gap)?
                    .mean_all()?
                    .neg()?;
                self.alpha_opt.backward_step(&loss)?;
            }
            let tau = f64::from(s.tau);
            for (t, src) in [(&self.q1t, &self.q1), (&self.q2t, &self.q2)] {
                for (tv, sv) in t.vars().iter().zip(src.vars()) {
                    tv.set(&((tv.as_tensor() * (1.0 - tau))? + (sv.as_tensor() * tau)?)?)?;
                }
            }
            let entropy = -scalar(&logp.mean(D::Minus2)?.mean_all()?);
            Ok([
                scalar(&critic_loss),
                scalar(&actor_loss),
                alpha as f32,
                entropy,
            ])
        };
        run().expect("candle update")
    }
}

#[test]
fn sac_update_matches_candle() {
    let (od, ad, n) = (18, 6, 64);
    let lr = 3e-4;
    let cfg = NetConfig {
        observation_dim: od,
        action_dim: ad,
        hidden: vec![64, 64],
        activation: Activation::Relu,
        lr: [lr; 3],
        log_std: (-5.0, 2.0),
        initial_alpha: 1.0,
    };
    let mut rng = StdRng::seed_from_u64(4);
    let mut nets = SacNets::new(cfg, &mut rng).expect("nets");
    let mut reference = CandleSac::new(&nets, lr);
    let settings = UpdateSettings {
        gamma: 0.99,
        tau: 0.005,
        target_entropy: -(ad as f32),
        learn_alpha: true,
    };
    for step in 0..STEPS {
        let obs = uniform(&mut rng, n * od, 2.0);
        let actions = uniform(&mut rng, n * ad, 1.0);
        let rewards = uniform(&mut rng, n, 3.0);
        let next_obs = uniform(&mut rng, n * od, 2.0);
        let terminated: Vec<f32> = (0..n).map(|i| f32::from(i % 9 == 0)).collect();
        let noise_next = uniform(&mut rng, n * ad, 2.0);
        let noise_pi = uniform(&mut rng, n * ad, 2.0);
        let b = Minibatch {
            obs: &obs,
            actions: &actions,
            rewards: &rewards,
            next_obs: &next_obs,
            terminated: &terminated,
        };
        let fused = nets.update(&b, &noise_next, &noise_pi, &settings);
        let want = reference.update(&b, &noise_next, &noise_pi, &settings);
        close("critic loss", step, fused.critic_loss, want[0]);
        close("actor loss", step, fused.actor_loss, want[1]);
        close("alpha", step, fused.alpha, want[2]);
        close("entropy", step, fused.entropy, want[3]);
    }
}

//! Learning hot-path benchmarks, against this machine's own GEMM roofline measured first.
//!
//! - `training/reptile_inner_3x512_b32`: one REPTILE inner SGD-with-momentum step of the paper's
//!   3 × 512 ENN (HalfCheetah sizes: 18 states, 6 actions, embedding 10) at minibatch 32, timed
//!   as one meta-iteration of 194 inner steps (the authors' HalfCheetah-disabled `k`) divided by
//!   194; the summary adds the same with `meta_batch = 2`.
//! - `training/adapt_o16_g5`, `training/adapt_o16_g70`: one control step's online adaptation
//!   (embedding choice among 5 training tasks, copy of `θ*`, g Adam steps on a window of 16).
//! - `training/sac_update_256_b256`, `training/sac_update_128_b128`: one SAC gradient step
//!   (twin critics, actor, temperature, Polyak targets) on HalfCheetah sizes.
//!
//! The summary printed first gives each figure, its GFLOP/s and its share of the measured
//! roofline (a 4096³ product through the same `gemm` calls, measured again right after each
//! figure and printed beside it, since a shared machine's speed drifts between minutes), beside
//! PyTorch's figure for the same step, read from the JSON that `scripts/pytorch-bench.sh`
//! writes (`target/pytorch-bench.json`) when it was written less than an hour earlier on this
//! CPU model, so both sides come from one sitting (`make bench` runs it first); otherwise the
//! line says to run it.

use std::hint::black_box;
use std::time::Instant;

mod common;

use common::{Summary, Torch, print_roofline, random_dataset, roofline_now};
use criterion::{Criterion, criterion_group, criterion_main};
use mac_rl::data::Dataset;
use mac_rl::meta::{ReptileConfig, reptile_train};
use mac_rl::model::{DynamicsModel, ModelConfig, NeuralModel, Window};
use mac_rl::nn::{Activation, Threads, uniform};
use mac_rl::policy::sac::{Minibatch, NetConfig, SacNets, UpdateSettings};
use rand::SeedableRng;
use rand::rngs::StdRng;

const S: usize = 18;
const A: usize = 6;
const EMB: usize = 10;
const TASKS: usize = 5;
const K: usize = 194;

fn model(steps: usize) -> NeuralModel {
    let mut cfg = ModelConfig {
        embedding_dim: EMB,
        activation: Activation::LeakyRelu,
        ..ModelConfig::default()
    };
    cfg.adapt.window = 16;
    cfg.adapt.steps = steps;
    let mut m = NeuralModel::new(S, A, TASKS, cfg).expect("model");
    m.update_normalizer(&[random_dataset(S, A, 2000, 1)]);
    m
}

fn window() -> Window {
    let d = random_dataset(S, A, 16, 99);
    let mut w = Window::new(16);
    for i in 0..d.len() {
        let f = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
        w.push(
            &f(&d.states[i * S..(i + 1) * S]),
            &f(&d.actions[i * A..(i + 1) * A]),
            &f(&d.next_states[i * S..(i + 1) * S]),
        );
    }
    w
}

/// Training FLOPs of one step on `rows` rows: forward, weight gradients, and input gradients
/// of every layer but the first.
fn train_flops(sizes: &[usize], rows: usize) -> f64 {
    let f: usize = sizes.windows(2).map(|w| 2 * w[0] * w[1]).sum();
    (rows * (3 * f - 2 * sizes[0] * sizes[1])) as f64
}

fn sac_nets(hidden: usize) -> SacNets {
    let cfg = NetConfig {
        observation_dim: S,
        action_dim: A,
        hidden: vec![hidden, hidden],
        activation: Activation::Relu,
        lr: [3e-4; 3],
        log_std: (-5.0, 2.0),
        initial_alpha: 1.0,
    };
    SacNets::new(cfg, &mut StdRng::seed_from_u64(0)).expect("nets")
}

struct SacBatch {
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_obs: Vec<f32>,
    terminated: Vec<f32>,
    noise: Vec<f32>,
}

fn sac_batch(n: usize) -> SacBatch {
    let mut rng = StdRng::seed_from_u64(5);
    SacBatch {
        obs: uniform(&mut rng, n * S, 2.0),
        actions: uniform(&mut rng, n * A, 1.0),
        rewards: uniform(&mut rng, n, 1.0),
        next_obs: uniform(&mut rng, n * S, 2.0),
        terminated: vec![0.0; n],
        noise: uniform(&mut rng, 2 * n * A, 1.5),
    }
}

fn sac_step(nets: &mut SacNets, b: &SacBatch) {
    let n = b.rewards.len();
    let mb = Minibatch {
        obs: &b.obs,
        actions: &b.actions,
        rewards: &b.rewards,
        next_obs: &b.next_obs,
        terminated: &b.terminated,
    };
    let s = UpdateSettings {
        gamma: 0.99,
        tau: 0.005,
        target_entropy: -(A as f32),
        learn_alpha: true,
    };
    black_box(nets.update(&mb, &b.noise[..n * A], &b.noise[n * A..], &s));
}

/// SAC update FLOPs: target (actor forward, two target critics), critics (two forwards and
/// backwards), actor loss (actor forward, two critic forwards, two input-gradient passes, actor
/// backward).
fn sac_flops(hidden: usize, n: usize) -> f64 {
    let actor = [S, hidden, hidden, 2 * A];
    let critic = [S + A, hidden, hidden, 1];
    let f = |s: &[usize]| s.windows(2).map(|w| 2 * w[0] * w[1]).sum::<usize>() as f64;
    let (fa, fc) = (f(&actor), f(&critic));
    let input_grad = fc - (2 * critic[0] * critic[1]) as f64;
    n as f64
        * (2.0 * fa
            + 2.0 * fc
            + 2.0 * train_flops(&critic, 1)
            + 2.0 * fc
            + 2.0 * input_grad
            + (train_flops(&actor, 1) - fa))
}

/// Mean seconds per call of `f` over at least `min_secs`, after one warm-up call.
fn time(min_secs: f64, mut f: impl FnMut()) -> f64 {
    f();
    let t = Instant::now();
    let mut reps = 0u32;
    while reps < 3 || t.elapsed().as_secs_f64() < min_secs {
        f();
        reps += 1;
    }
    t.elapsed().as_secs_f64() / f64::from(reps)
}

fn line(
    out: &mut Summary,
    torch: &Torch,
    (label, keys): (&str, &[&str]),
    secs: f64,
    (unit, per): (&str, f64),
    flops: f64,
) {
    let gf = flops / secs / 1e9;
    // The share is taken against a roofline measured right after the figure: this shared
    // machine's GEMM speed moves by tens of percent between minutes.
    let roof = roofline_now();
    println!(
        "{label:<40} {:>8.3} ms {:>9.0} {unit:<10} {:>6.1} GFLOP/s {:>4.0}% of {roof:>5.1}   PyTorch: {}",
        secs * 1e3,
        per / secs,
        gf,
        gf / roof * 100.0,
        torch.ms(keys)
    );
    out.push(label, secs * 1e3, gf, roof, torch, keys);
}

fn benches(c: &mut Criterion) {
    let torch = Torch::load();
    let roof = print_roofline(
        &[
            (32, 512, 512, Threads::Auto),
            (32, 512, 512, Threads::One),
            (512, 512, 32, Threads::Auto),
            (256, 256, 256, Threads::Auto),
            (1024, 512, 512, Threads::Auto),
            (8192, 512, 512, Threads::Auto),
        ],
        &torch,
    );
    let mut out = Summary::new("training", roof, &torch);

    println!("== summary (share of the 4096³ roofline measured right after each line) ==");
    let sets: Vec<Dataset> = (0..TASKS)
        .map(|i| random_dataset(S, A, 2000, 10 + i as u64))
        .collect();
    let sizes = [S + A + EMB, 512, 512, 512, S];
    // PyTorch has no batched REPTILE: meta_batch 2 has no counterpart.
    for (mb, keys) in [
        (1usize, &["reptile_inner", "reptile_inner_1t"][..]),
        (2, &[]),
    ] {
        let mut m = model(5);
        let mut it = 0usize;
        let secs = time(2.0, || {
            let cfg = ReptileConfig {
                iterations: it + 1,
                inner_steps: K,
                meta_batch: mb,
                ..ReptileConfig::default()
            };
            reptile_train(&mut m, &sets, &cfg, it, |_, _| true).expect("train");
            it += 1;
        }) / (K * mb) as f64;
        line(
            &mut out,
            &torch,
            (
                &format!("REPTILE inner step 3×512 b32, meta_batch {mb}"),
                keys,
            ),
            secs,
            ("steps/s", 1.0),
            train_flops(&sizes, 32),
        );
    }
    let w = window();
    for g in [5usize, 70] {
        let m = model(g);
        let secs = time(2.0, || {
            black_box(m.adapt(&w).expect("adapt"));
        });
        let fwd =
            (TASKS * 16) as f64 * sizes.windows(2).map(|w| 2 * w[0] * w[1]).sum::<usize>() as f64;
        let flops = fwd + (g as f64) * train_flops(&sizes, 16);
        line(
            &mut out,
            &torch,
            (
                &format!("adaptation o 16, g {g}"),
                &[&format!("adapt_g{g}")],
            ),
            secs,
            ("steps/s", 1.0),
            flops,
        );
    }
    for (hidden, n) in [(256usize, 256usize), (128, 128)] {
        let mut nets = sac_nets(hidden);
        let b = sac_batch(n);
        let secs = time(2.0, || sac_step(&mut nets, &b));
        line(
            &mut out,
            &torch,
            (
                &format!("SAC update [{hidden}, {hidden}] batch {n}"),
                &[&format!("sac_{hidden}_b{n}")],
            ),
            secs,
            ("updates/s", 1.0),
            sac_flops(hidden, n),
        );
    }
    out.write();

    let mut g = c.benchmark_group("training");
    g.sample_size(10);
    let mut m = model(5);
    let mut it = 0usize;
    g.bench_function("reptile_inner_3x512_b32", |b| {
        b.iter_custom(|iters| {
            // Meta-iterations of K inner steps, the time divided by K: one inner step, as the
            // summary measures it (meta-iterations of one step each would mostly time the
            // outer update).
            let t = Instant::now();
            for _ in 0..iters {
                let cfg = ReptileConfig {
                    iterations: it + 1,
                    inner_steps: K,
                    ..ReptileConfig::default()
                };
                reptile_train(&mut m, &sets, &cfg, it, |_, _| true).expect("train");
                it += 1;
            }
            t.elapsed() / K as u32
        })
    });
    for steps in [5usize, 70] {
        let m = model(steps);
        g.bench_function(format!("adapt_o16_g{steps}"), |b| {
            b.iter(|| black_box(m.adapt(&w).expect("adapt")))
        });
    }
    for (hidden, n) in [(256usize, 256usize), (128, 128)] {
        let mut nets = sac_nets(hidden);
        let batch = sac_batch(n);
        g.bench_function(format!("sac_update_{hidden}_b{n}"), |b| {
            b.iter(|| sac_step(&mut nets, &batch))
        });
    }
    g.finish();
}

criterion_group!(training, benches);
criterion_main!(training);

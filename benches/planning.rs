//! Planner hot-path benchmarks.
//!
//! - `forward`: one batched prediction of a 3 × 512 ENN (HalfCheetah sizes: 18 states, 6
//!   actions, embedding 10) through the fused [`mac_rl::model::FrozenNet`] (the summary also
//!   gives it with SiLU and tanh instead of ReLU).
//! - `control_step`: one control step of random-shooting MPC and of MAC at population 1024 and
//!   8192, horizon 10 and 20. The summary adds MPPI (one iteration), iCEM (three iterations
//!   from the given population, shrinking by 1.25) and random shooting through a K = 5
//!   ensemble under TS∞ (each sequence rolled out once per member: 5 × n × H rows) at 1024
//!   and 8192, horizon 10; the ensemble's rows per second against the single network's show
//!   what a member's row costs.
//! - `reptile`: one REPTILE meta-iteration (k = 20 inner SGD steps at batch 32).
//!
//! Criterion's throughput is set to FLOPs, so its `elem/s` column reads as FLOP/s. A summary is
//! printed first: the machine's own f32 GEMM roofline (a 4096³ product and the ENN's layer
//! shapes through the same `gemm` calls as the planner), then model rows per second, GFLOP/s
//! and the share of the roofline for every case. Each share is taken against a 4096³ roofline
//! measured again right after its figure and printed beside it: on a shared machine that speed
//! moves by tens of percent between minutes (93-144 GFLOP/s seen in one day).
//!
//! Beside each figure stands PyTorch's for the same step, read from the JSON that
//! `scripts/pytorch-bench.sh` writes (`target/pytorch-bench.json`) when it was written less than
//! an hour earlier on this CPU model, so both sides come from one sitting (`make bench` runs it
//! first); otherwise the line says to run it.

use std::hint::black_box;
use std::sync::Arc;
use std::time::Instant;

mod common;

use common::{Summary, Torch, print_roofline, random_dataset, roofline_now};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use mac_rl::data::Dataset;
use mac_rl::meta::{ReptileConfig, reptile_train};
use mac_rl::model::{
    Context, DynamicsModel, Ensemble, EnsembleConfig, ModelConfig, NeuralModel, Propagation,
};
use mac_rl::nn::{Activation, Threads};
use mac_rl::planner::{
    Icem, IcemConfig, Mac, MacConfig, Mppi, MppiConfig, Planner, RandomShooting, ShootingConfig,
};
use mac_rl::policy::FnPolicy;
use mac_rl::task::Task;
use mac_rl::testing::ToyTask;

const S: usize = 18;
const A: usize = 6;
const EMB: usize = 10;

/// A HalfCheetah-sized task: reward = forward velocity − control cost, computed per row.
fn bench_task() -> Arc<dyn Task> {
    Arc::new(ToyTask::new("bench", S, A).rewarding(|obs, action, next| {
        (next[0] - obs[0]) / 0.05 - 0.05 * action.iter().map(|a| a * a).sum::<f64>()
    }))
}

fn model() -> NeuralModel {
    model_with(Activation::default())
}

fn model_with(activation: Activation) -> NeuralModel {
    let cfg = ModelConfig {
        embedding_dim: EMB,
        activation,
        ..ModelConfig::default()
    };
    let mut m = NeuralModel::new(S, A, 5, cfg).expect("model");
    m.update_normalizer(&[random_dataset(S, A, 2000, 1)]);
    m
}

fn summary(
    out: &mut Summary,
    torch: &Torch,
    (label, key): (&str, &str),
    flops: f64,
    rows: f64,
    mut f: impl FnMut(),
) {
    f();
    let reps = 3;
    let t = Instant::now();
    for _ in 0..reps {
        f();
    }
    let dt = t.elapsed().as_secs_f64() / reps as f64;
    // This shared machine's GEMM speed moves by tens of percent between minutes: the share is
    // taken against a roofline measured right after the figure.
    let roof = roofline_now();
    println!(
        "{label:<26} {:>9.2} ms  {:>10.0} rows/s  {:>6.1} GFLOP/s  {:>4.0}% of {roof:>5.1}  PyTorch: {}",
        dt * 1e3,
        rows / dt,
        flops / dt / 1e9,
        flops / dt / 1e9 / roof * 100.0,
        torch.ms(&[key])
    );
    out.push(label, dt * 1e3, flops / dt / 1e9, roof, torch, &[key]);
}

fn benches(c: &mut Criterion) {
    let m = model();
    let ctx = m.task_context(1).expect("context");
    let net = ctx.net.clone().expect("net");
    let fpr = net.flops_per_row() as f64;
    let task = bench_task();
    let policy = Arc::new(FnPolicy::new(S, A, |o: &[f64]| {
        o[..A].iter().map(|v| v.tanh()).collect()
    }));
    let obs: Vec<f64> = (0..S).map(|i| (i as f64 * 0.1).sin()).collect();
    let torch = Torch::load();

    let roof = print_roofline(
        &[
            (256, 512, 512, Threads::One),
            (256, 512, 34, Threads::One),
            (8192, 512, 512, Threads::Auto),
        ],
        &torch,
    );
    let mut out = Summary::new("planning", roof, &torch);
    println!(
        "== summary (mean of 3 after one warm-up; share of the 4096³ roofline measured right after each line) =="
    );
    // The forward pass, and at 8192 rows again with the smooth activations, whose element-wise
    // pass (exp, tanh) is the only difference from ReLU's.
    for (n, act) in [
        (1024usize, Activation::Relu),
        (8192, Activation::Relu),
        (8192, Activation::Silu),
        (8192, Activation::Tanh),
    ] {
        let name = match act {
            Activation::Relu => "relu",
            Activation::Silu => "silu",
            _ => "tanh",
        };
        let (label, other) = match act {
            Activation::Relu => (format!("forward fused  n={n}"), None),
            _ => (
                format!("forward fused  n={n} {act:?}"),
                Some(model_with(act)),
            ),
        };
        let model = other.as_ref().unwrap_or(&m);
        let ctx = model.task_context(1).expect("context");
        let st: Vec<f32> = (0..n * S).map(|i| (i as f32 * 0.37).sin()).collect();
        let ac: Vec<f32> = (0..n * A).map(|i| (i as f32 * 0.11).cos()).collect();
        let mut pred = vec![0.0f32; n * S];
        let key = format!("forward_{n}_{name}");
        summary(
            &mut out,
            &torch,
            (&label, &key),
            fpr * n as f64,
            n as f64,
            || model.predict(&ctx, &st, &ac, &mut pred).expect("predict"),
        );
    }
    for (n, h) in [(1024usize, 10usize), (1024, 20), (8192, 10), (8192, 20)] {
        let mut mpc = RandomShooting::new(
            ShootingConfig {
                population: n,
                horizon: h,
                ..ShootingConfig::default()
            },
            task.clone(),
        )
        .expect("mpc");
        summary(
            &mut out,
            &torch,
            (&format!("MPC step n={n} H={h}"), &format!("mpc_{n}_h{h}")),
            fpr * (n * h) as f64,
            (n * h) as f64,
            || {
                black_box(mpc.plan(&obs, &m, &ctx).expect("plan"));
            },
        );
        let elites = n / 16;
        let mut mac = mac_planner(&m, task.clone(), policy.clone(), n, h, elites);
        let ref_rows = 1 + elites * (h - 1);
        let rows = (n * h + ref_rows) as f64;
        summary(
            &mut out,
            &torch,
            (&format!("MAC step n={n} H={h}"), &format!("mac_{n}_h{h}")),
            fpr * rows,
            rows,
            || {
                black_box(mac.plan(&obs, &m, &ctx).expect("plan"));
            },
        );
    }
    let (ens, ens_ctx) = ensemble(5);
    for n in [1024usize, 8192] {
        let h = 10;
        let mut mppi = Mppi::new(
            MppiConfig {
                population: n,
                horizon: h,
                ..MppiConfig::default()
            },
            task.clone(),
        )
        .expect("mppi");
        let rows = (n * h) as f64;
        summary(
            &mut out,
            &torch,
            (&format!("MPPI step n={n} H={h}"), &format!("mppi_{n}_h{h}")),
            fpr * rows,
            rows,
            || {
                black_box(mppi.plan(&obs, &m, &ctx).expect("plan"));
            },
        );
        let icem_cfg = IcemConfig {
            population: n,
            horizon: h,
            elites: n / 16,
            ..IcemConfig::default()
        };
        let rows = (icem_cfg.rows_per_step() * h) as f64;
        let mut icem = Icem::new(icem_cfg, task.clone()).expect("icem");
        summary(
            &mut out,
            &torch,
            (&format!("iCEM step n={n} H={h}"), &format!("icem_{n}_h{h}")),
            fpr * rows,
            rows,
            || {
                black_box(icem.plan(&obs, &m, &ctx).expect("plan"));
            },
        );
        let mut mpc = RandomShooting::new(
            ShootingConfig {
                population: n,
                horizon: h,
                ..ShootingConfig::default()
            },
            task.clone(),
        )
        .expect("mpc");
        let rows = (5 * n * h) as f64;
        summary(
            &mut out,
            &torch,
            (
                &format!("MPC K=5 TS∞ n={n} H={h}"),
                &format!("ensemble5_{n}_h{h}"),
            ),
            fpr * rows,
            rows,
            || {
                black_box(mpc.plan(&obs, &ens, &ens_ctx).expect("plan"));
            },
        );
    }

    out.write();

    let mut g = c.benchmark_group("forward");
    g.sample_size(10);
    for n in [1024usize, 8192] {
        let st: Vec<f32> = (0..n * S).map(|i| (i as f32 * 0.37).sin()).collect();
        let ac: Vec<f32> = (0..n * A).map(|i| (i as f32 * 0.11).cos()).collect();
        let mut out = vec![0.0f32; n * S];
        g.throughput(Throughput::Elements((fpr * n as f64) as u64));
        g.bench_function(format!("fused/{n}"), |b| {
            b.iter(|| m.predict(&ctx, &st, &ac, &mut out).expect("predict"))
        });
    }
    g.finish();

    let mut g = c.benchmark_group("control_step");
    g.sample_size(10);
    for (n, h) in [(1024usize, 10usize), (1024, 20), (8192, 10), (8192, 20)] {
        let mut mpc = RandomShooting::new(
            ShootingConfig {
                population: n,
                horizon: h,
                ..ShootingConfig::default()
            },
            task.clone(),
        )
        .expect("mpc");
        g.throughput(Throughput::Elements((fpr * (n * h) as f64) as u64));
        g.bench_function(format!("mpc/{n}x{h}"), |b| {
            b.iter(|| mpc.plan(&obs, &m, &ctx).expect("plan"))
        });
        let elites = n / 16;
        let mut mac = mac_planner(&m, task.clone(), policy.clone(), n, h, elites);
        let rows = n * h + 1 + elites * (h - 1);
        g.throughput(Throughput::Elements((fpr * rows as f64) as u64));
        g.bench_function(format!("mac/{n}x{h}"), |b| {
            b.iter(|| mac.plan(&obs, &m, &ctx).expect("plan"))
        });
    }
    g.finish();

    let mut g = c.benchmark_group("reptile");
    g.sample_size(10);
    let datasets: Vec<Dataset> = (0..5).map(|i| random_dataset(S, A, 1000, 10 + i)).collect();
    let inner = 20;
    g.throughput(Throughput::Elements(inner as u64));
    let mut it = 0usize;
    let mut rm = model();
    g.bench_function("meta_iteration_k20_b32 (elem = inner SGD steps)", |b| {
        b.iter(|| {
            let cfg = ReptileConfig {
                iterations: it + 1,
                inner_steps: inner,
                ..ReptileConfig::default()
            };
            reptile_train(&mut rm, &datasets, &cfg, it, |_, _| true).expect("train");
            it += 1;
        })
    });
    g.finish();
}

/// K members of [`model`]'s shape (member k initialised from its own seed) under TS∞, with
/// each member's context of training task 1.
fn ensemble(k: usize) -> (Ensemble, Context) {
    let cfg = ModelConfig {
        embedding_dim: EMB,
        ..ModelConfig::default()
    };
    let config = EnsembleConfig {
        members: k,
        propagation: Propagation::TsInf,
        ..EnsembleConfig::default()
    };
    let mut ens = Ensemble::new(S, A, 5, &cfg, config).expect("ensemble");
    for m in ens.members_mut() {
        m.update_normalizer(&[random_dataset(S, A, 2000, 1)]);
    }
    let members = ens
        .members()
        .iter()
        .map(|m| m.task_context(1).expect("context"))
        .collect();
    let ctx = Context {
        members,
        ..Context::default()
    };
    (ens, ctx)
}

fn mac_planner(
    m: &NeuralModel,
    task: Arc<dyn Task>,
    policy: Arc<dyn mac_rl::policy::Policy>,
    n: usize,
    h: usize,
    elites: usize,
) -> Mac {
    let cfg = MacConfig {
        population: n,
        horizon: h,
        elites,
        ..MacConfig::default()
    };
    Mac::for_model(cfg, task, policy, m, 0).expect("mac")
}

criterion_group!(planning, benches);
criterion_main!(planning);

//! A Gaussian head (`ModelConfig::gaussian`, PETS's probabilistic network) trained with the
//! Gaussian negative log-likelihood learns how noisy each region of the data is, while its mean
//! stays as accurate as the mean-squared-error model's; planning sees the mean, or draws with
//! the head's noise when an ensemble samples (PETS's trajectory sampling), and the model
//! survives a save and load.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

use mac_rl::data::Dataset;
use mac_rl::meta::{ReptileConfig, reptile_train};
use mac_rl::model::{
    DynamicsModel, Ensemble, EnsembleConfig, ModelConfig, ModelError, NeuralModel, Propagation,
};

/// `s' = s + 0.5·a + σ(s)·ε`, with noise σ = 0.01 where s < 0 and 0.2 where s > 0.
const QUIET: f64 = 0.01;
const NOISY: f64 = 0.2;

fn data(seed: u64) -> Dataset {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut d = Dataset::new(1, 1);
    for _ in 0..4000 {
        let s: f64 = rng.random_range(-1.0..1.0);
        let a: f64 = rng.random_range(-1.0..1.0);
        let e: f64 = rng.sample(StandardNormal);
        let sigma = if s < 0.0 { QUIET } else { NOISY };
        d.push(&[s], &[a], &[s + 0.5 * a + sigma * e]);
    }
    d
}

fn trained(gaussian: bool) -> NeuralModel {
    train(gaussian, 0.0, 0.01).unwrap()
}

/// The 2 × 32 network trained by REPTILE (400 iterations of 10 steps) at inner rate `lr`.
fn train(gaussian: bool, nll_beta: f64, lr: f64) -> Result<NeuralModel, ModelError> {
    let cfg = ModelConfig {
        hidden: vec![32, 32],
        embedding_dim: 0,
        seed: 1,
        gaussian,
        nll_beta,
        ..ModelConfig::default()
    };
    let mut m = NeuralModel::new(1, 1, 1, cfg)?;
    let reptile = ReptileConfig {
        iterations: 400,
        inner_steps: 10,
        inner_lr: lr,
        outer_lr: 1.0,
        seed: 2,
        ..ReptileConfig::default()
    };
    reptile_train(&mut m, &[data(0)], &reptile, 0, |_, _| true)?;
    Ok(m)
}

/// Mean absolute error of the predicted next state on the noise-free dynamics at `s`.
fn mean_error(m: &NeuralModel, s: f32) -> f32 {
    let actions: Vec<f32> = (0..21).map(|i| i as f32 / 10.0 - 1.0).collect();
    let states = vec![s; actions.len()];
    let ctx = m.task_context(0).unwrap();
    let mut out = vec![0.0; actions.len()];
    m.predict(&ctx, &states, &actions, &mut out).unwrap();
    out.iter()
        .zip(&actions)
        .map(|(p, a)| (p - (s + 0.5 * a)).abs())
        .sum::<f32>()
        / actions.len() as f32
}

fn noise_at(m: &NeuralModel, s: f32) -> f32 {
    let actions: Vec<f32> = (0..21).map(|i| i as f32 / 10.0 - 1.0).collect();
    let states = vec![s; actions.len()];
    let std = m.aleatoric_std(&states, &actions, None).unwrap().unwrap();
    std.iter().sum::<f32>() / std.len() as f32
}

#[test]
fn the_head_learns_where_the_data_is_noisy_and_its_mean_stays_accurate() {
    let (g, plain) = (trained(true), trained(false));
    assert!(plain.aleatoric_std(&[0.0], &[0.0], None).unwrap().is_none());
    let (quiet, noisy) = (noise_at(&g, -0.5), noise_at(&g, 0.5));
    let (eg, ep) = (mean_error(&g, -0.5), mean_error(&plain, -0.5));
    eprintln!(
        "predicted noise: {quiet:.4} where it is {QUIET}, {noisy:.4} where it is {NOISY}; \
         mean error where quiet: Gaussian {eg:.4}, MSE {ep:.4}"
    );
    assert!(noisy > 4.0 * quiet, "noise {noisy} vs {quiet}");
    assert!((0.12..0.4).contains(&noisy), "noisy region: {noisy}");
    assert!(quiet < 0.06, "quiet region: {quiet}");
    assert!(eg < 0.05 && eg < 2.0 * ep + 0.01, "mean error {eg} vs {ep}");

    // The file keeps the head: the loaded model predicts the same means and noise.
    let path = std::env::temp_dir().join(format!("mac-rl-gaussian-{}.st", std::process::id()));
    g.save(&path).unwrap();
    let back = NeuralModel::load(&path).unwrap();
    std::fs::remove_file(&path).ok();
    assert!(back.config().gaussian);
    assert_eq!(mean_error(&back, -0.5), eg);
    assert_eq!(noise_at(&back, 0.5), noisy);
}

/// Mean and standard deviation of `z`.
fn moments(z: &[f32]) -> (f32, f32) {
    let n = z.len() as f32;
    let m = z.iter().sum::<f32>() / n;
    let v = z.iter().map(|x| (x - m) * (x - m)).sum::<f32>() / n;
    (m, v.sqrt())
}

#[test]
fn a_sampling_ensemble_draws_each_rows_next_state_with_the_heads_noise() {
    let g = trained(true);
    let cfg = |sample| EnsembleConfig {
        members: 2,
        sample,
        propagation: Propagation::TsInf,
        ..EnsembleConfig::default()
    };
    let means = Ensemble::join(vec![g.clone(), g.clone()], cfg(false)).unwrap();
    let draws = Ensemble::join(vec![g.clone(), g.clone()], cfg(true)).unwrap();
    let (ctx_m, ctx_d) = (
        means.task_context(0).unwrap(),
        draws.task_context(0).unwrap(),
    );
    assert!(
        ctx_d
            .members
            .iter()
            .all(|c| c.net.as_ref().unwrap().samples())
    );
    assert!(!ctx_m.members[0].net.as_ref().unwrap().samples());

    // Half the rows where the data is quiet, half where it is noisy.
    let mut rng = StdRng::seed_from_u64(7);
    let n = 4000;
    let states: Vec<f32> = (0..n)
        .map(|i| if i % 2 == 0 { -0.5 } else { 0.5 })
        .collect();
    let actions: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let sigma = g.aleatoric_std(&states, &actions, None).unwrap().unwrap();
    let mut z = vec![Vec::new(); 2];
    for (k, zk) in z.iter_mut().enumerate() {
        let (mut mean, mut draw) = (vec![0.0; n], vec![0.0; n]);
        means
            .predict_member(&ctx_m, k, &states, &actions, &mut mean)
            .unwrap();
        draws
            .predict_member(&ctx_d, k, &states, &actions, &mut draw)
            .unwrap();
        *zk = (0..n).map(|i| (draw[i] - mean[i]) / sigma[i]).collect();
        for (region, name) in [(0, "quiet"), (1, "noisy")] {
            let zr: Vec<f32> = zk.iter().skip(region).step_by(2).copied().collect();
            let (m, s) = moments(&zr);
            eprintln!("member {k}, {name}: z mean {m:.3}, std {s:.3}");
            assert!(m.abs() < 0.08, "member {k}, {name}: z mean {m}");
            assert!((0.93..1.07).contains(&s), "member {k}, {name}: z std {s}");
        }
        // A row's draw is a function of that row: alone or repeated, the same bits.
        let mut alone = vec![0.0; 7];
        draws
            .predict_member(&ctx_d, k, &states[..7], &actions[..7], &mut alone)
            .unwrap();
        assert_eq!(alone, draw[..7]);
        draws
            .predict_member(&ctx_d, k, &states, &actions, &mut mean)
            .unwrap();
        assert_eq!(mean, draw);
    }
    // The members draw independently of each other.
    let (m0, s0) = moments(&z[0]);
    let (m1, s1) = moments(&z[1]);
    let corr = z[0]
        .iter()
        .zip(&z[1])
        .map(|(a, b)| (a - m0) * (b - m1))
        .sum::<f32>()
        / (n as f32 * s0 * s1);
    assert!(corr.abs() < 0.08, "members' draws correlate: {corr}");

    // Sampling needs a head.
    let plain = trained(false);
    assert!(
        Ensemble::join(
            vec![plain.clone()],
            EnsembleConfig {
                members: 1,
                sample: true,
                ..EnsembleConfig::default()
            }
        )
        .is_err()
    );
    let mut plain = plain;
    assert!(plain.set_sampling(Some(1)).is_err());
}

#[test]
fn beta_nll_learns_the_noise_at_a_rate_where_the_plain_likelihood_does_not() {
    // The presets' inner rate 0.1: the plain NLL's gradients (∝ 1/σ²) make the head give up
    // (one variance near its upper bound everywhere); β = 1 still tells the regions apart and
    // keeps the mean as accurate as the squared error's.
    let plain = train(true, 0.0, 0.1).unwrap();
    let (pq, pn) = (noise_at(&plain, -0.5), noise_at(&plain, 0.5));
    let beta = train(true, 1.0, 0.1).unwrap();
    let (quiet, noisy) = (noise_at(&beta, -0.5), noise_at(&beta, 0.5));
    let (eb, ep) = (
        mean_error(&beta, -0.5),
        mean_error(&train(false, 0.0, 0.1).unwrap(), -0.5),
    );
    eprintln!(
        "rate 0.1: plain NLL noise {pq:.4} / {pn:.4}; β-NLL {quiet:.4} / {noisy:.4} \
         (quiet / noisy); mean error where quiet: β-NLL {eb:.4}, MSE {ep:.4}"
    );
    assert!(
        pn < 2.0 * pq,
        "plain NLL separated the regions: {pq} / {pn}"
    );
    assert!(noisy > 4.0 * quiet, "noise {noisy} vs {quiet}");
    assert!(
        (0.12..0.4).contains(&noisy) && quiet < 0.06,
        "{quiet} / {noisy}"
    );
    assert!(eb < 2.0 * ep + 0.01, "mean error {eb} vs {ep}");
}

#[test]
fn nll_beta_outside_its_range_or_without_a_head_is_refused() {
    for (gaussian, beta) in [(true, -0.1), (true, 1.5), (true, f64::NAN), (false, 0.5)] {
        let cfg = ModelConfig {
            gaussian,
            nll_beta: beta,
            ..ModelConfig::default()
        };
        let err = NeuralModel::new(2, 1, 1, cfg).unwrap_err().to_string();
        assert!(err.contains("nll_beta"), "{err}");
    }
}

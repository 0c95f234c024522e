//! A Gaussian head (`ModelConfig::gaussian`, PETS's probabilistic network) trained with the
//! Gaussian negative log-likelihood learns how noisy each region of the data is, while its mean
//! stays as accurate as the mean-squared-error model's; planning sees the mean only, and the
//! model survives a save and load.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

use mac_rl::data::Dataset;
use mac_rl::meta::{ReptileConfig, reptile_train};
use mac_rl::model::{DynamicsModel, ModelConfig, NeuralModel};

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
    let cfg = ModelConfig {
        hidden: vec![32, 32],
        embedding_dim: 0,
        seed: 1,
        gaussian,
        ..ModelConfig::default()
    };
    let mut m = NeuralModel::new(1, 1, 1, cfg).unwrap();
    let reptile = ReptileConfig {
        iterations: 400,
        inner_steps: 10,
        inner_lr: 0.01,
        outer_lr: 1.0,
        seed: 2,
        ..ReptileConfig::default()
    };
    reptile_train(&mut m, &[data(0)], &reptile, 0, |_, _| true).unwrap();
    m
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

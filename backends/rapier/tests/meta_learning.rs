//! Meta-learning end to end on Rapier, on the pendulum's gravity family: after REPTILE training of
//! an ENN, the most likely embedding names the training task a window came from, and FMPC (random
//! shooting on the adapted ENN) beats random actions on unseen gravities.

#![allow(clippy::unwrap_used)]

mod common;

use mac_rl::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn trained(fam: &TaskFamily) -> NeuralModel {
    let data: Vec<Dataset> = fam
        .train
        .iter()
        .enumerate()
        .map(|(i, mt)| {
            let mut env = common::pendulum_env(&mt.params);
            let cfg = CollectConfig {
                rollouts: 10,
                rollout_len: 100,
                seed: 10 + i as u64,
                ..CollectConfig::default()
            };
            collect_random(&mut env, &cfg, |_, _| {}).unwrap()
        })
        .collect();
    mac_rl::testing::trained_small_enn((2, 1), &data, 10, 2000)
}

/// `o` transitions of random actions in `params`, after a few warm-up steps.
fn window_in(params: &TaskParams, seed: u64, o: usize) -> Window {
    let mut env = common::pendulum_env(params);
    let mut rng = StdRng::seed_from_u64(seed);
    let mut obs = env.reset(Some(seed)).unwrap();
    let mut w = Window::new(o);
    for k in 0..(o + 5) {
        let a = [rng.random_range(-1.0..1.0)];
        let s = env.step(&a).unwrap();
        if k >= 5 {
            w.push(&obs, &a, &s.obs);
        }
        obs = s.obs;
    }
    w
}

fn random_return(params: &TaskParams, seed: u64, steps: usize) -> f64 {
    let mut env = common::pendulum_env(params);
    let mut rng = StdRng::seed_from_u64(seed);
    env.reset(Some(seed)).unwrap();
    (0..steps)
        .map(|_| env.step(&[rng.random_range(-1.0..1.0)]).unwrap().reward)
        .sum()
}

#[test]
fn reptile_enn_identifies_gravity_and_fmpc_beats_random_actions() {
    let fam = common::pendulum_family();
    let model = trained(&fam);

    let mut hits = 0;
    let mut total = 0;
    for (i, mt) in fam.train.iter().enumerate() {
        for trial in 0..5 {
            let ctx = model
                .adapt(&window_in(&mt.params, 100 + trial, 16))
                .unwrap();
            total += 1;
            if ctx.likely_task == Some(i) {
                hits += 1;
            } else {
                eprintln!("{}: picked {:?}", mt.name, ctx.likely_task);
            }
        }
    }
    eprintln!("identified {hits}/{total}");
    assert!(hits * 10 >= total * 8, "identified {hits}/{total}");

    let task = common::hold_task(&common::strong_pendulum());
    let steps = 60;
    for mt in &fam.test {
        let mut planner = RandomShooting::new(
            ShootingConfig {
                population: 256,
                horizon: 8,
                seed: 3,
                ..ShootingConfig::default()
            },
            task.clone(),
        )
        .unwrap();
        let mut env = common::pendulum_env(&mt.params);
        let obs = env.reset(Some(7)).unwrap();
        let mut agent = Agent::with_window(&model, &mut planner, 16);
        let recs = agent.run(&mut env, obs, steps, |_| {}).unwrap();
        let fmpc: f64 = recs.iter().map(|r| r.reward).sum();
        let random = random_return(&mt.params, 7, steps);
        let final_angle = recs.last().unwrap().obs[0];
        eprintln!(
            "{}: FMPC return {fmpc:.1} vs random {random:.1}; angle {final_angle:.3}",
            mt.name
        );
        assert!(
            fmpc > 0.5 * random,
            "{}: FMPC {fmpc} vs random {random}",
            mt.name
        );
        assert!(
            (final_angle - 0.3).abs() < 0.12,
            "{}: FMPC ends at {final_angle}, target 0.3",
            mt.name
        );
    }
}

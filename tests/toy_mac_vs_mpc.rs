//! With a reference controller of the reference task, MAC makes the real trajectory in a
//! perturbed task resemble the reference trajectory more closely than MPC does, while still
//! collecting reward.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::sync::Arc;

use mac_rl::planner::Similarity;
use mac_rl::prelude::*;
use mac_rl::testing::{
    ToyRun, cosine, toy_datasets, toy_env, toy_family, toy_reference_policy, trained_small_enn,
};

const STEPS: usize = 80;

fn trained(fam: &TaskFamily) -> NeuralModel {
    let data = toy_datasets(Arc::new(ToyRun), fam, 16, 100, 1).expect("data");
    trained_small_enn((2, 2), &data, 10, 800)
}

/// Real states and total reward of `planner` in `params`.
fn run(
    model: &NeuralModel,
    planner: &mut dyn Planner,
    params: &TaskParams,
) -> (Vec<Vec<f64>>, f64) {
    let mut env = toy_env(Arc::new(ToyRun), params).expect("env");
    let obs = env.reset(Some(21)).expect("reset");
    let mut agent = Agent::with_window(model, planner, 16);
    let recs = agent.run(&mut env, obs, STEPS, |_| {}).expect("run");
    let states = recs.iter().skip(1).map(|r| r.obs.clone()).collect();
    (states, recs.iter().map(|r| r.reward).sum())
}

#[test]
fn mac_tracks_the_reference_behaviour_better_than_mpc() {
    let fam = toy_family();
    let model = trained(&fam);
    let task: Arc<dyn Task> = Arc::new(ToyRun);
    let policy = Arc::new(toy_reference_policy());

    // The reference trajectory: the reference controller in the reference task.
    let mut env = toy_env(task.clone(), &fam.reference.params).unwrap();
    let mut obs = env.reset(Some(21)).unwrap();
    let mut reference = Vec::new();
    let mut reference_reward = 0.0;
    for _ in 0..STEPS {
        let s = env.step(&policy.act(&obs)).unwrap();
        reference_reward += s.reward;
        obs = s.obs;
        reference.push(obs.clone());
    }
    let similarity = |states: &[Vec<f64>]| -> f64 {
        states
            .iter()
            .zip(&reference)
            .map(|(s, r)| cosine(s, r))
            .sum::<f64>()
            / states.len() as f64
    };

    let test = &fam.test[0].params;
    let mac_cfg = MacConfig {
        population: 512,
        horizon: 6,
        elites: 32,
        seed: 4,
        similarity: Similarity::Delta,
        ..MacConfig::default()
    };
    let mut mac = Mac::for_model(mac_cfg, task.clone(), policy.clone(), &model, 0).unwrap();
    let (mac_states, mac_reward) = run(&model, &mut mac, test);
    let mut mpc = RandomShooting::new(
        ShootingConfig {
            population: 512,
            horizon: 6,
            seed: 4,
            ..ShootingConfig::default()
        },
        task.clone(),
    )
    .unwrap();
    let (mpc_states, mpc_reward) = run(&model, &mut mpc, test);

    // The reference controller applied unchanged in the test task (it does not know that the
    // y actuator is reversed), for scale.
    let mut env = toy_env(task.clone(), test).unwrap();
    let mut obs = env.reset(Some(21)).unwrap();
    let mut naive = Vec::new();
    for _ in 0..STEPS {
        obs = env.step(&policy.act(&obs)).unwrap().obs;
        naive.push(obs.clone());
    }
    let (sim_mac, sim_mpc, sim_naive) = (
        similarity(&mac_states),
        similarity(&mpc_states),
        similarity(&naive),
    );
    eprintln!(
        "similarity MAC {sim_mac:.3} MPC {sim_mpc:.3} naive reference {sim_naive:.3}; \
         reward MAC {mac_reward:.1} MPC {mpc_reward:.1} reference task {reference_reward:.1}"
    );
    assert!(sim_mac > sim_mpc + 0.08, "MAC {sim_mac} vs MPC {sim_mpc}");
    assert!(
        sim_mac > sim_naive + 0.08,
        "MAC {sim_mac} vs naive reference {sim_naive}"
    );
    assert!(sim_mac > 0.85, "MAC similarity {sim_mac}");
    // Still collecting reward: about what the reference behaviour earns in its own task.
    assert!(
        mac_reward > 0.7 * reference_reward,
        "MAC reward {mac_reward} vs reference {reference_reward}"
    );
}

//! The same seeds give bit-identical meta-training losses and planned actions.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::sync::Arc;

use mac_rl::prelude::*;
use mac_rl::testing::{ToyRun, toy_datasets, toy_env, toy_family, toy_reference_policy};

fn run_once(seed: u64) -> (Vec<f32>, Vec<Vec<f64>>) {
    let fam = toy_family();
    let task: Arc<dyn Task> = Arc::new(ToyRun);
    let data = toy_datasets(task.clone(), &fam, 4, 50, seed).unwrap();
    let cfg = ModelConfig {
        hidden: vec![32, 32],
        embedding_dim: 3,
        seed,
        adapt: AdaptConfig {
            window: 8,
            steps: 3,
            ..AdaptConfig::default()
        },
        ..ModelConfig::default()
    };
    let mut model = NeuralModel::new(2, 2, fam.train.len(), cfg).unwrap();
    let rc = ReptileConfig {
        iterations: 60,
        inner_steps: 5,
        seed,
        ..ReptileConfig::default()
    };
    let losses = reptile_train(&mut model, &data, &rc, 0, |_, _| true).unwrap();
    let policy = Arc::new(toy_reference_policy());
    let mac_cfg = MacConfig {
        population: 256,
        horizon: 4,
        elites: 16,
        seed,
        ..MacConfig::default()
    };
    let mut mac = Mac::for_model(mac_cfg, task.clone(), policy, &model, 0).unwrap();
    let cem_cfg = CemConfig {
        population: 128,
        horizon: 4,
        elites: 16,
        seed,
        ..CemConfig::default()
    };
    let mut cem = Cem::new(cem_cfg, task.clone()).unwrap();
    let mut actions = Vec::new();
    for planner in [&mut mac as &mut dyn Planner, &mut cem] {
        let mut env = toy_env(task.clone(), &fam.test[0].params).unwrap();
        let obs = env.reset(Some(seed)).unwrap();
        let mut agent = Agent::with_window(&model, planner, 8);
        for r in agent.run(&mut env, obs, 15, |_| {}).unwrap() {
            actions.push(r.action);
        }
    }
    (losses, actions)
}

#[test]
fn same_seed_same_losses_and_actions() {
    let a = run_once(7);
    let b = run_once(7);
    assert_eq!(a.0, b.0, "meta-training losses differ");
    assert_eq!(a.1, b.1, "planned actions differ");
    let c = run_once(8);
    assert_ne!(a.0, c.0, "a different seed should change training");
}

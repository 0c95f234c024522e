//! CEM with the true toy dynamics drives the point mass to the goal.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::sync::Arc;

use mac_rl::prelude::*;
use mac_rl::testing::{ToyModel, ToyParams, ToyReach, toy_env, toy_family};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

#[test]
fn cem_with_true_dynamics_reaches_the_goal() {
    let task = Arc::new(ToyReach::default());
    for mt in [toy_family().train[0].clone(), toy_family().test[0].clone()] {
        let model = ToyModel::new(ToyParams::from_task(&mt.params).unwrap(), 4);
        let cfg = CemConfig {
            population: 200,
            horizon: 12,
            iterations: 4,
            elites: 20,
            seed: 3,
            ..CemConfig::default()
        };
        let mut cem = Cem::new(cfg, task.clone()).unwrap();
        let mut env = toy_env(task.clone(), &mt.params).unwrap();
        let mut obs = env.reset(Some(9)).unwrap();
        let ctx = Context::default();
        let mut dist = f64::INFINITY;
        for _ in 0..60 {
            let a = cem.plan(&obs, &model, &ctx).unwrap();
            obs = env.step(&a).unwrap().obs;
            dist = ((obs[0] - 1.0).powi(2) + (obs[1] - 0.5).powi(2)).sqrt();
        }
        let speed = (obs[2].powi(2) + obs[3].powi(2)).sqrt();
        assert!(dist < 0.1, "{}: distance to goal {dist}", mt.name);
        assert!(speed < 0.5, "{}: still moving at {speed}", mt.name);
    }
}

#[test]
fn random_shooting_beats_random_actions_on_reach() {
    let task = Arc::new(ToyReach::default());
    let mt = toy_family().train[0].clone();
    let model = ToyModel::new(ToyParams::from_task(&mt.params).unwrap(), 4);
    let mut env = toy_env(task.clone(), &mt.params).unwrap();
    let mut planned = 0.0;
    let mut random = 0.0;
    let seeds = 5;
    for seed in 0..seeds {
        let mut rs = RandomShooting::new(
            ShootingConfig {
                population: 500,
                horizon: 10,
                seed,
                ..ShootingConfig::default()
            },
            task.clone(),
        )
        .unwrap();
        let mut obs = env.reset(Some(seed)).unwrap();
        for _ in 0..60 {
            let a = rs.plan(&obs, &model, &Context::default()).unwrap();
            let s = env.step(&a).unwrap();
            planned += s.reward / seeds as f64;
            obs = s.obs;
        }
        // The baseline: uniformly random actions from the same start state.
        env.reset(Some(seed)).unwrap();
        let mut rng = StdRng::seed_from_u64(100 + seed);
        for _ in 0..60 {
            let a = [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)];
            random += env.step(&a).unwrap().reward / seeds as f64;
        }
    }
    // Rewards are minus the distance to the goal: planning must at least halve the summed
    // distance of random actions.
    eprintln!("summed reward: planned {planned:.1}, random actions {random:.1}");
    assert!(
        planned > 0.5 * random,
        "planned {planned} vs random {random}"
    );
}

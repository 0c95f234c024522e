//! CEM with the true toy dynamics drives the point mass to the goal.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::sync::Arc;

use mac_rl::prelude::*;
use mac_rl::testing::{ToyModel, ToyParams, ToyReach, toy_env, toy_family};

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
    let mut rs = RandomShooting::new(
        ShootingConfig {
            population: 500,
            horizon: 10,
            seed: 1,
            ..ShootingConfig::default()
        },
        task.clone(),
    )
    .unwrap();
    let mut env = toy_env(task.clone(), &mt.params).unwrap();
    let mut obs = env.reset(Some(1)).unwrap();
    let mut planned = 0.0;
    for _ in 0..60 {
        let a = rs.plan(&obs, &model, &Context::default()).unwrap();
        let s = env.step(&a).unwrap();
        planned += s.reward;
        obs = s.obs;
    }
    env.reset(Some(1)).unwrap();
    let mut idle = 0.0;
    for _ in 0..60 {
        idle += env.step(&[0.0, 0.0]).unwrap().reward;
    }
    assert!(planned > 0.5 * idle, "planned {planned} vs idle {idle}");
}

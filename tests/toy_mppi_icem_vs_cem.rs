//! MPPI and iCEM with the true toy dynamics reach the goal at least as well as CEM while
//! scoring no more model rows per control step, over several seeds and both a training and a
//! test task; each is deterministic given its seed and forgets its warm start on `reset`.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::sync::Arc;

use mac_rl::prelude::*;
use mac_rl::testing::{ToyModel, ToyParams, ToyReach, toy_env, toy_family};

const STEPS: usize = 40;
const SEEDS: u64 = 4;

/// The summed reward of `STEPS` planned steps from a seeded start.
fn episode(planner: &mut dyn Planner, params: &TaskParams, seed: u64) -> f64 {
    let task = Arc::new(ToyReach::default());
    let model = ToyModel::new(ToyParams::from_task(params).unwrap(), 4);
    let mut env = toy_env(task, params).unwrap();
    let mut obs = env.reset(Some(seed)).unwrap();
    let mut total = 0.0;
    for _ in 0..STEPS {
        let a = planner.plan(&obs, &model, &Context::default()).unwrap();
        let s = env.step(&a).unwrap();
        total += s.reward;
        obs = s.obs;
    }
    total
}

fn cem(seed: u64) -> CemConfig {
    CemConfig {
        population: 100,
        horizon: 12,
        iterations: 4,
        elites: 10,
        seed,
        ..CemConfig::default()
    }
}

fn mppi(seed: u64) -> MppiConfig {
    MppiConfig {
        population: 100,
        horizon: 12,
        iterations: 4,
        lambda: 0.03,
        seed,
        ..MppiConfig::default()
    }
}

fn icem(seed: u64) -> IcemConfig {
    IcemConfig {
        population: 100,
        horizon: 12,
        iterations: 4,
        elites: 10,
        seed,
        ..IcemConfig::default()
    }
}

#[test]
fn mppi_and_icem_match_cem_with_no_more_rows() {
    let cem_rows = cem(0).population * cem(0).iterations;
    assert!(mppi(0).rows_per_step() <= cem_rows);
    assert!(
        icem(0).rows_per_step() <= cem_rows,
        "iCEM scores {} rows against CEM's {cem_rows}",
        icem(0).rows_per_step()
    );
    let task: Arc<dyn Task> = Arc::new(ToyReach::default());
    let fam = toy_family();
    for mt in [&fam.train[0], &fam.test[0]] {
        let (mut c, mut m, mut i) = (0.0, 0.0, 0.0);
        for seed in 0..SEEDS {
            c += episode(
                &mut Cem::new(cem(seed), task.clone()).unwrap(),
                &mt.params,
                seed,
            );
            m += episode(
                &mut Mppi::new(mppi(seed), task.clone()).unwrap(),
                &mt.params,
                seed,
            );
            i += episode(
                &mut Icem::new(icem(seed), task.clone()).unwrap(),
                &mt.params,
                seed,
            );
        }
        eprintln!(
            "{}: summed reward CEM {c:.2}, MPPI {m:.2}, iCEM {i:.2}",
            mt.name
        );
        // Rewards are minus the distance to the goal: "at least as well" with 2 % of slack.
        assert!(m >= 1.02 * c, "{}: MPPI {m} against CEM {c}", mt.name);
        assert!(i >= 1.02 * c, "{}: iCEM {i} against CEM {c}", mt.name);
    }
}

/// Builds a planner from a seed and the task.
type Builder = fn(u64, Arc<dyn Task>) -> Box<dyn Planner>;

#[test]
fn same_seed_same_actions_and_reset_forgets() {
    let task: Arc<dyn Task> = Arc::new(ToyReach::default());
    let mt = toy_family().train[0].clone();
    let model = ToyModel::new(ToyParams::from_task(&mt.params).unwrap(), 4);
    // Near the goal, where the best actions are not at the bounds.
    let obs = [0.9, 0.45, 0.3, -0.2];
    let builders: [(&str, Builder); 2] = [
        ("MPPI", |s, t| Box::new(Mppi::new(mppi(s), t).unwrap())),
        ("iCEM", |s, t| Box::new(Icem::new(icem(s), t).unwrap())),
    ];
    for (name, build) in builders {
        let run = |seed| {
            let mut p = build(seed, task.clone());
            (0..3)
                .map(|_| p.plan(&obs, &model, &Context::default()).unwrap())
                .collect::<Vec<_>>()
        };
        assert_eq!(run(5), run(5), "{name}: same seed, different actions");
        assert_ne!(run(5), run(6), "{name}: the seed changes nothing");
        // The warm start moves the second plan; after `reset` a planner plans as a new one
        // would, except for its random stream.
        let mut p = build(5, task.clone());
        let first = p.plan(&obs, &model, &Context::default()).unwrap();
        p.reset();
        let mut fresh = build(5, task.clone());
        fresh.plan(&obs, &model, &Context::default()).unwrap();
        let after_reset = p.plan(&obs, &model, &Context::default()).unwrap();
        let fresh_second = fresh.plan(&obs, &model, &Context::default()).unwrap();
        assert!(first.iter().all(|v| v.is_finite()));
        assert!(after_reset.iter().all(|v| (-1.0..=1.0).contains(v)));
        assert_ne!(
            after_reset, fresh_second,
            "{name}: reset kept the warm start"
        );
    }
}

//! The paper's task families HalfCheetah-disabled, Ant-disabled and Ant-gravity run on the Rapier
//! robots with the core's task code unchanged: the environment contract holds, batched rewards
//! match, and every meta-task of every family steps without diverging.

#![allow(clippy::unwrap_used)]

use mac_rapier::robots;
use mac_rl::env::{ControlEnv, Environment};
use mac_rl::physics::Physics;
use mac_rl::task::paper::benchmark;
use mac_rl::testing::{check_environment, check_reward_batch};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const FAMILIES: [&str; 3] = ["half_cheetah_disabled", "ant_disabled", "ant_gravity"];

#[test]
fn families_run_on_the_rapier_robots() {
    for name in FAMILIES {
        let b = benchmark(name).unwrap();
        let make = || ControlEnv::new(robots::load(b.robot).unwrap(), b.task.clone()).unwrap();
        // Zero actions from reset must reach the time limit (or a fall) within the bound.
        check_environment(make, b.task.max_episode_steps().map_or(1000, |n| n + 1));
        let mut env = make();
        check_reward_batch(&mut env, 40, 2, 1e-4);
        let mut rng = StdRng::seed_from_u64(9);
        for mt in b.family.train.iter().chain(&b.family.test) {
            let mut env = ControlEnv::with_params(
                robots::load(b.robot).unwrap(),
                b.task.clone(),
                mt.params.clone(),
            )
            .unwrap();
            env.reset(Some(3)).unwrap();
            for _ in 0..10 {
                let a: Vec<f64> = (0..env.action_dim())
                    .map(|_| rng.random_range(-1.0..1.0))
                    .collect();
                let s = env
                    .step(&a)
                    .unwrap_or_else(|e| panic!("{name} / {}: {e}", mt.name));
                if s.done() {
                    break;
                }
            }
        }
    }
}

#[test]
fn the_perturbations_take_effect() {
    // Ant-disabled's test task halves the right back leg: its foot body moves towards the torso.
    let b = benchmark("ant_disabled").unwrap();
    let mut p = robots::load("ant").unwrap();
    let before = p.body_position("lower_leg_4").unwrap();
    p.apply(&b.family.test[0].params).unwrap();
    let after = p.body_position("lower_leg_4").unwrap();
    assert!(after[0] < before[0] - 0.05, "{before:?} -> {after:?}");

    // HalfCheetah-disabled blocks a joint: its motor no longer moves it. Under full torque on
    // that joint alone, the blocked joint moves exactly as it does with no torque at all (the
    // passive motion under gravity), while the free joint moves clearly more.
    let b = benchmark("half_cheetah_disabled").unwrap();
    let blocked = &b.family.test[0].params; // joint 4 (fshin)
    let moved = |params, torque: f64| {
        let mut env = ControlEnv::with_params(
            robots::load("half_cheetah").unwrap(),
            b.task.clone(),
            params,
        )
        .unwrap();
        env.reset(Some(1)).unwrap();
        let q0 = env.physics().qpos()[3 + 4];
        let mut a = vec![0.0; 6];
        a[4] = torque;
        env.step(&a).unwrap();
        env.physics().qpos()[3 + 4] - q0
    };
    let nominal = mac_rl::physics::TaskParams::nominal;
    let passive = moved(nominal(), 0.0);
    let free = moved(nominal(), 1.0) - passive;
    let stuck = moved(blocked.clone(), 1.0) - passive;
    assert!(
        free > 0.05 && stuck.abs() < 1e-9,
        "fshin moved {free} free, {stuck} blocked (beyond its passive motion {passive})"
    );

    // Ant-gravity: under weaker gravity the ant falls more slowly.
    let b = benchmark("ant_gravity").unwrap();
    let height_after = |params: &mac_rl::physics::TaskParams| {
        let mut p = robots::load("ant").unwrap();
        p.apply(params).unwrap();
        p.step(20).unwrap();
        p.qpos()[2]
    };
    let light = height_after(&b.family.test[0].params); // g = -3
    let heavy = height_after(&b.family.test[7].params); // g = -30
    assert!(
        light > heavy + 0.05,
        "z after 0.2 s: {light} (g = -3) vs {heavy} (g = -30)"
    );
}

//! The planner and the task's batched reward on real physics: random-shooting MPC over the
//! engine's own dynamics ([`PhysicsOracle`]) makes the HalfCheetah with a blocked front shin run
//! forward. This separates planner faults from model faults: a learned model can only do worse.

#![allow(clippy::unwrap_used)]

use mac_mujoco::robots;
use mac_rl::model::PhysicsOracle;
use mac_rl::prelude::*;

#[test]
fn random_shooting_on_true_dynamics_runs_forward() {
    let bench = mac_rl::task::paper::benchmark("half_cheetah_disabled").unwrap();
    let params = &bench.family.test[0].params;
    let oracle = PhysicsOracle::new(
        || robots::load(bench.robot).unwrap(),
        bench.task.clone(),
        params,
        2,
    )
    .unwrap();
    let mut env = robots::benchmark_env(&bench, params).unwrap();
    let cfg = ShootingConfig {
        population: 128,
        horizon: 8,
        seed: 3,
        ..ShootingConfig::default()
    };
    let mut planner = RandomShooting::new(cfg, bench.task.clone()).unwrap();
    let mut obs = env.reset(Some(0)).unwrap();
    let x0 = obs[0];
    let mut total = 0.0;
    for _ in 0..60 {
        let a = planner.plan(&obs, &oracle, &Context::default()).unwrap();
        let step = env.step(&a).unwrap();
        total += step.reward;
        obs = step.obs;
    }
    let (distance, upright) = (obs[0] - x0, obs[2].abs() < 1.0);
    println!("oracle MPC: 60 steps, total reward {total:.1}, distance {distance:.2} m");
    assert!(total > 25.0, "total reward {total:.1}");
    assert!(
        distance > 1.0 && upright,
        "distance {distance:.2}, pitch {:.2}",
        obs[2]
    );
    assert_eq!(oracle.diverged_rows(), 0);
}

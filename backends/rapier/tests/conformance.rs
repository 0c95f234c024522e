//! The core conformance suite (the same code the MuJoCo backend runs) on every shipped robot.

#![allow(clippy::unwrap_used)]

mod common;

use std::sync::Arc;

use mac_rapier::robots;
use mac_rapier::tasks::JointReach;
use mac_rl::env::ControlEnv;
use mac_rl::testing::{check_environment, check_physics, check_reward_batch};

#[test]
fn every_robot_satisfies_the_physics_contract() {
    check_physics(|| robots::pendulum().unwrap());
    check_physics(|| robots::two_link_arm().unwrap());
    check_physics(|| robots::half_cheetah().unwrap());
    check_physics(|| robots::ant().unwrap());
}

#[test]
fn pendulum_environments_satisfy_the_environment_contract() {
    for mt in common::pendulum_family().train.iter() {
        check_environment(|| common::pendulum_env(&mt.params), 300);
    }
    let mut env = common::pendulum_env(&common::pendulum_family().test[0].params);
    check_reward_batch(&mut env, 200, 3, 1e-5);
}

#[test]
fn joint_reach_runs_on_a_floating_robot() {
    let make = || {
        let p = robots::ant().unwrap();
        let task = Arc::new(JointReach::for_physics(&p, None));
        ControlEnv::new(p, task).unwrap()
    };
    check_environment(make, 120);
    let mut env = make();
    check_reward_batch(&mut env, 50, 1, 1e-5);
}

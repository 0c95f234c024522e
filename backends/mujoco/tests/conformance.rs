//! The core conformance suite on every robot and on every meta-task of every benchmark.

mod common;

use std::sync::Arc;

use mac_mujoco::robots;
use mac_rl::env::ControlEnv;
use mac_rl::physics::Physics;
use mac_rl::task::Task;
use mac_rl::task::ant::Ant;
use mac_rl::task::cheetah::HalfCheetah;
use mac_rl::testing::{check_environment, check_physics, check_reward_batch};

#[test]
fn physics_conforms_on_every_robot_and_perturbation() {
    for name in robots::ROBOTS {
        check_physics(|| robots::load(name).expect("robot loads"));
    }
    // The same checks with each benchmark's first test task applied.
    for bench in common::benchmarks() {
        let params = bench.family.test[0].params.clone();
        check_physics(|| {
            let mut p = robots::load(bench.robot).expect("robot loads");
            p.apply(&params).expect("test task applies");
            p
        });
    }
}

#[test]
fn environment_conforms_on_every_meta_task() {
    for bench in common::benchmarks() {
        let fam = &bench.family;
        for mt in fam.train.iter().chain(&fam.test) {
            check_environment(|| common::env(&bench, &mt.params), 60);
        }
    }
}

#[test]
fn time_limit_truncates() {
    // Short limits so that the conformance suite sees the end of an episode on both robots.
    let tasks: [(&str, Arc<dyn Task>); 3] = [
        (
            "half_cheetah",
            Arc::new(HalfCheetah::new().with_max_steps(Some(25))),
        ),
        (
            "half_cheetah_pier",
            Arc::new(HalfCheetah::pier().with_max_steps(Some(25))),
        ),
        ("ant", Arc::new(Ant::new().with_max_steps(Some(25)))),
    ];
    for (robot, task) in tasks {
        check_environment(
            || ControlEnv::new(robots::load(robot).expect("robot"), task.clone()).expect("env"),
            40,
        );
    }
}

#[test]
fn reward_batch_matches_the_environment_on_every_family() {
    for bench in common::benchmarks() {
        let fam = &bench.family;
        for (k, mt) in std::iter::once(&fam.reference).chain(&fam.test).enumerate() {
            let mut env = common::env(&bench, &mt.params);
            check_reward_batch(&mut env, 150, 7 + k as u64, 1e-5);
        }
    }
}

//! The core conformance suite on every robot and on every meta-task of every benchmark.

mod common;

use std::sync::Arc;

use mac_mujoco::{MujocoPhysics, robots};
use mac_rl::env::ControlEnv;
use mac_rl::physics::{Perturbation, Physics, TaskParams};
use mac_rl::task::Task;
use mac_rl::task::ant::Ant;
use mac_rl::task::cheetah::HalfCheetah;
use mac_rl::testing::{
    FreeFall, PhysicsClaims, check_environment, check_physics_with, check_reward_batch,
};

/// What MuJoCo claims on `robot`: every perturbation its benchmarks' meta-tasks use (those
/// that change the compiled model: a gravity equal to the nominal one is left out) and a tilted
/// gravity, and for the Ant a free fall high above the floor with the ankles inside their range.
fn claims(robot: &str) -> PhysicsClaims<MujocoPhysics> {
    let mut probe = robots::load(robot).expect("robot loads");
    let nominal = probe.model_hash();
    let mut perturbations = vec![
        Perturbation::Gravity {
            value: [1.0, -2.0, -3.0],
        },
        // No benchmark changes a mass; both robots have a torso.
        Perturbation::BodyMass {
            body: "torso".into(),
            scale: 2.0,
        },
    ];
    for bench in common::benchmarks().iter().filter(|b| b.robot == robot) {
        let fam = &bench.family;
        for mt in fam.train.iter().chain(&fam.test) {
            for p in &mt.params.perturbations {
                probe
                    .apply(&TaskParams::nominal().with(p.clone()))
                    .expect("a benchmark's perturbation applies");
                if probe.model_hash() != nominal && !perturbations.contains(p) {
                    perturbations.push(p.clone());
                }
            }
        }
    }
    let free_fall = (robot == "ant").then(|| {
        let mut qpos = probe.qpos0();
        qpos[probe.joint_qpos_index("root").expect("root joint") + 2] = 3.0;
        for k in 0..4 {
            let ankle = probe
                .joint_qpos_index(&format!("ankle_{}", k + 1))
                .expect("ankle");
            qpos[ankle] = if k % 3 == 0 { 0.87 } else { -0.87 };
        }
        FreeFall {
            body: "torso".into(),
            gravity: [0.0, 0.0, -9.81],
            qpos: Some(qpos),
            steps: 30,
        }
    });
    PhysicsClaims {
        perturbations,
        free_fall,
        energy: None,
    }
}

#[test]
fn physics_conforms_on_every_robot_and_perturbation() {
    for name in robots::ROBOTS {
        check_physics_with(|| robots::load(name).expect("robot loads"), &claims(name));
    }
    // The same checks with each benchmark's first test task applied.
    for bench in common::benchmarks() {
        let params = bench.family.test[0].params.clone();
        check_physics_with(
            || {
                let mut p = robots::load(bench.robot).expect("robot loads");
                p.apply(&params).expect("test task applies");
                p
            },
            &claims(bench.robot),
        );
    }
}

#[test]
fn environment_conforms_on_every_meta_task() {
    for bench in common::benchmarks() {
        let fam = &bench.family;
        // Past the time limit, so that every episode ends within the check.
        let max_steps = bench.task.max_episode_steps().map_or(1000, |n| n + 1);
        for mt in fam.train.iter().chain(&fam.test) {
            check_environment(|| common::env(&bench, &mt.params), max_steps);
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

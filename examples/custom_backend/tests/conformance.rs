//! The core's conformance suite on the template backend: what every backend's tests should
//! hold. Copy this file with your crate and list the perturbations your engine supports.

use std::sync::Arc;

use mac_custom_backend::{HoldAngle, PendulumPhysics, pendulum_env, pendulum_family};
use mac_rl::physics::{Perturbation, Physics};
use mac_rl::task::Task;
use mac_rl::testing::{PhysicsClaims, check_environment, check_physics_with, check_reward_batch};

fn claims() -> PhysicsClaims<PendulumPhysics> {
    PhysicsClaims {
        perturbations: vec![
            Perturbation::Gravity {
                value: [1.0, -2.0, -3.0],
            },
            Perturbation::ActuatorGain {
                index: 0,
                gain: 0.5,
            },
            Perturbation::JointDamping {
                joint: "hinge".into(),
                damping: 2.0,
            },
            Perturbation::BodyMass {
                body: "bob".into(),
                scale: 2.0,
            },
        ],
        // The bob hangs on its rod: nothing falls freely.
        free_fall: None,
        energy: Some(PendulumPhysics::energy),
    }
}

#[test]
fn the_pendulum_keeps_the_physics_contract() {
    check_physics_with(PendulumPhysics::default, &claims());
}

#[test]
fn the_contract_holds_on_every_meta_task() {
    let family = pendulum_family();
    for mt in family.train.iter().chain(&family.test) {
        check_physics_with(
            || {
                let mut p = PendulumPhysics::default();
                p.apply(&mt.params)
                    .expect("the family's perturbations apply");
                p
            },
            &claims(),
        );
    }
}

#[test]
fn the_task_keeps_the_environment_contract() {
    let task: Arc<dyn Task> = Arc::new(HoldAngle::default());
    let nominal = pendulum_family().reference.params;
    // Episodes are 100 steps long: 150 is past the limit.
    check_environment(|| pendulum_env(task.clone(), &nominal).expect("env"), 150);
    let mut env = pendulum_env(task.clone(), &nominal).expect("env");
    check_reward_batch(&mut env, 200, 0, 1e-5);
}

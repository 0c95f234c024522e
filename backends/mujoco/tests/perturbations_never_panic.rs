//! Arbitrary task perturbations (the MJCF edits of the task families) never panic the MuJoCo
//! backend: on every shipped robot, any list of perturbations with any values (NaN, infinities,
//! negative or huge factors, unknown bodies and joints, out-of-range actuators) is applied or
//! refused with a typed error; a refused one changes nothing (the compiled model's hash and
//! the state stay), and stepping an accepted one either works or reports divergence.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use mac_mujoco::robots;
use mac_rl::physics::{Perturbation, Physics, PhysicsError, TaskParams};
use proptest::prelude::*;

/// Real names of the robots' bodies and joints, and some that exist nowhere.
const NAMES: [&str; 10] = [
    "torso",
    "bthigh",
    "fshin",
    "ffoot",
    "bfoot",
    "hip_1",
    "ankle_4",
    "aux_3_geom",
    "",
    "no_such",
];

fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -3.0..3.0f64,
        1 => Just(0.0),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e300),
        1 => Just(-1e-300),
    ]
}

fn name() -> impl Strategy<Value = String> {
    prop::sample::select(NAMES.to_vec()).prop_map(String::from)
}

fn perturbation() -> impl Strategy<Value = Perturbation> {
    prop_oneof![
        (value(), value(), value())
            .prop_map(|(x, y, z)| Perturbation::Gravity { value: [x, y, z] }),
        (0usize..12, value()).prop_map(|(index, gain)| Perturbation::ActuatorGain { index, gain }),
        (name(), value())
            .prop_map(|(joint, damping)| Perturbation::JointDamping { joint, damping }),
        (name(), value(), value()).prop_map(|(body, size, length)| Perturbation::LimbScale {
            body,
            size,
            length
        }),
        (name(), value()).prop_map(|(body, scale)| Perturbation::BodyMass { body, scale }),
        (name(), value()).prop_map(|(name, value)| Perturbation::Custom { name, value }),
    ]
}

fn params() -> impl Strategy<Value = TaskParams> {
    prop::collection::vec(perturbation(), 0..4)
        .prop_map(|perturbations| TaskParams { perturbations })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn any_perturbation_is_applied_or_refused(robot in 0usize..3, p in params(), ctrl in value()) {
        let mut physics = robots::load(robots::ROBOTS[robot]).unwrap();
        let (hash, qpos) = (physics.model_hash(), physics.qpos());
        match physics.apply(&p) {
            Err(e) => {
                prop_assert!(!e.to_string().is_empty());
                prop_assert_eq!(physics.model_hash(), hash, "a refused apply changed the model: {}", e);
                prop_assert_eq!(physics.qpos(), qpos);
            }
            Ok(()) => {
                let n = physics.n_actuators();
                let c = vec![if ctrl.is_finite() { ctrl } else { 0.0 }; n];
                physics.set_control(&c).unwrap();
                for _ in 0..20 {
                    match physics.step(1) {
                        Ok(()) => prop_assert!(physics.qpos().iter().all(|v| v.is_finite())),
                        Err(PhysicsError::Diverged { .. }) => break,
                        Err(e) => prop_assert!(false, "stepping {:?}: {}", p, e),
                    }
                }
            }
        }
        // A non-finite control is a typed error, never a panic.
        let n = physics.n_actuators();
        prop_assert!(physics.set_control(&vec![f64::NAN; n]).is_err());
    }
}

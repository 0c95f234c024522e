//! Perturbations are absolute, hashed and reversible; snapshots replay; divergence is an error.

use mac_mujoco::robots;
use mac_rl::physics::{Perturbation, Physics, PhysicsError, TaskParams};
use mac_rl::task::ant::gravity;
use mac_rl::task::cheetah::{JOINTS, NOMINAL_DAMPING, joint_dampings, pier_family};

#[test]
fn perturbations_replace_earlier_ones() {
    let mut p = robots::ant().expect("ant");
    let nominal = p.model_hash();
    p.apply(&gravity(-3.0)).expect("apply");
    assert_eq!(p.gravity(), [0.0, 0.0, -3.0]);
    let low = p.model_hash();
    assert_ne!(low, nominal);
    p.apply(&gravity(-30.0)).expect("apply");
    p.apply(&gravity(-3.0)).expect("apply");
    assert_eq!(p.model_hash(), low, "same task, same compiled model");
    p.apply(&TaskParams::nominal()).expect("apply");
    assert_eq!(p.gravity(), [0.0, 0.0, -9.81]);
    assert_eq!(p.model_hash(), nominal, "nominal again after any task");
    // A fresh instance of the same file hashes the same.
    assert_eq!(robots::ant().expect("ant").model_hash(), nominal);
}

#[test]
fn body_mass_scales_one_body_and_is_undone() {
    let mut p = robots::half_cheetah().expect("cheetah");
    let (torso, thigh) = (
        p.body_mass("torso").expect("torso"),
        p.body_mass("bthigh").expect("bthigh"),
    );
    let heavy = TaskParams::nominal().with(Perturbation::BodyMass {
        body: "torso".into(),
        scale: 2.5,
    });
    p.apply(&heavy).expect("apply");
    let rel = (p.body_mass("torso").expect("torso") / torso - 2.5).abs();
    assert!(rel < 1e-9, "torso mass {torso} scaled by {rel}");
    assert_eq!(
        p.body_mass("bthigh").expect("bthigh"),
        thigh,
        "other bodies keep theirs"
    );
    p.apply(&TaskParams::nominal()).expect("apply");
    assert_eq!(p.body_mass("torso").expect("torso"), torso);
    for scale in [0.0, -1.0, f64::NAN] {
        let bad = TaskParams::nominal().with(Perturbation::BodyMass {
            body: "torso".into(),
            scale,
        });
        assert!(p.apply(&bad).is_err(), "mass scale {scale} must be refused");
    }
    let unknown = TaskParams::nominal().with(Perturbation::BodyMass {
        body: "no_such_body".into(),
        scale: 2.0,
    });
    assert!(matches!(
        p.apply(&unknown),
        Err(PhysicsError::UnknownName { kind: "body", .. })
    ));
}

#[test]
fn joint_damping_is_set_exactly() {
    let mut p = robots::half_cheetah_pier().expect("pier");
    let nominal = p.model_hash();
    // The reference task restates the model's own dampings: the same compiled model.
    p.apply(&joint_dampings(NOMINAL_DAMPING)).expect("apply");
    assert_eq!(p.model_hash(), nominal);
    let test = &pier_family().test[1];
    p.apply(&test.params).expect("apply");
    for (joint, want) in JOINTS.iter().zip([7.2, 6.2, 9.9, 6.0, 9.2, 3.9]) {
        assert_eq!(p.joint_damping(joint).expect("joint"), want);
    }
    assert_eq!(p.joint_damping("blockz_0").expect("block joint"), 0.01);
}

#[test]
fn actuator_gain_changes_the_hash_and_scales_the_control() {
    let mut p = robots::half_cheetah().expect("cheetah");
    let nominal = p.model_hash();
    let half = TaskParams::nominal().with(Perturbation::ActuatorGain {
        index: 2,
        gain: 0.5,
    });
    p.apply(&half).expect("apply");
    assert_ne!(
        p.model_hash(),
        nominal,
        "gains are part of the task's identity"
    );
    p.set_control(&[0.4; 6]).expect("control");
    p.step(1).expect("step");
    let f = p.actuator_force();
    // Motor force in actuation space is the control itself (the gear maps it to torque).
    assert!((f[2] - 0.5 * 0.4).abs() < 1e-12, "0.5 × 0.4, got {}", f[2]);
    assert!((f[1] - 0.4).abs() < 1e-12);
}

#[test]
fn snapshots_belong_to_their_model() {
    let mut p = robots::half_cheetah().expect("cheetah");
    let snap = p.snapshot();
    p.apply(&joint_dampings([1.0; 6])).expect("apply");
    assert!(matches!(
        p.restore(&snap),
        Err(PhysicsError::ForeignSnapshot)
    ));
    let mut ant = robots::ant().expect("ant");
    assert!(matches!(
        ant.restore(&snap),
        Err(PhysicsError::ForeignSnapshot)
    ));
}

#[test]
fn exploding_state_is_a_divergence_error() {
    let mut p = robots::half_cheetah().expect("cheetah");
    let mut v = vec![0.0; 9];
    v[3] = 1e12;
    p.set_state(&p.qpos0(), &v)
        .expect("finite state is accepted");
    // The divergence's time is the substep that reached the bad state (MuJoCo then resets the
    // data, its clock included, and stepping stops there).
    let dt = p.timestep();
    match p.step(5) {
        Err(PhysicsError::Diverged { reason, time }) => {
            assert!(reason.contains("MuJoCo"), "{reason}");
            // 10¹² rad/s is caught in the first substep, not after the five.
            assert!((time - dt).abs() < 1e-12, "{time} {dt}");
        }
        other => panic!("expected Diverged, got {other:?}"),
    }
    p.reset().expect("usable after reset");
    p.step(5).expect("steps again");
}

#[test]
fn body_queries_see_the_current_state() {
    let mut p = robots::half_cheetah().expect("cheetah");
    p.set_control(&[0.0; 6]).expect("control");
    let z0 = p.body_position("torso").expect("torso")[2];
    p.step(3).expect("step");
    // Three semi-implicit Euler steps of free fall: z drops by g dt² (1 + 2 + 3).
    let z = p.body_position("torso").expect("torso")[2];
    assert!((z0 - z - 9.81 * 1e-4 * 6.0).abs() < 1e-9, "drop {}", z0 - z);
    let v = p.body_linear_velocity("torso").expect("torso");
    assert!((v[2] + 9.81 * 0.03).abs() < 1e-9, "vz {}", v[2]);
    let quat = p.body_orientation("torso").expect("torso");
    assert!((quat[0] - 1.0).abs() < 1e-12 && quat[1..].iter().all(|c| c.abs() < 1e-12));
    assert!(matches!(
        p.body_position("no_body"),
        Err(PhysicsError::UnknownName { kind: "body", .. })
    ));
}

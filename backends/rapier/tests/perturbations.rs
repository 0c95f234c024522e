//! `Physics::apply` on Rapier: gravity, actuator gains, joint damping, limb scaling (rebuilt from
//! the URDF), start poses, unknown names, and the divergence watchdog.

#![allow(clippy::unwrap_used)]

mod common;

use mac_rapier::{ActuatorSpec, BasePose, RapierOptions, RapierPhysics, robots};
use mac_rl::physics::{Perturbation, Physics, PhysicsError, TaskParams};

fn swing(p: &mut RapierPhysics, params: &TaskParams, ctrl: f64) -> f64 {
    p.apply(params).unwrap();
    p.set_control(&[ctrl]).unwrap();
    p.step(80).unwrap();
    p.qpos()[0]
}

#[test]
fn gravity_gain_and_damping_change_the_dynamics() {
    let mut p = robots::pendulum().unwrap();
    let n = TaskParams::nominal;
    let nominal = swing(&mut p, &n(), 1.0);
    assert!(nominal > 0.05, "the motor turns the pendulum: {nominal}");
    let blocked = swing(
        &mut p,
        &n().with(Perturbation::ActuatorGain {
            index: 0,
            gain: 0.0,
        }),
        1.0,
    );
    assert!(blocked.abs() < 1e-6, "gain 0 blocks the motor: {blocked}");
    let reversed = swing(
        &mut p,
        &n().with(Perturbation::ActuatorGain {
            index: 0,
            gain: -1.0,
        }),
        1.0,
    );
    assert!(
        (reversed + nominal).abs() < 1e-4,
        "gain −1 reverses: {reversed} vs {nominal}"
    );
    let weak_g = swing(
        &mut p,
        &n().with(Perturbation::Gravity {
            value: [0.0, 0.0, -2.0],
        }),
        1.0,
    );
    assert!(
        weak_g > 1.5 * nominal,
        "less gravity, larger swing: {weak_g} vs {nominal}"
    );
    let damped = swing(
        &mut p,
        &n().with(Perturbation::JointDamping {
            joint: "hinge".into(),
            damping: 5.0,
        }),
        1.0,
    );
    assert!(
        damped < 0.8 * nominal,
        "damping slows the swing: {damped} vs {nominal}"
    );
    assert!((p.joint_damping("hinge").unwrap() - 5.0).abs() < 1e-6);
    // Applying the nominal task undoes everything.
    assert!((swing(&mut p, &n(), 1.0) - nominal).abs() < 1e-9);
    assert!((p.joint_damping("hinge").unwrap() - 0.05).abs() < 1e-6);
    assert_eq!(p.gravity(), [0.0, 0.0, -9.81]);
}

#[test]
fn unknown_names_are_errors() {
    let mut p = robots::ant().unwrap();
    let n = TaskParams::nominal;
    let bad = [
        n().with(Perturbation::JointDamping {
            joint: "knee".into(),
            damping: 1.0,
        }),
        n().with(Perturbation::LimbScale {
            body: "tail".into(),
            size: 0.5,
            length: 0.5,
        }),
        n().with(Perturbation::ActuatorGain {
            index: 8,
            gain: 0.0,
        }),
    ];
    for params in &bad {
        assert!(
            matches!(p.apply(params), Err(PhysicsError::UnknownName { .. })),
            "{params:?}"
        );
    }
    assert!(matches!(
        p.body_position("tail"),
        Err(PhysicsError::UnknownName { .. })
    ));
}

#[test]
fn halving_an_ant_leg_rebuilds_a_lighter_shorter_leg() {
    let mut p = robots::ant().unwrap();
    let mass = p.total_mass();
    let hash = p.model_hash();
    let foot = |p: &RapierPhysics| p.body_position("lower_leg_1").unwrap();
    let before = foot(&p);
    let snap = p.snapshot();
    let halved = TaskParams::nominal().with(Perturbation::LimbScale {
        body: "aux_1".into(),
        size: 0.5,
        length: 0.5,
    });
    p.apply(&halved).unwrap();
    let after = foot(&p);
    // The thigh runs from (0.2, 0.2) to (0.4, 0.4) of the torso; halved, the ankle sits at 0.3.
    assert!(
        (before[0] - 0.4).abs() < 1e-5 && (after[0] - 0.3).abs() < 1e-5,
        "{before:?} -> {after:?}"
    );
    let lost = mass - p.total_mass();
    // Thigh and shin of one leg keep 1/8 of their mass.
    assert!(
        lost > 0.0 && lost < 0.25 * mass,
        "mass {mass} -> {}",
        p.total_mass()
    );
    assert_ne!(p.model_hash(), hash);
    assert!(
        matches!(p.restore(&snap), Err(PhysicsError::ForeignSnapshot)),
        "a snapshot of the old build"
    );
    p.step(20).unwrap();
    p.apply(&TaskParams::nominal()).unwrap();
    assert!((p.total_mass() - mass).abs() < 1e-6);
    assert_eq!(p.model_hash(), hash);
    assert_eq!(foot(&p), before);
}

#[test]
fn start_pose_sets_qpos0_and_the_bodies() {
    let opts = RapierOptions {
        initial_joints: [("hinge".to_string(), 0.5)].into(),
        base_pose: BasePose {
            position: [1.0, 0.0, 0.0],
            orientation: [1.0, 0.0, 0.0, 0.0],
        },
        ..robots::pendulum_options()
    };
    let mut p = robots::pendulum_with(opts).unwrap();
    assert_eq!(p.qpos0(), vec![0.5]);
    p.reset().unwrap();
    assert!((p.qpos()[0] - 0.5).abs() < 1e-6);
    // Turning about +y by 0.5 rad moves the pole's frame with the pivot at (1, 0, 2).
    let o = p.body_orientation("pole").unwrap();
    assert!(
        (o[0] - 0.25f64.cos()).abs() < 1e-5 && (o[2] - 0.25f64.sin()).abs() < 1e-5,
        "{o:?}"
    );
    assert_eq!(
        p.body_position("pole")
            .unwrap()
            .map(|v| (v * 1e5).round() / 1e5),
        [1.0, 0.0, 2.0]
    );
    // Released from 0.5 rad, it swings back towards 0.
    p.step(20).unwrap();
    assert!(p.qpos()[0] < 0.45);
}

#[test]
fn the_watchdog_stops_an_exploding_state() {
    let opts = RapierOptions {
        actuators: Some(vec![ActuatorSpec::new("hinge", 1e9)]),
        ..robots::pendulum_options()
    };
    let mut p = robots::pendulum_with(opts).unwrap();
    p.set_control(&[1.0]).unwrap();
    let err = p.step(5).unwrap_err();
    assert!(matches!(err, PhysicsError::Diverged { .. }), "{err}");
    // Reset recovers.
    p.reset().unwrap();
    p.set_control(&[0.0]).unwrap();
    p.step(5).unwrap();
}

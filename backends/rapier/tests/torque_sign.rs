//! A positive control turns a joint in the sense its URDF axis says (right-hand rule), with the
//! magnitude gear × control; prismatic joints push along their axis. Torques do not linger after
//! the control returns to zero (Rapier keeps user forces unless cleared).

#![allow(clippy::unwrap_used)]

mod common;

use mac_rapier::{ActuatorSpec, RapierOptions, RapierPhysics};
use mac_rl::physics::Physics;

fn one_joint(kind: &str, axis: &str, gear: f64) -> RapierPhysics {
    let opts = RapierOptions {
        gravity: [0.0; 3],
        floor: None,
        actuators: Some(vec![ActuatorSpec::new("j", gear)]),
        ..RapierOptions::default()
    };
    RapierPhysics::from_urdf_str(&common::one_joint_urdf(kind, axis), opts).unwrap()
}

#[test]
fn positive_torque_follows_the_urdf_axis() {
    for (axis, sign) in [("0 0 1", 1.0), ("0 0 -1", -1.0)] {
        let mut p = one_joint("revolute", axis, 1.0);
        p.set_control(&[0.5]).unwrap();
        p.step(20).unwrap();
        let q = p.qpos()[0];
        assert!(q > 0.0, "axis {axis}: q = {q}");
        // The arm points along +x at q = 0; turning about ±z moves its tip towards ±y.
        let o = p.body_orientation("arm").unwrap();
        assert!(o[3] * sign > 0.0, "axis {axis}: orientation {o:?}");
        // Magnitude: I about the joint = 0.01 + 2 × 0.5² = 0.51; q = ½ (τ / I) t².
        let t = p.time();
        let expected = 0.5 * (0.5 / 0.51) * t * t;
        assert!(
            (q - expected).abs() < 0.05 * expected,
            "axis {axis}: q {q} vs {expected}"
        );
    }
}

#[test]
fn torque_stops_when_the_control_returns_to_zero() {
    let mut p = one_joint("revolute", "0 0 1", 1.0);
    p.set_control(&[1.0]).unwrap();
    p.step(10).unwrap();
    p.set_control(&[0.0]).unwrap();
    p.step(1).unwrap();
    let v1 = p.qvel()[0];
    p.step(30).unwrap();
    let v2 = p.qvel()[0];
    assert!(v1 > 0.1);
    assert!(
        (v2 - v1).abs() < 1e-3 * v1,
        "speed changed without torque: {v1} -> {v2}"
    );
}

#[test]
fn positive_force_pushes_a_prismatic_joint_along_its_axis() {
    for (axis, dir) in [("1 0 0", 1.0), ("-1 0 0", -1.0)] {
        let mut p = one_joint("prismatic", axis, 4.0);
        let x0 = p.body_position("arm").unwrap()[0];
        p.set_control(&[0.5]).unwrap();
        p.step(20).unwrap();
        let q = p.qpos()[0];
        let dx = p.body_position("arm").unwrap()[0] - x0;
        let t = p.time();
        // F = 2 N on 2 kg: q = ½ t².
        let expected = 0.5 * t * t;
        assert!(
            (q - expected).abs() < 0.05 * expected,
            "axis {axis}: q {q} vs {expected}"
        );
        assert!(
            (dx - dir * q).abs() < 1e-4,
            "axis {axis}: moved {dx}, q {q}"
        );
    }
}

//! A pendulum on a spherical joint: three rotational degrees of freedom with a unit quaternion
//! in `qpos` and three angular velocities (child frame) in `qvel`; its small-angle period
//! matches 2π√(L/g) in both swing planes.

#![allow(clippy::unwrap_used)]

use mac_rapier::{RapierOptions, RapierPhysics};
use mac_rl::physics::Physics;

/// A 1 kg bob (small inertia) 1 m below a ball joint at z 2, with a massless frame `tip` at
/// its centre.
const BALL_PENDULUM: &str = r#"<robot name="ball_pendulum">
  <link name="pivot"/>
  <link name="bob">
    <inertial><origin xyz="0 0 -1"/><mass value="1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <collision><origin xyz="0 0 -1"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <link name="tip">
    <inertial><mass value="1e-3"/><inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/></inertial>
  </link>
  <joint name="ball" type="spherical">
    <parent link="pivot"/><child link="bob"/><origin xyz="0 0 2"/>
  </joint>
  <joint name="weld" type="fixed">
    <parent link="bob"/><child link="tip"/><origin xyz="0 0 -1"/>
  </joint>
</robot>"#;

fn pendulum() -> RapierPhysics {
    RapierPhysics::from_urdf_str(BALL_PENDULUM, RapierOptions::default()).unwrap()
}

#[test]
fn the_state_layout_is_a_quaternion_and_three_angular_velocities() {
    let mut p = pendulum();
    assert_eq!(p.ball_joints(), vec!["ball"]);
    assert_eq!(p.n_actuators(), 0, "ball joints are passive");
    assert_eq!(p.qpos0(), vec![1.0, 0.0, 0.0, 0.0]);
    assert_eq!(p.qvel().len(), 3);
    // A state written is the state read back (a quarter turn about z, spinning about the
    // child's x axis).
    let h = 0.5f64.sqrt();
    p.set_state(&[h, 0.0, 0.0, h], &[0.3, 0.0, 0.0]).unwrap();
    let (q, v) = (p.qpos(), p.qvel());
    for (a, b) in q.iter().zip([h, 0.0, 0.0, h]) {
        assert!((a - b).abs() < 1e-5, "{q:?}");
    }
    for (a, b) in v.iter().zip([0.3, 0.0, 0.0]) {
        assert!((a - b).abs() < 1e-5, "{v:?}");
    }
    // Spinning about the child's x axis, which the quarter turn about z points along world y,
    // moves the bob (1 m below) along world x.
    let vb = p.body_linear_velocity("tip").unwrap();
    assert!(vb[0].abs() > 0.2 && vb[1].abs() < 1e-3, "{vb:?}");
}

/// Mean period of the bob's `axis` coordinate from its upward zero crossings.
fn period(tilt_axis: [f64; 3], axis: usize) -> f64 {
    let mut p = pendulum();
    let a = 0.05f64;
    let (s, c) = (a / 2.0).sin_cos();
    let q = [c, s * tilt_axis[0], s * tilt_axis[1], s * tilt_axis[2]];
    p.set_state(&q, &[0.0; 3]).unwrap();
    let mut crossings = Vec::new();
    let mut prev = p.body_position("tip").unwrap()[axis];
    while p.time() < 10.0 {
        p.step(1).unwrap();
        let x = p.body_position("tip").unwrap()[axis];
        if prev < 0.0 && x >= 0.0 {
            let frac = -prev / (x - prev);
            crossings.push(p.time() - p.timestep() * (1.0 - frac));
        }
        prev = x;
        let q = p.qpos();
        let n: f64 = q.iter().map(|v| v * v).sum();
        assert!((n - 1.0).abs() < 1e-4, "the quaternion stays unit: {q:?}");
    }
    assert!(crossings.len() >= 3, "{crossings:?}");
    (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64
}

#[test]
fn small_angle_period_matches_the_formula_in_both_planes() {
    let expected = 2.0 * std::f64::consts::PI * (1.0 / 9.81f64).sqrt();
    // A tilt about y swings the bob along x; a tilt about x swings it along y.
    for (tilt, axis) in [([0.0, 1.0, 0.0], 0), ([1.0, 0.0, 0.0], 1)] {
        let t = period(tilt, axis);
        let err = (t - expected).abs() / expected;
        eprintln!(
            "tilt about {tilt:?}: period {t:.4} s, formula {expected:.4} s ({:.2}%)",
            100.0 * err
        );
        assert!(err < 0.02, "period {t} vs {expected}");
    }
}

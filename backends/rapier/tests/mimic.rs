//! A parallel gripper whose second finger mimics the first (`multiplier`, `offset`): the
//! follower tracks the leader and is not an actuator.

#![allow(clippy::unwrap_used)]

use mac_rapier::{RapierOptions, RapierPhysics};
use mac_rl::physics::Physics;

const GRIPPER: &str = r#"<robot name="gripper">
  <link name="palm">
    <collision><geometry><box size="0.2 0.05 0.05"/></geometry></collision>
  </link>
  <link name="left">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <collision><origin xyz="0 0 0.05"/><geometry><box size="0.02 0.02 0.1"/></geometry></collision>
  </link>
  <link name="right">
    <inertial><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <collision><origin xyz="0 0 0.05"/><geometry><box size="0.02 0.02 0.1"/></geometry></collision>
  </link>
  <joint name="left_finger" type="prismatic">
    <parent link="palm"/><child link="left"/><origin xyz="-0.05 0 0.5"/><axis xyz="1 0 0"/>
    <limit lower="-0.04" upper="0.04" effort="5" velocity="1"/>
  </joint>
  <joint name="right_finger" type="prismatic">
    <parent link="palm"/><child link="right"/><origin xyz="0.05 0 0.5"/><axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.1" effort="5" velocity="1"/>
    <mimic joint="left_finger" multiplier="-1.5" offset="0.01"/>
  </joint>
</robot>"#;

#[test]
fn the_follower_tracks_multiplier_times_the_leader_plus_offset() {
    let mut p = RapierPhysics::from_urdf_str(GRIPPER, RapierOptions::default()).unwrap();
    assert_eq!(p.joint_names(), vec!["left_finger", "right_finger"]);
    assert_eq!(p.actuator_joints(), vec!["left_finger"]);
    assert_eq!(p.mimic_joints(), vec!["right_finger"]);
    // The start pose already satisfies the coupling.
    let q0 = p.qpos0();
    assert!((q0[1] - 0.01).abs() < 1e-6, "{q0:?}");
    let (mut worst, mut amplitude): (f64, f64) = (0.0, 0.0);
    for k in 0..200 {
        // Swing the leader to and fro (between 0 and 2.5 cm, inside its limits).
        let u = 0.01 * (2.0 * std::f64::consts::PI * p.time()).cos();
        p.set_control(&[u]).unwrap();
        p.step(1).unwrap();
        let q = p.qpos();
        if k > 2 {
            worst = worst.max((q[1] - (-1.5 * q[0] + 0.01)).abs());
        }
        amplitude = amplitude.max(q[0].abs());
    }
    let q = p.qpos();
    eprintln!("final {q:?}, leader amplitude {amplitude:.3} m, worst coupling error {worst:.2e} m");
    assert!(amplitude > 0.01, "the leader moved: {amplitude}");
    assert!(worst < 1e-3, "coupling error {worst}");
}

#[test]
fn actuating_a_follower_is_refused() {
    let opts = RapierOptions {
        actuators: Some(vec![mac_rapier::ActuatorSpec::new("right_finger", 1.0)]),
        ..RapierOptions::default()
    };
    let msg = RapierPhysics::from_urdf_str(GRIPPER, opts)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("mimics `left_finger`") && msg.contains("leader"),
        "{msg}"
    );
}

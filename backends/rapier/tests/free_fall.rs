//! A floating robot without a floor falls by ½ g t², keeps its orientation, and reports MuJoCo's
//! free-joint layout (`qpos` = position + quaternion, `qvel` = linear + angular velocity).

#![allow(clippy::unwrap_used)]

use mac_rapier::{Base, BasePose, RapierOptions, RapierPhysics};
use mac_rl::physics::Physics;

const URDF: &str = r#"<robot name="falling">
  <link name="body">
    <inertial><mass value="2"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <collision><geometry><box size="0.2 0.2 0.2"/></geometry></collision>
  </link>
  <link name="flap">
    <inertial><origin xyz="0.2 0 0"/><mass value="0.5"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="hinge" type="revolute">
    <parent link="body"/><child link="flap"/>
    <origin xyz="0.1 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>"#;

#[test]
fn free_fall_matches_half_g_t_squared() {
    let opts = RapierOptions {
        base: Base::Floating,
        base_pose: BasePose {
            position: [1.0, -2.0, 10.0],
            orientation: [1.0, 0.0, 0.0, 0.0],
        },
        floor: None,
        timestep: 0.005,
        ..RapierOptions::default()
    };
    let mut p = RapierPhysics::from_urdf_str(URDF, opts).unwrap();
    assert_eq!(p.qpos0().len(), 8);
    assert_eq!(p.qvel().len(), 7);
    assert_eq!(&p.qpos0()[..7], &[1.0, -2.0, 10.0, 1.0, 0.0, 0.0, 0.0]);
    let g = 9.81;
    p.step(200).unwrap();
    let t = p.time();
    assert!((t - 1.0).abs() < 1e-9);
    let q = p.qpos();
    let v = p.qvel();
    let drop = 10.0 - q[2];
    let expected = 0.5 * g * t * t;
    eprintln!(
        "drop {drop:.4} m vs {expected:.4} m; vz {:.4} vs {:.4}",
        v[2],
        -g * t
    );
    assert!(
        (drop - expected).abs() < 0.01 * expected,
        "drop {drop} vs {expected}"
    );
    assert!(
        (v[2] + g * t).abs() < 0.005 * g * t,
        "vz {} vs {}",
        v[2],
        -g * t
    );
    assert!(
        (q[0] - 1.0).abs() < 1e-4 && (q[1] + 2.0).abs() < 1e-4,
        "no sideways drift"
    );
    assert!(
        (q[3] - 1.0).abs() < 1e-4,
        "orientation unchanged: {:?}",
        &q[3..7]
    );
    let body = p.body_linear_velocity("body").unwrap();
    assert!(
        (body[2] - v[2]).abs() < 1e-4,
        "body velocity {body:?} vs qvel {v:?}"
    );
}

#[test]
fn floating_state_round_trips_through_set_state() {
    let opts = RapierOptions {
        base: Base::Floating,
        floor: None,
        gravity: [0.0; 3],
        ..RapierOptions::default()
    };
    let mut p = RapierPhysics::from_urdf_str(URDF, opts).unwrap();
    // Rotated 90° about z, moving along world x while spinning about the body x axis.
    let h = 0.5f64.sqrt();
    let qpos = [0.3, 0.4, 2.0, h, 0.0, 0.0, h, 0.2];
    let qvel = [1.0, 0.0, 0.5, 0.7, 0.0, 0.0, -0.3];
    p.set_state(&qpos, &qvel).unwrap();
    for (a, b) in p.qpos().iter().zip(&qpos) {
        assert!((a - b).abs() < 1e-5, "qpos {:?} vs {qpos:?}", p.qpos());
    }
    for (a, b) in p.qvel().iter().zip(&qvel) {
        assert!((a - b).abs() < 1e-5, "qvel {:?} vs {qvel:?}", p.qvel());
    }
    let v = p.body_linear_velocity("body").unwrap();
    assert!(
        (v[0] - 1.0).abs() < 1e-5 && (v[2] - 0.5).abs() < 1e-5,
        "{v:?}"
    );
    // The angular velocity is in the body frame: after the 90° yaw body x is world y, and a spin
    // about body x leaves that axis in place (a world-frame reading would tilt it).
    p.step(10).unwrap();
    let o = p.body_orientation("body").unwrap();
    let rot = mac_rapier::rapier3d::math::Rotation::from_xyzw(
        o[1] as f32,
        o[2] as f32,
        o[3] as f32,
        o[0] as f32,
    );
    let body_x = rot * mac_rapier::rapier3d::math::Vector::X;
    // The body x axis is the spin axis: it stays along world y.
    assert!((body_x.y - 1.0).abs() < 1e-3, "body x axis {body_x:?}");
}

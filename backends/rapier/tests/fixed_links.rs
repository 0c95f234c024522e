//! `fuse_fixed_links`: a link welded by a fixed joint, merged into its parent, moves the arm as
//! the separate link did (its mass, offset centre of mass and rotated inertia carried over),
//! and the loader says which links it merged.

#![allow(clippy::unwrap_used)]

use mac_rapier::{Drive, RapierOptions, RapierPhysics};
use mac_rl::physics::Physics;

/// Two arm links with a heavy, offset, rotated block welded between them: shoulder → upper
/// → (fixed, rotated origin) block → elbow → fore. No floor; gravity along -z, the shoulder
/// turning about y so that gravity and the block's inertia both act on the motion.
const ARM: &str = r#"<robot name="arm">
  <link name="base"/>
  <link name="upper"><inertial><origin xyz="0.15 0 0"/><mass value="1"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.008" iyz="0" izz="0.008"/></inertial>
    <collision><origin xyz="0.15 0 0"/><geometry><box size="0.3 0.05 0.05"/></geometry></collision></link>
  <link name="block"><inertial><origin xyz="0.05 0.02 -0.03" rpy="0.4 -0.2 0.7"/><mass value="0.8"/>
    <inertia ixx="0.004" ixy="0.0005" ixz="0" iyy="0.002" iyz="0" izz="0.003"/></inertial>
    <collision><origin xyz="0.05 0 0"/><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="fore"><inertial><origin xyz="0.1 0 0"/><mass value="0.4"/>
    <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="5" velocity="0"/></joint>
  <joint name="weld" type="fixed"><parent link="upper"/><child link="block"/>
    <origin xyz="0.3 0.01 0.02" rpy="0.3 0.2 -0.5"/></joint>
  <joint name="elbow" type="revolute"><parent link="block"/><child link="fore"/>
    <origin xyz="0.1 0 0" rpy="0 0 0.2"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="2" velocity="0"/></joint>
</robot>"#;

fn arm(fuse: bool) -> RapierPhysics {
    let opts = RapierOptions {
        fuse_fixed_links: fuse,
        floor: None,
        drive: Drive::Torque,
        rated_acceleration: None,
        ..RapierOptions::default()
    };
    RapierPhysics::from_urdf_str(ARM, opts).unwrap()
}

/// The joint angles every 0.05 s for 1 s under a fixed alternating torque.
fn trajectory(p: &mut RapierPhysics) -> Vec<Vec<f64>> {
    (0..20)
        .map(|k| {
            let u = if k % 8 < 4 { 0.6 } else { -0.6 };
            p.set_control(&[u, -u]).unwrap();
            p.step(5).unwrap();
            p.qpos()
        })
        .collect()
}

#[test]
fn a_fused_fixed_link_moves_the_arm_as_the_separate_link_did() {
    let (mut apart, mut fused) = (arm(false), arm(true));
    assert!(apart.body_names().contains(&"block"));
    assert!(!fused.body_names().contains(&"block"));
    let note = fused.loader_notes().join("\n");
    assert!(note.contains("`block` into `upper`"), "{note}");
    assert!((apart.total_mass() - fused.total_mass()).abs() < 1e-5);
    let (a, f) = (trajectory(&mut apart), trajectory(&mut fused));
    // The first 0.15 s, before the elbow reaches its limit (where any difference is thrown
    // wide): the arm swings by tenths of a radian and the two agree to the order of the step's
    // own error (Rapier's implicit gyroscopic term is taken per body, so one body and two
    // welded ones differ by O(dt)). The merge's arithmetic is tested exactly in the crate.
    let moved = a[..3].iter().flatten().fold(0.0f64, |m, q| m.max(q.abs()));
    assert!(moved > 0.4, "{moved}");
    for (k, (x, y)) in a[..3].iter().zip(&f).enumerate() {
        let gap = x
            .iter()
            .zip(y)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(gap < [1e-4, 1e-3, 5e-3][k], "step {k}: {x:?} against {y:?}");
    }
}

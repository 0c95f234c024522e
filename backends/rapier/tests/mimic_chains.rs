//! A mimic joint whose leader is itself a mimic joint follows the root leader (multipliers
//! multiplied, offsets composed); a loop among mimic joints is a clear error.

#![allow(clippy::unwrap_used)]

mod common;

use mac_rapier::RapierOptions;
use mac_rl::physics::Physics;

/// Three sliders on a palm: `b` mimics `a` (×2 + 0.01), `c` mimics `b` (×−0.5 + 0.02), so
/// c = −a + 0.015.
fn chain(b_leader: &str, a_mimic: &str) -> String {
    let finger = |name: &str, x: f64, mimic: &str| {
        format!(
            r#"<link name="{name}"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <collision><origin xyz="0 0 0.05"/><geometry><box size="0.02 0.02 0.1"/></geometry></collision></link>
  <joint name="{name}" type="prismatic"><parent link="palm"/><child link="{name}"/><origin xyz="{x} 0 0.5"/>
    <axis xyz="1 0 0"/><limit lower="-0.2" upper="0.2" effort="5" velocity="1"/>{mimic}</joint>"#
        )
    };
    format!(
        r#"<robot name="chain">
  <link name="palm"><collision><geometry><box size="0.4 0.05 0.05"/></geometry></collision></link>
  {}
  {}
  {}
</robot>"#,
        finger("a", -0.1, a_mimic),
        finger(
            "b",
            0.0,
            &format!(r#"<mimic joint="{b_leader}" multiplier="2" offset="0.01"/>"#)
        ),
        finger(
            "c",
            0.1,
            r#"<mimic joint="b" multiplier="-0.5" offset="0.02"/>"#
        ),
    )
}

#[test]
fn a_mimic_of_a_mimic_follows_the_root_leader() {
    let dir = common::temp_dir("mimic-chain");
    let opts = RapierOptions {
        initial_joints: [("a".to_string(), 0.05)].into(),
        ..RapierOptions::default()
    };
    let mut p = common::load_written(dir.path(), "chain.urdf", &chain("a", ""), opts).unwrap();
    assert_eq!(p.mimic_joints(), vec!["b", "c"]);
    assert_eq!(p.actuator_joints(), vec!["a"]);
    let q = p.qpos0();
    assert!(
        (q[1] - 0.11).abs() < 1e-6 && (q[2] + 0.035).abs() < 1e-6,
        "{q:?}"
    );
    let mut worst: f64 = 0.0;
    for k in 0..200 {
        let u = 0.01 * (2.0 * std::f64::consts::PI * p.time()).cos();
        p.set_control(&[u]).unwrap();
        p.step(1).unwrap();
        let q = p.qpos();
        if k > 2 {
            worst = worst.max((q[2] - (-q[0] + 0.015)).abs());
        }
    }
    assert!(worst < 1e-3, "c tracks −a + 0.015: worst error {worst}");
}

#[test]
fn a_loop_among_mimic_joints_is_a_clear_error() {
    let dir = common::temp_dir("mimic-loop");
    // b mimics c and c mimics b; a mimics b and is caught in front of the loop.
    let text = chain("c", r#"<mimic joint="b"/>"#);
    let msg = common::load_written(dir.path(), "loop.urdf", &text, RapierOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("mimic joints loop") && msg.contains("`b` → `c` → `b`"),
        "{msg}"
    );
}

//! URDF that ROS tools and other simulators accept loads here too; xacro is refused with a
//! message saying to expand it.

#![allow(clippy::unwrap_used)]

mod common;

use mac_rapier::{RapierOptions, RapierPhysics};
use mac_rl::physics::Physics;

#[test]
fn a_material_inside_geometry_is_ignored() {
    let text = common::one_joint_urdf("revolute", "0 0 1").replace(
        "<geometry><box size=\"1 0.1 0.1\"/></geometry>",
        "<geometry><box size=\"1 0.1 0.1\"/><material name=\"grey\"><color rgba=\"0.5 0.5 0.5 1\"/></material></geometry>",
    );
    assert!(text.contains("<material"));
    let p = RapierPhysics::from_urdf_str(&text, RapierOptions::default()).unwrap();
    assert_eq!(p.joint_names(), vec!["j"]);
    assert!(
        p.loader_notes()
            .iter()
            .any(|n| n.contains("<material> inside <geometry> ignored")),
        "{:?}",
        p.loader_notes()
    );
}

#[test]
fn a_number_with_a_trailing_dot_is_read_as_c_reads_it() {
    let text = common::one_joint_urdf("revolute", "0 0 1").replace(
        "lower=\"-10\" upper=\"10\"",
        "lower=\"-1.57.\" upper=\"1.57\"",
    );
    assert!(text.contains("-1.57."));
    let mut p = RapierPhysics::from_urdf_str(&text, RapierOptions::default()).unwrap();
    assert!(p.loader_notes().iter().any(|n| n.contains("-1.57.")));
    // The limit is -1.57: driving the joint hard negative stops there.
    p.set_control(&[-1.0]).unwrap();
    p.step(300).unwrap();
    let q = p.qpos()[0];
    assert!((q + 1.57).abs() < 0.02, "stopped at the limit: {q}");
}

#[test]
fn xacro_is_refused_with_a_message_to_expand_it() {
    let text = r#"<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="mesh_dir" value="$(optenv MESH_DIR /tmp)"/>
  <link name="base"/>
</robot>"#;
    let msg = RapierPhysics::from_urdf_str(text, RapierOptions::default())
        .unwrap_err()
        .to_string();
    assert!(msg.contains("xacro") && msg.contains("expand"), "{msg}");
}

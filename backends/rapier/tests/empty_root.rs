//! An empty root link (a `world` frame welded to the base by a fixed joint) used to leave "no
//! root link after loading": rapier3d-urdf merged it away. It is kept now, fixed or floating.

#![allow(clippy::unwrap_used)]

mod common;

use mac_rapier::{Base, RapierOptions};
use mac_rl::physics::Physics;

fn with_empty_root(root: &str) -> String {
    common::one_joint_urdf("revolute", "0 0 1").replace(
        "<link name=\"base\"/>",
        &format!(
            "<link name=\"{root}\"/>\n\
             <joint name=\"{root}_joint\" type=\"fixed\"><parent link=\"{root}\"/><child link=\"base\"/></joint>\n\
             <link name=\"base\"><inertial><mass value=\"5\"/>\
             <inertia ixx=\"0.1\" ixy=\"0\" ixz=\"0\" iyy=\"0.1\" iyz=\"0\" izz=\"0.1\"/></inertial>\
             <collision><geometry><box size=\"0.3 0.3 0.3\"/></geometry></collision></link>"
        ),
    )
}

#[test]
fn an_empty_world_root_on_a_fixed_joint_loads_with_a_fixed_base() {
    let dir = common::temp_dir("empty-root-fixed");
    let opts = RapierOptions {
        base: Base::Fixed,
        floor: None,
        ..RapierOptions::default()
    };
    let mut p =
        common::load_written(dir.path(), "world.urdf", &with_empty_root("world"), opts).unwrap();
    assert!(p.body_names().contains(&"world"), "{:?}", p.body_names());
    common::run_for(&mut p, 0.5);
    let base = p.body_position("base").unwrap();
    assert!(base[2].abs() < 1e-6, "the base stays put: {base:?}");
}

#[test]
fn an_empty_root_on_a_fixed_joint_floats_with_a_floating_base() {
    let dir = common::temp_dir("empty-root-floating");
    let opts = RapierOptions {
        base: Base::Floating,
        floor: None,
        auto_height: None,
        ..RapierOptions::default()
    };
    let mut p =
        common::load_written(dir.path(), "base.urdf", &with_empty_root("frame"), opts).unwrap();
    common::run_for(&mut p, 0.5);
    // Free fall: z = −g t²/2 ≈ −1.23 m after 0.5 s.
    let z = p.qpos()[2];
    assert!((z + 1.226).abs() < 0.05, "the robot falls freely: z = {z}");
}

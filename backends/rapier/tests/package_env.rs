//! `ROS_PACKAGE_PATH` is searched for `package://` URIs (one test in its own process, since it
//! sets an environment variable).

#![allow(clippy::unwrap_used)]

mod common;

use mac_rapier::{RapierOptions, RapierPhysics};

#[test]
fn ros_package_path_is_searched() {
    let tmp = common::temp_dir("pkg-env");
    let root = tmp.path();
    let text = common::mesh_arm(
        &root.join("share/my_description/meshes"),
        "package://my_description/meshes/link.stl",
    );
    assert!(RapierPhysics::from_urdf_str(&text, RapierOptions::default()).is_err());
    let paths =
        std::env::join_paths(["/nonexistent", root.join("share").to_str().unwrap()]).unwrap();
    // SAFETY: this test binary has this one test, so no other thread reads the environment.
    unsafe { std::env::set_var("ROS_PACKAGE_PATH", paths) };
    RapierPhysics::from_urdf_str(&text, RapierOptions::default()).unwrap();
}

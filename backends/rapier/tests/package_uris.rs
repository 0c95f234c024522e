//! `package://` mesh URIs resolve as ROS tools do: through `RapierOptions::package_paths` (and
//! `ROS_PACKAGE_PATH`, see `package_env.rs`) and the folders above the URDF named like the
//! package; a miss names the package and the folders searched.

#![allow(clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};

use mac_rapier::{RapierOptions, RapierPhysics};

/// `<root>/ws/src/arms/my_arm_description/{urdf/arm.urdf, meshes/link.stl}`; returns the URDF
/// path and its text.
fn description_package(root: &Path) -> (PathBuf, String) {
    let pkg = root.join("ws/src/arms/my_arm_description");
    std::fs::create_dir_all(pkg.join("urdf")).unwrap();
    let text = common::mesh_arm(
        &pkg.join("meshes"),
        "package://my_arm_description/meshes/link.stl",
    );
    let urdf = pkg.join("urdf/arm.urdf");
    std::fs::write(&urdf, &text).unwrap();
    (urdf, text)
}

#[test]
fn a_folder_above_the_urdf_named_like_the_package_is_found() {
    let tmp = common::temp_dir("pkg-above");
    let root = tmp.path();
    let (urdf, _) = description_package(root);
    let p = RapierPhysics::from_urdf_file(&urdf, RapierOptions::default()).unwrap();
    assert_eq!(p.joint_names(), vec!["j"]);
}

#[test]
fn the_option_search_path_finds_a_package_in_a_workspace() {
    let tmp = common::temp_dir("pkg-option");
    let root = tmp.path();
    let (_, text) = description_package(root);
    let opts = RapierOptions {
        package_paths: vec![root.join("ws")],
        ..RapierOptions::default()
    };
    // Text has no folder of its own: only the search path can find the package.
    RapierPhysics::from_urdf_str(&text, opts).unwrap();
}

#[test]
fn a_missing_package_is_named_with_the_folders_searched() {
    let tmp = common::temp_dir("pkg-miss");
    let root = tmp.path();
    let (_, text) = description_package(root);
    let text = text.replace("my_arm_description", "other_description");
    let path = root.join("elsewhere.urdf");
    std::fs::write(&path, text).unwrap();
    let opts = RapierOptions {
        package_paths: vec![root.join("ws")],
        ..RapierOptions::default()
    };
    let msg = RapierPhysics::from_urdf_file(&path, opts)
        .unwrap_err()
        .to_string();
    for part in [
        "package `other_description` was not found",
        &root.join("ws").display().to_string(),
        "ROS_PACKAGE_PATH",
    ] {
        assert!(msg.contains(part), "`{msg}` should mention `{part}`");
    }
    // A package that exists but lacks the file says so.
    let (_, text) = description_package(root);
    let text = text.replace("meshes/link.stl", "meshes/gone.stl");
    let opts = RapierOptions {
        package_paths: vec![root.join("ws")],
        ..RapierOptions::default()
    };
    let msg = RapierPhysics::from_urdf_str(&text, opts)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("has no file `meshes/gone.stl`"), "{msg}");
}

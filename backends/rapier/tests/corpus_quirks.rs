//! Quirks of published robot files that other tools accept (found in example-robot-data):
//! each loads here, with a loader note where something is dropped.

#![allow(clippy::unwrap_used)]

mod common;

use mac_rapier::RapierOptions;

#[test]
fn a_texture_without_filename_is_dropped_with_a_note() {
    let dir = common::temp_dir("texture-no-filename");
    let text = common::one_joint_urdf("revolute", "0 0 1").replace(
        "</collision>",
        "</collision>\n    <visual><geometry><box size=\"1 0.1 0.1\"/></geometry>\
         <material name=\"grey\"><color rgba=\"0.5 0.5 0.5 1\"/><texture /></material></visual>",
    );
    let p =
        common::load_written(dir.path(), "texture.urdf", &text, RapierOptions::default()).unwrap();
    assert!(
        p.loader_notes().iter().any(|n| n.contains("<texture>")),
        "{:?}",
        p.loader_notes()
    );
}

#[test]
fn a_mimic_on_a_fixed_joint_is_dropped_with_a_note() {
    let dir = common::temp_dir("fixed-mimic");
    let text = common::one_joint_urdf("revolute", "0 0 1").replace(
        "</robot>",
        "<link name=\"tip\"><inertial><mass value=\"0.1\"/>\
         <inertia ixx=\"1e-4\" ixy=\"0\" ixz=\"0\" iyy=\"1e-4\" iyz=\"0\" izz=\"1e-4\"/></inertial></link>\
         <joint name=\"weld\" type=\"fixed\"><parent link=\"arm\"/><child link=\"tip\"/>\
         <mimic joint=\"j\" multiplier=\"1\"/></joint></robot>",
    );
    let p = common::load_written(
        dir.path(),
        "fixed_mimic.urdf",
        &text,
        RapierOptions::default(),
    )
    .unwrap();
    assert!(p.mimic_joints().is_empty());
    assert!(
        p.loader_notes()
            .iter()
            .any(|n| n.contains("<mimic>") && n.contains("`weld`")),
        "{:?}",
        p.loader_notes()
    );
}

#[test]
fn a_package_uri_with_an_empty_host_resolves_like_package_uri() {
    let dir = common::temp_dir("package-triple-slash");
    let pkg = dir.path().join("my_pkg");
    let text = common::mesh_arm(&pkg.join("meshes"), "package:///my_pkg/meshes/link.stl");
    let opts = RapierOptions {
        package_paths: vec![dir.path().to_path_buf()],
        ..RapierOptions::default()
    };
    let p = common::load_written(dir.path(), "triple.urdf", &text, opts).unwrap();
    assert_eq!(p.joint_names(), vec!["j"]);
}

#[test]
fn a_binary_stl_whose_header_starts_with_solid_is_read() {
    let dir = common::temp_dir("stl-solid-header");
    let text = common::mesh_arm(dir.path(), "link.stl");
    // Some exporters write "solid <name>" into the 80-byte header; with 10 triangles the count
    // that follows starts with a line feed, so the file reads as an ASCII STL that breaks off.
    let stl = dir.path().join("link.stl");
    let triangles = common::box_triangles([0.2, 0.03, 0.03]);
    mac_rapier::write_stl(&stl, &triangles[..10]).unwrap();
    let mut bytes = std::fs::read(&stl).unwrap();
    bytes[..80].copy_from_slice(&format!("{:<80}", "solid foot").into_bytes());
    std::fs::write(&stl, bytes).unwrap();
    let opts = RapierOptions {
        floor: None,
        ..RapierOptions::default()
    };
    let p = common::load_written(dir.path(), "solid.urdf", &text, opts).unwrap();
    // The bar (half-height 0.03) hangs on the hinge 1 m up.
    let low = p.lowest_point().unwrap();
    assert!((low - 0.97).abs() < 1e-3, "lowest point {low}");
}

/// The arm of `mesh_arm` with a visual of the same mesh at the collision's origin, then the
/// collision moved to `collision_xyz`.
fn arm_with_visual(dir: &std::path::Path, collision_xyz: &str) -> String {
    common::mesh_arm(dir, "link.stl")
        .replace(
            "<collision>",
            "<visual><origin xyz=\"0.5 0 0\" rpy=\"0 1.57 0\"/>\
             <geometry><mesh filename=\"link.stl\"/></geometry></visual>\n    <collision>",
        )
        .replace(
            "<collision>\n      <origin xyz=\"0.5 0 0\"",
            &format!("<collision>\n      <origin xyz=\"{collision_xyz}\""),
        )
}

#[test]
fn a_collision_mesh_metres_from_its_own_visual_is_named_as_a_likely_defect() {
    let dir = common::temp_dir("displaced-collision");
    // Alex's nub hands: the visual's rpy written into the collision's xyz.
    let text = arm_with_visual(dir.path(), "0.5 1.57 0");
    assert!(text.contains("xyz=\"0.5 1.57 0\""), "{text}");
    let p = common::load_written(dir.path(), "typo.urdf", &text, RapierOptions::default()).unwrap();
    let note = p
        .loader_notes()
        .iter()
        .find(|n| n.contains("likely a defect"))
        .unwrap_or_else(|| panic!("{:?}", p.loader_notes()));
    assert!(note.contains("`arm`") && note.contains("1.57 m"), "{note}");
    // A few millimetres between the two is modelling, not a typo.
    let text = arm_with_visual(dir.path(), "0.5 0.004 0");
    let p = common::load_written(dir.path(), "fine.urdf", &text, RapierOptions::default()).unwrap();
    assert!(
        !p.loader_notes()
            .iter()
            .any(|n| n.contains("likely a defect")),
        "{:?}",
        p.loader_notes()
    );
}

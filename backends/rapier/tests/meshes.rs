//! STL, OBJ and Collada collision meshes load without cargo features: `<scale>` is honoured, moving
//! links get convex shapes (hull or decomposition) and a fixed root keeps its triangles.

#![allow(clippy::unwrap_used)]

mod common;

use mac_rapier::{Base, MeshShapes, RapierOptions, RapierPhysics, write_obj, write_stl};
use mac_rl::physics::Physics;

/// A floating block whose only collision shape is `mesh` (scaled by `scale`), on a fixed
/// child so the robot has a joint.
fn block_urdf(mesh: &str, scale: &str) -> String {
    format!(
        r#"<robot name="block">
  <link name="block">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><geometry><mesh filename="{mesh}" scale="{scale}"/></geometry></collision>
  </link>
  <link name="tag">
    <inertial><mass value="0.01"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
  </link>
  <joint name="weld" type="fixed"><parent link="block"/><child link="tag"/></joint>
</robot>"#
    )
}

/// Where the block's origin comes to rest on the floor.
fn resting_height(urdf: &std::path::Path, shapes: MeshShapes) -> f64 {
    let opts = RapierOptions {
        base: Base::Floating,
        mesh_shapes: shapes,
        ..RapierOptions::default()
    };
    let mut p = RapierPhysics::from_urdf_file(urdf, opts).unwrap();
    p.step(150).unwrap();
    let v = p.qvel();
    assert!(v[..3].iter().all(|x| x.abs() < 0.05), "still moving: {v:?}");
    p.qpos()[2]
}

#[test]
fn stl_obj_and_collada_meshes_rest_at_their_scaled_half_height() {
    let tmp = common::temp_dir("meshes");
    let dir = tmp.path();
    write_stl(&dir.join("cube.stl"), &common::box_triangles([0.1; 3])).unwrap();
    let (v, f) = common::box_mesh([0.1; 3]);
    write_obj(&dir.join("cube.obj"), &v, &f).unwrap();
    common::write_dae(&dir.join("cube.dae"), &v, &f);
    for (file, scale, half) in [
        ("cube.stl", "1 1 1", 0.1),
        ("cube.stl", "2 2 0.5", 0.05),
        ("cube.obj", "1 1 3", 0.3),
        ("cube.dae", "1 1 2", 0.2),
    ] {
        let path = dir.join(format!("block_{}_{}.urdf", file.replace('.', "_"), half));
        std::fs::write(&path, block_urdf(file, scale)).unwrap();
        for shapes in [MeshShapes::Auto, MeshShapes::ConvexDecomposition] {
            let z = resting_height(&path, shapes);
            eprintln!("{file} scale {scale} {shapes:?}: rests at {z:.4} (half-height {half})");
            assert!((z - half).abs() < 0.01, "{file} {scale}: {z} vs {half}");
        }
    }
}

#[test]
fn a_fixed_root_keeps_its_triangle_mesh_and_an_arm_swings_against_it() {
    let tmp = common::temp_dir("mesh-arm");
    let dir = tmp.path();
    write_stl(
        &dir.join("base.stl"),
        &common::box_triangles([0.2, 0.2, 0.05]),
    )
    .unwrap();
    write_stl(
        &dir.join("link.stl"),
        &common::box_triangles([0.25, 0.03, 0.03]),
    )
    .unwrap();
    let urdf = r#"<robot name="mesh_arm">
  <link name="base">
    <collision><origin xyz="0 0 0.05"/><geometry><mesh filename="base.stl"/></geometry></collision>
  </link>
  <link name="arm">
    <inertial><origin xyz="0.25 0 0"/><mass value="1"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <collision><origin xyz="0.25 0 0"/><geometry><mesh filename="link.stl"/></geometry></collision>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="arm"/><origin xyz="0 0 0.5"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="5" velocity="10"/>
  </joint>
</robot>"#;
    let path = dir.join("arm.urdf");
    std::fs::write(&path, urdf).unwrap();
    let mut p = RapierPhysics::from_urdf_file(&path, RapierOptions::default()).unwrap();
    assert_eq!(p.joint_names(), vec!["shoulder"]);
    // Gravity swings the arm down; it stays finite and its tip never goes below the floor.
    for _ in 0..100 {
        p.step(1).unwrap();
        assert!(p.lowest_point().unwrap() > -0.02, "{:?}", p.lowest_point());
    }
    assert!(p.qpos()[0] > 0.3, "the arm swung down: {:?}", p.qpos());
}

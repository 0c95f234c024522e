//! `RapierOptions::max_hull_vertices`: a moving link's collision hull of many vertices is cut
//! down to the limit, with a loader note saying by how much; `None` keeps it whole; fewer than 4
//! is refused.

#![allow(clippy::unwrap_used)]

use mac_rapier::view::PartShape;
use mac_rapier::{Base, RapierOptions, RapierPhysics, write_obj};
use mac_rl::physics::Physics;

/// A floating ball of `n` vertices (radius 0.1 m, a Fibonacci lattice with a fan of triangles
/// that is enough for its hull) on a robot with one hinge, written to `dir`.
fn ball_robot(dir: &std::path::Path, n: usize) -> std::path::PathBuf {
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    let v: Vec<[f32; 3]> = (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
            let rho = (1.0 - z * z).sqrt();
            let a = golden * i as f32;
            [0.1 * rho * a.cos(), 0.1 * rho * a.sin(), 0.1 * z]
        })
        .collect();
    let f: Vec<[u32; 3]> = (1..n as u32 - 1).map(|i| [0, i, i + 1]).collect();
    write_obj(&dir.join("ball.obj"), &v, &f).unwrap();
    let urdf = dir.join("ball.urdf");
    std::fs::write(
        &urdf,
        r#"<robot name="ball">
  <link name="ball">
    <inertial><mass value="1"/><inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.004"/></inertial>
    <collision><geometry><mesh filename="ball.obj"/></geometry></collision>
  </link>
  <link name="flap">
    <inertial><mass value="0.01"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
  </link>
  <joint name="hinge" type="revolute"><parent link="ball"/><child link="flap"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"#,
    )
    .unwrap();
    urdf
}

fn load(urdf: &std::path::Path, max_hull_vertices: Option<usize>) -> RapierPhysics {
    RapierPhysics::from_urdf_file(
        urdf,
        RapierOptions {
            base: Base::Floating,
            max_hull_vertices,
            ..RapierOptions::default()
        },
    )
    .unwrap()
}

fn hull_vertices(p: &RapierPhysics) -> usize {
    p.parts()
        .iter()
        .find_map(|part| match &part.shape {
            PartShape::Mesh { vertices, .. } => Some(vertices.len()),
            _ => None,
        })
        .unwrap()
}

#[test]
fn a_large_hull_is_cut_down_with_a_note_and_still_rests_on_the_floor() {
    let dir = tempfile::tempdir().unwrap();
    let urdf = ball_robot(dir.path(), 300);
    let mut cut = load(&urdf, RapierOptions::default().max_hull_vertices);
    assert_eq!(hull_vertices(&cut), 128);
    let note = cut
        .loader_notes()
        .iter()
        .find(|n| n.contains("max_hull_vertices"))
        .cloned()
        .unwrap();
    assert!(
        note.contains("1 collision hull(s)") && note.contains("128 of 300"),
        "{note}"
    );
    let whole = load(&urdf, None);
    assert_eq!(hull_vertices(&whole), 300);
    assert!(
        !whole
            .loader_notes()
            .iter()
            .any(|n| n.contains("max_hull_vertices"))
    );
    // The cut hull lies inside the full one by millimetres: the ball still rests on it.
    cut.step(100).unwrap();
    let z = cut.qpos()[2];
    assert!((0.09..0.101).contains(&z), "{z}");
}

#[test]
fn fewer_than_four_hull_vertices_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let urdf = ball_robot(dir.path(), 50);
    let err = RapierPhysics::from_urdf_file(
        &urdf,
        RapierOptions {
            max_hull_vertices: Some(3),
            ..RapierOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("max_hull_vertices"), "{err}");
}

//! Shared test helpers: the pendulum environments and small URDFs.

#![allow(dead_code, clippy::unwrap_used)]

use std::sync::Arc;

use mac_rapier::tasks::{JointReach, gravity_family};
use mac_rapier::{ActuatorSpec, RapierOptions, RapierPhysics, robots};
use mac_rl::env::ControlEnv;
use mac_rl::physics::{Physics, TaskParams};
use mac_rl::task::{Task, TaskFamily};

/// The pendulum with a 5 N·m motor: too weak to spin it over the top against the gravities of
/// [`pendulum_family`] (the angle stays in one well), strong enough to hold 0.3 rad in all.
pub fn strong_pendulum() -> RapierPhysics {
    robots::pendulum_with(RapierOptions {
        actuators: Some(vec![ActuatorSpec::new("hinge", 5.0)]),
        ..robots::pendulum_options()
    })
    .unwrap()
}

/// Hold the pendulum at 0.3 rad: the torque needed grows with gravity.
pub fn hold_task(p: &RapierPhysics) -> Arc<dyn Task> {
    let mut t = JointReach::for_physics(p, Some(vec![0.3]));
    t.init_noise = 0.3;
    Arc::new(t)
}

/// Gravity 6, 9, 12, 15 m/s² for training; 7.5 and 13.5 held out.
pub fn pendulum_family() -> TaskFamily {
    gravity_family("pendulum_gravity", &[6.0, 9.0, 12.0, 15.0], &[7.5, 13.5])
}

pub fn pendulum_env(params: &TaskParams) -> ControlEnv<RapierPhysics> {
    let p = strong_pendulum();
    let task = hold_task(&p);
    ControlEnv::with_params(p, task, params.clone()).unwrap()
}

/// A URDF with one link on one joint of the given type and axis, no gravity effect on a
/// vertical axis; `extra` is spliced into the joint element.
pub fn one_joint_urdf(kind: &str, axis: &str) -> String {
    format!(
        r#"<robot name="one_joint">
  <link name="base"/>
  <link name="arm">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <collision>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <geometry><box size="1 0.1 0.1"/></geometry>
    </collision>
  </link>
  <joint name="j" type="{kind}">
    <parent link="base"/>
    <child link="arm"/>
    <origin xyz="0 0 1" rpy="0 0 0"/>
    <axis xyz="{axis}"/>
    <limit lower="-10" upper="10" effort="1" velocity="10"/>
  </joint>
</robot>"#
    )
}

/// Steps `p` until time `t` (whole substeps).
pub fn run_for(p: &mut dyn Physics, t: f64) {
    let n = (t / p.timestep()).round() as usize;
    p.step(n).unwrap();
}

/// A fresh, empty temporary folder for one test, named after it; removed when dropped.
pub fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("mac-rapier-{name}-"))
        .tempdir()
        .unwrap()
}

/// Vertices and outward-wound triangles of a box centred at the origin with half-extents `h`.
pub fn box_mesh(h: [f32; 3]) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let v: Vec<[f32; 3]> = (0..8)
        .map(|i| {
            [
                if i & 1 == 0 { -h[0] } else { h[0] },
                if i & 2 == 0 { -h[1] } else { h[1] },
                if i & 4 == 0 { -h[2] } else { h[2] },
            ]
        })
        .collect();
    let f = vec![
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    (v, f)
}

/// The triangles of [`box_mesh`], for STL.
pub fn box_triangles(h: [f32; 3]) -> Vec<[[f32; 3]; 3]> {
    let (v, f) = box_mesh(h);
    f.iter()
        .map(|t| [v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]])
        .collect()
}

/// A small quadruped: a 0.4 × 0.2 × 0.1 m torso with four legs of a hip and a knee (hinges
/// about y, ±1 rad) and a ball foot; the foot bottoms are 0.33 m below the torso origin when the
/// legs are straight.
pub fn quadruped_urdf() -> String {
    let inertial = |m: f64, i: f64| {
        format!(
            "<inertial><mass value=\"{m}\"/><inertia ixx=\"{i}\" ixy=\"0\" ixz=\"0\" \
             iyy=\"{i}\" iyz=\"0\" izz=\"{i}\"/></inertial>"
        )
    };
    let mut s = format!(
        "<robot name=\"quadruped\">\n<link name=\"torso\">{}<collision><geometry>\
         <box size=\"0.4 0.2 0.1\"/></geometry></collision></link>\n",
        inertial(5.0, 0.05)
    );
    for (leg, x, y) in [
        ("fl", 0.15, 0.1),
        ("fr", 0.15, -0.1),
        ("hl", -0.15, 0.1),
        ("hr", -0.15, -0.1),
    ] {
        s += &format!(
            "<link name=\"{leg}_thigh\">{}<collision><origin xyz=\"0 0 -0.075\"/><geometry>\
             <box size=\"0.04 0.04 0.15\"/></geometry></collision></link>\n\
             <link name=\"{leg}_shin\">{}<collision><origin xyz=\"0 0 -0.075\"/><geometry>\
             <box size=\"0.03 0.03 0.15\"/></geometry></collision><collision>\
             <origin xyz=\"0 0 -0.15\"/><geometry><sphere radius=\"0.03\"/></geometry>\
             </collision></link>\n\
             <joint name=\"{leg}_hip\" type=\"revolute\"><parent link=\"torso\"/>\
             <child link=\"{leg}_thigh\"/><origin xyz=\"{x} {y} 0\"/><axis xyz=\"0 1 0\"/>\
             <limit lower=\"-1\" upper=\"1\" effort=\"10\" velocity=\"10\"/>\
             <dynamics damping=\"0.5\"/></joint>\n\
             <joint name=\"{leg}_knee\" type=\"revolute\"><parent link=\"{leg}_thigh\"/>\
             <child link=\"{leg}_shin\"/><origin xyz=\"0 0 -0.15\"/><axis xyz=\"0 1 0\"/>\
             <limit lower=\"-1\" upper=\"1\" effort=\"10\" velocity=\"10\"/>\
             <dynamics damping=\"0.5\"/></joint>\n",
            inertial(0.3, 0.001),
            inertial(0.3, 0.001),
        );
    }
    s + "</robot>\n"
}

/// Writes `dir/link.stl` (a bar of half-extents 0.2 × 0.03 × 0.03 m) and returns
/// [`one_joint_urdf`] with a hinge about y whose arm collides through the mesh at `uri`.
pub fn mesh_arm(dir: &std::path::Path, uri: &str) -> String {
    std::fs::create_dir_all(dir).unwrap();
    mac_rapier::write_stl(&dir.join("link.stl"), &box_triangles([0.2, 0.03, 0.03])).unwrap();
    one_joint_urdf("revolute", "0 1 0").replace(
        "<box size=\"1 0.1 0.1\"/>",
        &format!("<mesh filename=\"{uri}\"/>"),
    )
}

/// Writes `text` to `name` in `dir` and loads it with `options`.
pub fn load_written(
    dir: &std::path::Path,
    name: &str,
    text: &str,
    options: RapierOptions,
) -> mac_rl::physics::PhysicsResult<RapierPhysics> {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    RapierPhysics::from_urdf_file(&path, options)
}

/// Writes a minimal Collada (`.dae`) document of one mesh: `vertices` and triangles `faces`.
pub fn write_dae(path: &std::path::Path, vertices: &[[f32; 3]], faces: &[[u32; 3]]) {
    let floats: Vec<String> = vertices.iter().flatten().map(|v| v.to_string()).collect();
    let indices: Vec<String> = faces.iter().flatten().map(|i| i.to_string()).collect();
    let text = format!(
        r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="meter" meter="1"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries>
    <geometry id="shape" name="shape"><mesh>
      <source id="shape-positions">
        <float_array id="shape-positions-array" count="{nf}">{floats}</float_array>
        <technique_common>
          <accessor source="#shape-positions-array" count="{nv}" stride="3">
            <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
          </accessor>
        </technique_common>
      </source>
      <vertices id="shape-vertices"><input semantic="POSITION" source="#shape-positions"/></vertices>
      <triangles count="{nt}"><input semantic="VERTEX" source="#shape-vertices" offset="0"/><p>{indices}</p></triangles>
    </mesh></geometry>
  </library_geometries>
  <library_visual_scenes>
    <visual_scene id="scene"><node id="node"><instance_geometry url="#shape"/></node></visual_scene>
  </library_visual_scenes>
  <scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>
"##,
        nf = floats.len(),
        nv = vertices.len(),
        nt = faces.len(),
        floats = floats.join(" "),
        indices = indices.join(" "),
    );
    std::fs::write(path, text).unwrap();
}

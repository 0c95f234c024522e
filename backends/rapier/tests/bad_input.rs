//! Bad input gets a clear `PhysicsError::Model` naming the file and the problem.

#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;

use mac_rapier::{ActuatorSpec, RapierOptions, RapierPhysics};
use mac_rl::physics::PhysicsError;

/// Loads `text` from a file called `name` in a fresh temporary folder and returns the error
/// message.
fn error_of(name: &str, text: &str, opts: RapierOptions) -> String {
    error_in(common::temp_dir("bad-input").path(), name, text, opts)
}

/// [`error_of`] with the file written into `dir` (beside files the URDF refers to).
fn error_in(dir: &Path, name: &str, text: &str, opts: RapierOptions) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    match RapierPhysics::from_urdf_file(&path, opts) {
        Err(e @ PhysicsError::Model { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains(name), "the error must name the file: {msg}");
            msg
        }
        Err(e) => panic!("{name}: expected a Model error, got {e}"),
        Ok(_) => panic!("{name}: loading must fail"),
    }
}

fn expect(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "`{msg}` should mention `{p}`");
    }
}

#[test]
fn malformed_xml_is_reported() {
    let msg = error_of(
        "broken.urdf",
        "<robot name=\"x\"><link name=\"a\">",
        RapierOptions::default(),
    );
    expect(&msg, &["malformed URDF"]);
}

#[test]
fn a_joint_naming_a_missing_link_is_reported() {
    let text = common::one_joint_urdf("revolute", "0 0 1")
        .replace("<child link=\"arm\"/>", "<child link=\"elbow\"/>");
    let msg = error_of("missing_link.urdf", &text, RapierOptions::default());
    expect(&msg, &["joint `j`", "child link `elbow`"]);
}

#[test]
fn an_unknown_actuated_joint_is_reported() {
    let opts = RapierOptions {
        actuators: Some(vec![ActuatorSpec::new("knee", 1.0)]),
        ..RapierOptions::default()
    };
    let msg = error_of(
        "unknown_actuator.urdf",
        &common::one_joint_urdf("revolute", "0 0 1"),
        opts,
    );
    expect(&msg, &["actuated joint `knee`", "movable joints: j"]);
}

#[test]
fn unsupported_joint_types_are_refused() {
    let msg = error_of(
        "planar.urdf",
        &common::one_joint_urdf("planar", "0 0 1"),
        RapierOptions::default(),
    );
    expect(&msg, &["joint `j`", "planar", "cannot model"]);
    let msg = error_of(
        "floating.urdf",
        &common::one_joint_urdf("floating", "0 0 1"),
        RapierOptions::default(),
    );
    expect(&msg, &["floating"]);
}

#[test]
fn a_mimic_of_a_missing_joint_is_dropped_with_a_note() {
    // Refused before; robots from the wild carry such tags (tests/wild_robots.rs).
    let mimic = common::one_joint_urdf("revolute", "0 0 1").replace(
        "</joint>",
        "<mimic joint=\"other\" multiplier=\"2\"/></joint>",
    );
    let p = RapierPhysics::from_urdf_str(&mimic, RapierOptions::default()).unwrap();
    assert!(p.mimic_joints().is_empty());
    assert!(
        p.loader_notes().iter().any(|n| n.contains("`other`")),
        "{:?}",
        p.loader_notes()
    );
}

#[test]
fn a_missing_mesh_file_is_reported() {
    let text = common::one_joint_urdf("revolute", "0 0 1").replace(
        "<box size=\"1 0.1 0.1\"/>",
        "<mesh filename=\"meshes/arm.stl\"/>",
    );
    let msg = error_of("missing_mesh.urdf", &text, RapierOptions::default());
    expect(&msg, &["link `arm`", "meshes/arm.stl", "does not exist"]);
}

#[test]
fn a_missing_file_and_bad_options_are_reported() {
    let err = RapierPhysics::from_urdf_file("/nonexistent/robot.urdf", RapierOptions::default())
        .unwrap_err();
    expect(
        &err.to_string(),
        &["/nonexistent/robot.urdf", "cannot read"],
    );
    let text = common::one_joint_urdf("revolute", "0 0 1");
    let opts = RapierOptions {
        initial_joints: [("elbow".to_string(), 0.3)].into(),
        ..RapierOptions::default()
    };
    let msg = error_of("bad_initial.urdf", &text, opts);
    expect(&msg, &["initial_joints", "`elbow`"]);
    let opts = RapierOptions {
        timestep: 0.0,
        ..RapierOptions::default()
    };
    expect(&error_of("bad_dt.urdf", &text, opts), &["timestep"]);
    let opts = RapierOptions {
        solver_iterations: 0,
        ..RapierOptions::default()
    };
    expect(
        &error_of("bad_iterations.urdf", &text, opts),
        &["solver_iterations"],
    );
    let opts = RapierOptions {
        pgs_iterations: 0,
        ..RapierOptions::default()
    };
    expect(&error_of("bad_pgs.urdf", &text, opts), &["pgs_iterations"]);
    for soft_ccd in [-0.1, f64::NAN] {
        let opts = RapierOptions {
            soft_ccd,
            ..RapierOptions::default()
        };
        expect(&error_of("bad_ccd.urdf", &text, opts), &["soft_ccd"]);
    }
    // A string is named `<string>`.
    let err = RapierPhysics::from_urdf_str("<robot", RapierOptions::default()).unwrap_err();
    expect(&err.to_string(), &["<string>"]);
}

#[test]
fn what_stays_unsupported_is_refused_with_what_to_do() {
    let base = common::one_joint_urdf("revolute", "0 0 1");
    let msg = error_of(
        "planar_hint.urdf",
        &common::one_joint_urdf("planar", "0 0 1"),
        RapierOptions::default(),
    );
    expect(&msg, &["two prismatic joints"]);
    let msg = error_of(
        "floating_hint.urdf",
        &common::one_joint_urdf("floating", "0 0 1"),
        RapierOptions::default(),
    );
    expect(&msg, &["Base::Floating", "--floating"]);
    // Mesh formats other than STL, OBJ and Collada.
    let tmp = common::temp_dir("bad-input-mesh");
    let dir = tmp.path();
    std::fs::write(dir.join("arm.ply"), "not read").unwrap();
    let text = base.replace("<box size=\"1 0.1 0.1\"/>", "<mesh filename=\"arm.ply\"/>");
    expect(
        &error_in(dir, "mesh_ply.urdf", &text, RapierOptions::default()),
        &["link `arm`", "`.ply`", "supported: .stl, .obj, .dae"],
    );
    // A Collada file that is not Collada: a read error naming the link and the file.
    std::fs::write(dir.join("arm.dae"), "not read").unwrap();
    let text = base.replace("<box size=\"1 0.1 0.1\"/>", "<mesh filename=\"arm.dae\"/>");
    expect(
        &error_in(dir, "mesh_dae.urdf", &text, RapierOptions::default()),
        &["link `arm`", "cannot read mesh", "arm.dae"],
    );
    let text = base.replace(
        "<box size=\"1 0.1 0.1\"/>",
        "<mesh filename=\"model://arm/meshes/arm.stl\"/>",
    );
    let msg = error_of("uri.urdf", &text, RapierOptions::default());
    expect(&msg, &["`model://`", "not supported"]);
    // Ball joints are passive; mimic chains must not loop.
    let opts = RapierOptions {
        actuators: Some(vec![ActuatorSpec::new("j", 1.0)]),
        ..RapierOptions::default()
    };
    let msg = error_of(
        "ball_actuator.urdf",
        &common::one_joint_urdf("spherical", "1 0 0"),
        opts,
    );
    expect(&msg, &["spherical", "passive"]);
    let looped = base.replace("</joint>", "<mimic joint=\"j\"/></joint>");
    let msg = error_of("mimic_loop.urdf", &looped, RapierOptions::default());
    expect(&msg, &["mimic", "loop"]);
    // Kinematic loops and forests.
    let looped = base.replace(
        "</robot>",
        "<joint name=\"k\" type=\"fixed\"><parent link=\"base\"/><child link=\"arm\"/></joint></robot>",
    );
    expect(
        &error_of("kinematic_loop.urdf", &looped, RapierOptions::default()),
        &["link `arm`", "kinematic loops are not supported"],
    );
    let forest = base.replace("</robot>", "<link name=\"loose\"/></robot>");
    expect(
        &error_of("forest.urdf", &forest, RapierOptions::default()),
        &["one root link", "loose"],
    );
    // Garbage numbers that no C parser would read either.
    let text = base.replace("<mass value=\"2\"/>", "<mass value=\"heavy\"/>");
    expect(
        &error_of("bad_number.urdf", &text, RapierOptions::default()),
        &["malformed URDF"],
    );
    let text = base.replace("<mass value=\"2\"/>", "<mass value=\"-2\"/>");
    expect(
        &error_of("negative_mass.urdf", &text, RapierOptions::default()),
        &["link `arm`", "negative or non-finite mass"],
    );
}

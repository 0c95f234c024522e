//! Missing, malformed and uncompilable MJCF, and bad perturbations, give typed errors naming the
//! file, never a panic.

use std::io::Write;

use mac_mujoco::{MujocoPhysics, robots};
use mac_rl::physics::{Perturbation, Physics, PhysicsError, TaskParams};

/// `text` written to a file called `name` in a fresh temporary folder, which is removed when
/// the returned guard drops.
fn temp_file(name: &str, text: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::Builder::new()
        .prefix("mac-mujoco-tests-")
        .tempdir()
        .expect("temp dir");
    let path = dir.path().join(name);
    let mut f = std::fs::File::create(&path).expect("temp file");
    f.write_all(text.as_bytes()).expect("write");
    (dir, path)
}

fn model_error_names(result: Result<MujocoPhysics, PhysicsError>, file: &str) -> String {
    match result {
        Err(PhysicsError::Model { path, message }) => {
            assert!(path.contains(file), "the error names {file}: {path}");
            message
        }
        Err(e) => panic!("expected a Model error for {file}, got {e}"),
        Ok(_) => panic!("{file} must not load"),
    }
}

#[test]
fn missing_file_is_a_model_error() {
    let msg = model_error_names(
        MujocoPhysics::from_file("/nonexistent/dir/no_such_robot.xml"),
        "no_such_robot.xml",
    );
    assert!(msg.contains("cannot be read"), "{msg}");
    model_error_names(
        robots::load("walker_that_is_not_there"),
        "walker_that_is_not_there.xml",
    );
}

#[test]
fn malformed_xml_is_a_model_error() {
    let (_dir, path) = temp_file("unclosed.xml", "<mujoco><worldbody><body name='a'>");
    let msg = model_error_names(MujocoPhysics::from_file(&path), "unclosed.xml");
    assert!(msg.contains("parsed"), "{msg}");
    let (_dir, path) = temp_file("not_mjcf.xml", "this is not XML at all");
    model_error_names(MujocoPhysics::from_file(&path), "not_mjcf.xml");
}

#[test]
fn uncompilable_model_is_a_model_error() {
    let xml = "<mujoco><worldbody><body><geom size='0.1'/><joint type='hinge'/></body>\
               </worldbody><actuator><motor joint='no_such_joint'/></actuator></mujoco>";
    let (_dir, path) = temp_file("bad_actuator.xml", xml);
    model_error_names(MujocoPhysics::from_file(&path), "bad_actuator.xml");
    model_error_names(
        MujocoPhysics::from_xml_string(xml, "inline model"),
        "inline model",
    );
}

#[test]
fn bad_perturbations_are_refused_and_leave_the_model_usable() {
    let mut p = robots::half_cheetah().expect("cheetah");
    let hash = p.model_hash();
    let cases = [
        Perturbation::JointDamping {
            joint: "no_joint".into(),
            damping: 1.0,
        },
        Perturbation::JointDamping {
            joint: "bthigh".into(),
            damping: -1.0,
        },
        Perturbation::JointDamping {
            joint: "bthigh".into(),
            damping: f64::NAN,
        },
        Perturbation::LimbScale {
            body: "no_body".into(),
            size: 0.5,
            length: 1.0,
        },
        Perturbation::LimbScale {
            body: "bthigh".into(),
            size: 0.0,
            length: 1.0,
        },
        Perturbation::ActuatorGain {
            index: 6,
            gain: 0.0,
        },
        Perturbation::Gravity {
            value: [0.0, 0.0, f64::INFINITY],
        },
    ];
    for c in cases {
        let err = p.apply(&TaskParams::nominal().with(c.clone()));
        assert!(
            matches!(
                err,
                Err(PhysicsError::UnknownName { .. }
                    | PhysicsError::Unsupported { .. }
                    | PhysicsError::NonFinite { .. })
            ),
            "{c:?} must be refused, got {err:?}"
        );
        assert_eq!(
            p.model_hash(),
            hash,
            "a refused task leaves the model as it was"
        );
    }
    p.step(5).expect("still steps");
}

//! A joint limit with lower > upper is read as no limit (as PyBullet reads it) and noted.

#![allow(clippy::unwrap_used)]

mod common;

use mac_rapier::{ActuatorSpec, RapierOptions};
use mac_rl::physics::Physics;

#[test]
fn an_inverted_prismatic_limit_is_no_limit() {
    let dir = common::temp_dir("inverted-limit");
    // A horizontal slider pushed with 10 N: 2 kg reach 2.5 m in 1 s, far past either bound.
    let text = common::one_joint_urdf("prismatic", "1 0 0")
        .replace("lower=\"-10\" upper=\"10\"", "lower=\"1\" upper=\"-1\"");
    let opts = RapierOptions {
        actuators: Some(vec![ActuatorSpec::new("j", 10.0)]),
        ..RapierOptions::default()
    };
    let mut p = common::load_written(dir.path(), "inverted.urdf", &text, opts).unwrap();
    assert!(
        p.loader_notes()
            .iter()
            .any(|n| n.contains("joint `j`") && n.contains("no limit")),
        "{:?}",
        p.loader_notes()
    );
    p.set_control(&[1.0]).unwrap();
    common::run_for(&mut p, 1.0);
    let x = p.qpos()[0];
    assert!(x > 2.0, "the slider moved freely: {x}");
}

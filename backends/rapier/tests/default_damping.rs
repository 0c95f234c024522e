//! `RapierOptions::default_damping` damps the joints whose URDF says nothing, and only those.

#![allow(clippy::unwrap_used)]

mod common;

use mac_rapier::{JointExtras, RapierOptions, RapierPhysics};

#[test]
fn default_damping_fills_in_only_where_the_urdf_and_the_overrides_are_silent() {
    let silent = common::one_joint_urdf("revolute", "0 0 1");
    let own = silent.replace("</joint>", "<dynamics damping=\"0.5\"/></joint>");
    let opts = RapierOptions {
        default_damping: 0.2,
        ..RapierOptions::default()
    };
    let p = RapierPhysics::from_urdf_str(&silent, opts.clone()).unwrap();
    assert!((p.joint_damping("j").unwrap() - 0.2).abs() < 1e-6);
    let p = RapierPhysics::from_urdf_str(&own, opts.clone()).unwrap();
    assert!((p.joint_damping("j").unwrap() - 0.5).abs() < 1e-6);
    let overridden = RapierOptions {
        joints: [(
            "j".to_string(),
            JointExtras {
                damping: Some(0.0),
                ..JointExtras::default()
            },
        )]
        .into(),
        ..opts
    };
    let p = RapierPhysics::from_urdf_str(&silent, overridden).unwrap();
    assert!(p.joint_damping("j").unwrap().abs() < 1e-9);
    let p = RapierPhysics::from_urdf_str(&silent, RapierOptions::default()).unwrap();
    assert!(p.joint_damping("j").unwrap().abs() < 1e-9, "off by default");
}

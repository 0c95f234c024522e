//! A `<mesh>` without a `filename` ("malformed URDF: missing field `filename`") is skipped with
//! a loader note instead of refusing the file.

#![allow(clippy::unwrap_used)]

mod common;

use mac_rapier::RapierOptions;

#[test]
fn a_mesh_without_filename_is_skipped_with_a_note() {
    let dir = common::temp_dir("mesh-no-filename");
    let text = common::one_joint_urdf("revolute", "0 0 1").replace(
        "</collision>",
        "</collision>\n    <visual><geometry><mesh scale=\"1 1 1\"/></geometry></visual>\n    \
         <collision><geometry><mesh/></geometry></collision>",
    );
    let p = common::load_written(
        dir.path(),
        "no_filename.urdf",
        &text,
        RapierOptions::default(),
    )
    .unwrap();
    let notes = p.loader_notes();
    assert_eq!(
        notes
            .iter()
            .filter(|n| n.contains("link `arm`") && n.contains("no filename"))
            .count(),
        2,
        "{notes:?}"
    );
    assert_eq!(p.joint_names(), vec!["j"]);
}

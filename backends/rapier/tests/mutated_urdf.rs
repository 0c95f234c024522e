//! Property: the test robots' URDF text, mutated (elements dropped, duplicated or cut short,
//! attributes dropped or set to extreme, non-finite or garbled values), either loads and runs
//! 100 steps or fails with an error; nothing panics.

#![allow(clippy::unwrap_used)]

mod common;

use mac_rapier::{Base, RapierOptions, RapierPhysics};
use mac_rl::physics::Physics;
use proptest::prelude::*;

/// Values an attribute may be set to.
const VALUES: &[&str] = &[
    "1e308",
    "-1e308",
    "NaN",
    "inf",
    "-inf",
    "0",
    "-0",
    "1e-320",
    "",
    "abc",
    "1 2",
    "1e30 1e30 1e30",
    "-1",
    "3.5e38",
    "1.5.",
    "0 0 0",
    "-1 -1 -1",
    "package://x/y.stl",
    "spherical",
    "fixed",
    "base",
];

/// The robots the other tests write, as text (the mesh robot's mesh lives in `dir`).
fn robots(dir: &std::path::Path) -> Vec<(String, RapierOptions)> {
    let mesh = common::mesh_arm(dir, "link.stl").replace(".stl\"/>", ".stl\" scale=\"2 1 1\"/>");
    let gripper = common::one_joint_urdf("prismatic", "1 0 0").replace(
        "</robot>",
        r#"<link name="finger"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
  <collision><geometry><box size="0.02 0.02 0.1"/></geometry></collision></link>
  <joint name="f" type="prismatic"><parent link="base"/><child link="finger"/><origin xyz="0 0 0.5"/>
  <axis xyz="1 0 0"/><limit lower="-0.1" upper="0.1" effort="1" velocity="1"/><mimic joint="j" multiplier="-1" offset="0"/></joint>
</robot>"#,
    );
    let with_mesh_dir = RapierOptions {
        mesh_dir: Some(dir.to_path_buf()),
        ..RapierOptions::default()
    };
    let floating = RapierOptions {
        base: Base::Floating,
        ..RapierOptions::default()
    };
    vec![
        (common::quadruped_urdf(), floating.clone()),
        (
            common::one_joint_urdf("spherical", "1 0 0"),
            RapierOptions::default(),
        ),
        (common::one_joint_urdf("continuous", "0 1 0"), floating),
        (gripper, RapierOptions::default()),
        (mesh, with_mesh_dir),
    ]
}

#[derive(Debug, Clone)]
enum Mutation {
    DropElement(usize),
    DuplicateElement(usize),
    CutElement(usize, usize),
    DropAttribute(usize),
    SetAttribute(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let i = 0usize..10_000;
    prop_oneof![
        i.clone().prop_map(Mutation::DropElement),
        i.clone().prop_map(Mutation::DuplicateElement),
        (i.clone(), 1usize..40).prop_map(|(a, b)| Mutation::CutElement(a, b)),
        i.clone().prop_map(Mutation::DropAttribute),
        (i, 0..VALUES.len()).prop_map(|(a, v)| Mutation::SetAttribute(a, v)),
    ]
}

/// Byte spans of the elements (start tag to end tag, or a self-closing tag).
fn elements(text: &str) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for (start, _) in text.match_indices('<') {
        let rest = &text[start + 1..];
        if rest.starts_with(['/', '?', '!']) {
            continue;
        }
        let Some(close) = rest.find('>') else {
            continue;
        };
        let name: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
            .collect();
        let tag_end = start + 1 + close + 1;
        if rest[..close].ends_with('/') {
            out.push((start, tag_end));
        } else if let Some(end) = text[tag_end..].find(&format!("</{name}>")) {
            out.push((start, tag_end + end + name.len() + 3));
        }
    }
    out
}

/// Byte spans of attributes (`name="value"`) and of their values.
fn attributes(text: &str) -> Vec<((usize, usize), (usize, usize))> {
    let mut out = Vec::new();
    for (eq, _) in text.match_indices("=\"") {
        let name_start = text[..eq]
            .rfind(|c: char| c.is_whitespace())
            .map_or(0, |i| i + 1);
        let value_start = eq + 2;
        if let Some(len) = text[value_start..].find('"') {
            out.push((
                (name_start, value_start + len + 1),
                (value_start, value_start + len),
            ));
        }
    }
    out
}

fn apply(text: &str, m: &Mutation) -> String {
    let els = elements(text);
    let attrs = attributes(text);
    let mut t = text.to_string();
    match *m {
        Mutation::DropElement(i) if !els.is_empty() => {
            let (a, b) = els[i % els.len()];
            t.replace_range(a..b, "");
        }
        Mutation::DuplicateElement(i) if !els.is_empty() => {
            let (a, b) = els[i % els.len()];
            let copy = text[a..b].to_string();
            t.insert_str(b, &copy);
        }
        Mutation::CutElement(i, n) if !els.is_empty() => {
            let (a, b) = els[i % els.len()];
            let cut = (a + n).min(b);
            let cut = (cut..=b).find(|c| t.is_char_boundary(*c)).unwrap_or(b);
            t.replace_range(cut..b, "");
        }
        Mutation::DropAttribute(i) if !attrs.is_empty() => {
            let ((a, b), _) = attrs[i % attrs.len()];
            t.replace_range(a..b, "");
        }
        Mutation::SetAttribute(i, v) if !attrs.is_empty() => {
            let (_, (a, b)) = attrs[i % attrs.len()];
            t.replace_range(a..b, VALUES[v]);
        }
        _ => {}
    }
    t
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn mutated_urdf_loads_and_runs_or_fails_cleanly(
        robot in 0usize..5,
        mutations in proptest::collection::vec(mutation(), 1..4),
    ) {
        let tmp = common::temp_dir(&format!("mutated-{robot}"));
        let dir = tmp.path();
        let (text, opts) = robots(dir).swap_remove(robot);
        let text = mutations.iter().fold(text, |t, m| apply(&t, m));
        if let Ok(mut p) = RapierPhysics::from_urdf_str(&text, opts) {
            let ctrl = vec![0.7; p.n_actuators()];
            p.set_control(&ctrl).unwrap();
            for _ in 0..100 {
                if p.step(1).is_err() {
                    break;
                }
            }
            let _ = (p.qpos(), p.qvel(), p.lowest_point());
        }
    }
}

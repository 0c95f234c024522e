//! What robots from the wild need and the loader now gives them (issue: real robots, round two):
//! actuators capped at their rated speed, an armature that scales with the effort limit, a
//! start inside the joint limits, usable inertias, mimic tags with a prefix left off, and
//! joints that move nothing. Each test writes its own URDF.

#![allow(clippy::unwrap_used)]

use mac_rapier::{Drive, RapierOptions, RapierPhysics};
use mac_rl::physics::{Physics, PhysicsError};

/// A base and one light link (10 g, 1e-6 kg·m²) on a revolute joint about z, so gravity
/// exerts no torque on it; `limit` is the joint's `<limit>` attributes.
fn light_link(limit: &str, inertia: &str) -> String {
    format!(
        r#"<robot name="light">
  <link name="base"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="finger"><inertial><origin xyz="0.01 0 0"/><mass value="0.01"/>{inertia}</inertial></link>
  <joint name="knuckle" type="revolute"><parent link="base"/><child link="finger"/>
    <axis xyz="0 0 1"/><limit {limit}/></joint>
</robot>"#
    )
}

const SMALL_INERTIA: &str =
    r#"<inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>"#;

fn no_floor(drive: Drive, rated_acceleration: Option<f64>) -> RapierOptions {
    RapierOptions {
        floor: None,
        drive,
        rated_acceleration,
        ..RapierOptions::default()
    }
}

/// Asserts that one loader note contains every part.
fn assert_note(p: &RapierPhysics, parts: &[&str]) {
    assert!(
        p.loader_notes()
            .iter()
            .any(|n| parts.iter().all(|part| n.contains(part))),
        "no note with {parts:?}: {:?}",
        p.loader_notes()
    );
}

/// Full control for `steps` physics steps; the joint's velocity, or the watchdog's error.
fn spin(p: &mut RapierPhysics, steps: usize) -> Result<f64, PhysicsError> {
    p.set_control(&[1.0])?;
    p.step(steps)?;
    Ok(p.qvel()[0])
}

#[test]
fn a_light_link_under_a_large_effort_stops_at_its_rated_speed() {
    let urdf = light_link(
        r#"lower="-100" upper="100" effort="100" velocity="5""#,
        SMALL_INERTIA,
    );
    let mut rated = RapierPhysics::from_urdf_str(&urdf, no_floor(Drive::RatedSpeed, None)).unwrap();
    let v = spin(&mut rated, 20).unwrap();
    assert!((4.9..=5.05).contains(&v), "held at its rated 5 rad/s: {v}");
    // An explicit torque is not capped: 0.01 N·m on ~2e-6 kg·m² passes 5 rad/s in one step
    // and is near 250 rad/s after five.
    let small = light_link(
        r#"lower="-100" upper="100" effort="0.01" velocity="5""#,
        SMALL_INERTIA,
    );
    let mut torque = RapierPhysics::from_urdf_str(&small, no_floor(Drive::Torque, None)).unwrap();
    let v = spin(&mut torque, 5).unwrap();
    assert!(v > 100.0, "an explicit torque is not capped: {v}");
    let mut rated =
        RapierPhysics::from_urdf_str(&small, no_floor(Drive::RatedSpeed, None)).unwrap();
    let v = spin(&mut rated, 5).unwrap();
    assert!((4.9..=5.05).contains(&v), "held at its rated 5 rad/s: {v}");
}

#[test]
fn below_its_rated_speed_the_drive_is_the_torque() {
    // 0.001 N·m on the light link: it accelerates the same under both drives until far from
    // its rated speed (100 rad/s).
    let urdf = light_link(
        r#"lower="-100" upper="100" effort="0.001" velocity="100""#,
        SMALL_INERTIA,
    );
    let mut rated = RapierPhysics::from_urdf_str(&urdf, no_floor(Drive::RatedSpeed, None)).unwrap();
    let mut torque = RapierPhysics::from_urdf_str(&urdf, no_floor(Drive::Torque, None)).unwrap();
    let (a, b) = (spin(&mut rated, 5).unwrap(), spin(&mut torque, 5).unwrap());
    assert!(b > 1.0, "it accelerates: {b}");
    assert!((a - b).abs() < 0.02 * b, "rated speed {a} vs torque {b}");
}

#[test]
fn the_armature_scales_with_the_effort_limit() {
    // effort 0.01 at 1000 rad/s² gives armature 1e-5 on top of the link's ~2e-6 kg·m²: one
    // 0.01 s step at full effort reaches about 8.3 rad/s, against 50 without it.
    let urdf = light_link(
        r#"lower="-100" upper="100" effort="0.01" velocity="0""#,
        SMALL_INERTIA,
    );
    let mut p = RapierPhysics::from_urdf_str(&urdf, no_floor(Drive::Torque, Some(1000.0))).unwrap();
    let v = spin(&mut p, 1).unwrap();
    assert!((7.5..=9.0).contains(&v), "armature 1e-5: {v}");
    let mut bare = RapierPhysics::from_urdf_str(&urdf, no_floor(Drive::Torque, None)).unwrap();
    let v = spin(&mut bare, 1).unwrap();
    assert!((45.0..=55.0).contains(&v), "no armature: {v}");
}

#[test]
fn a_joint_whose_limits_exclude_zero_starts_at_its_nearest_limit() {
    let urdf = light_link(
        r#"lower="0.5" upper="1.5" effort="1" velocity="1""#,
        SMALL_INERTIA,
    );
    let p = RapierPhysics::from_urdf_str(&urdf, no_floor(Drive::RatedSpeed, Some(1000.0))).unwrap();
    assert!((p.qpos0()[0] - 0.5).abs() < 1e-6, "{:?}", p.qpos0());
    assert_note(&p, &["`knuckle` starts at 0.5"]);
    // An explicit start wins.
    let opts = RapierOptions {
        initial_joints: [("knuckle".to_string(), 1.0)].into_iter().collect(),
        ..no_floor(Drive::RatedSpeed, Some(1000.0))
    };
    let p = RapierPhysics::from_urdf_str(&urdf, opts).unwrap();
    assert!((p.qpos0()[0] - 1.0).abs() < 1e-6, "{:?}", p.qpos0());
}

#[test]
fn rounding_residues_and_point_masses_get_usable_inertias() {
    let limit = r#"lower="-3" upper="3" effort="1" velocity="10""#;
    let residue = light_link(
        limit,
        r#"<inertia ixx="-5.4e-20" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>"#,
    );
    let p = RapierPhysics::from_urdf_str(&residue, no_floor(Drive::RatedSpeed, None)).unwrap();
    assert_note(&p, &["`finger`", "rounding residue"]);
    // A point mass: every moment 1e-20. Raised, it turns without leaving the watchdog's bounds.
    let point = light_link(
        limit,
        r#"<inertia ixx="1e-20" ixy="0" ixz="0" iyy="1e-20" iyz="0" izz="1e-20"/>"#,
    );
    let mut p = RapierPhysics::from_urdf_str(&point, no_floor(Drive::RatedSpeed, None)).unwrap();
    assert_note(&p, &["raised to"]);
    let v = spin(&mut p, 50).unwrap();
    assert!(v.is_finite() && v.abs() <= 10.1, "{v}");
    // A real negative moment is still refused.
    let negative = light_link(
        limit,
        r#"<inertia ixx="-0.1" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>"#,
    );
    let e = RapierPhysics::from_urdf_str(&negative, no_floor(Drive::RatedSpeed, None))
        .err()
        .unwrap();
    assert!(e.to_string().contains("negative"), "{e}");
}

/// Two fingers with a `L_` prefix; the second mimics `mimicked`.
fn prefixed_mimic(mimicked: &str) -> String {
    let link = |name: &str| {
        format!(
            r#"<link name="{name}"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>"#
        )
    };
    format!(
        r#"<robot name="hand">
  {}{}{}
  <joint name="L_q1" type="revolute"><parent link="palm"/><child link="p1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="5"/></joint>
  <joint name="L_q2" type="revolute"><parent link="p1"/><child link="p2"/><origin xyz="0.05 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="5"/>
    <mimic joint="{mimicked}" multiplier="1"/></joint>
</robot>"#,
        link("palm"),
        link("p1"),
        link("p2")
    )
}

#[test]
fn a_mimic_leader_without_its_prefix_is_found_with_the_followers_prefix() {
    let p = RapierPhysics::from_urdf_str(
        &prefixed_mimic("q1"),
        no_floor(Drive::RatedSpeed, Some(1000.0)),
    )
    .unwrap();
    assert_eq!(p.mimic_joints(), vec!["L_q2"]);
    assert_eq!(p.n_actuators(), 1, "the follower is not actuated");
    assert_note(&p, &["read as `L_q1`"]);
}

#[test]
fn a_mimic_of_an_unknown_joint_is_dropped_with_a_note() {
    let p = RapierPhysics::from_urdf_str(
        &prefixed_mimic("nowhere"),
        no_floor(Drive::RatedSpeed, Some(1000.0)),
    )
    .unwrap();
    assert!(p.mimic_joints().is_empty());
    assert_eq!(p.n_actuators(), 2, "the former follower moves on its own");
    assert_note(&p, &["`nowhere`", "dropped"]);
}

#[test]
fn a_joint_that_moves_an_empty_link_becomes_fixed() {
    let urdf = light_link(
        r#"lower="-1" upper="1" effort="1" velocity="5""#,
        SMALL_INERTIA,
    )
    .replace(
        "</robot>",
        r#"<link name="gripper_frame"/>
  <joint name="gripper" type="revolute"><parent link="finger"/><child link="gripper_frame"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="1" effort="1" velocity="5"/></joint>
</robot>"#,
    );
    let p = RapierPhysics::from_urdf_str(&urdf, no_floor(Drive::RatedSpeed, Some(1000.0))).unwrap();
    assert_eq!(p.joint_names(), vec!["knuckle"]);
    assert_note(&p, &["`gripper`", "fixed joint"]);
}

#[test]
fn an_inertia_no_solid_body_has_is_made_physical() {
    // ixy = 0.02 against 0.01 on the diagonal: principal moments -0.01, 0.01 and 0.03 (a
    // negative moment about (1, -1, 0) / √2), as CAD exports of Romeo's hips have. The joint
    // turns about that axis, so the loader's reading decides which way the link turns.
    let urdf = light_link(
        r#"lower="-100" upper="100" effort="1" velocity="0""#,
        r#"<inertia ixx="0.01" ixy="0.02" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>"#,
    )
    .replace(
        r#"<axis xyz="0 0 1"/>"#,
        r#"<axis xyz="0.70710678 -0.70710678 0"/>"#,
    );
    let mut p = RapierPhysics::from_urdf_str(&urdf, no_floor(Drive::Torque, None)).unwrap();
    assert_note(&p, &["`finger`", "not the inertia of a solid body"]);
    // Read as 0.02 (the largest minus the middle one) about the joint: 1 N·m for 0.2 s turns it
    // at about 10 rad/s, along the torque.
    let v = spin(&mut p, 20).unwrap();
    assert!((7.0..=11.0).contains(&v), "{v}");
}

#[test]
fn a_massless_link_with_a_collision_shape_gets_the_shapes_mass() {
    // A 10 × 2 × 2 cm box without `<inertial>`: 40 g of water.
    let urdf = light_link(r#"lower="-1" upper="1" effort="1" velocity="5""#, SMALL_INERTIA)
        .replace(
            "</robot>",
            r#"<link name="tip"><collision><geometry><box size="0.1 0.02 0.02"/></geometry></collision></link>
  <joint name="tip_joint" type="revolute"><parent link="finger"/><child link="tip"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="5"/></joint>
</robot>"#,
        );
    let p = RapierPhysics::from_urdf_str(&urdf, no_floor(Drive::RatedSpeed, Some(1000.0))).unwrap();
    assert_eq!(p.joint_names(), vec!["knuckle", "tip_joint"]);
    let mass = p.total_mass();
    assert!((1.049..=1.051).contains(&mass), "{mass}");
    assert_note(&p, &["`tip`", "no mass"]);
}

#[test]
fn a_hand_of_light_mimic_phalanges_stays_within_bounds_under_full_effort() {
    // Romeo's hand: one actuated joint (effort and velocity 0, so gear 1 and no rated speed)
    // and two phalanges of 4 g mimicking it, driven at full effort one way and the other every
    // 0.05 s. Each follower is geared to the leader's actuator and carries its reflected
    // inertia (1/1000 kg·m² each), so the hand moves as three geared joints: about 6 rad/s at
    // most, against 32 rad/s when only the leader carries it (measured). In the whole robot the
    // lighter reading was thrown past the watchdog's bound within seconds.
    let link = |name: &str, mass: &str| {
        format!(
            r#"<link name="{name}"><inertial><mass value="{mass}"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial></link>"#
        )
    };
    let joint = |name: &str, parent: &str, child: &str, mimic: &str| {
        format!(
            r#"<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>
    <origin xyz="0.02 0 0"/><axis xyz="0 1 0"/><limit lower="0" upper="1" effort="0" velocity="0"/>{mimic}</joint>"#
        )
    };
    let follow = r#"<mimic joint="hand" multiplier="1"/>"#;
    let urdf = format!(
        r#"<robot name="hand">{}{}{}{}{}{}{}</robot>"#,
        link("wrist", "1"),
        link("p1", "0.004"),
        link("p2", "0.004"),
        link("p3", "0.004"),
        joint("hand", "wrist", "p1", ""),
        joint("f2", "p1", "p2", follow),
        joint("f3", "p2", "p3", follow),
    );
    let mut p = RapierPhysics::from_urdf_str(&urdf, RapierOptions::default()).unwrap();
    assert_eq!(p.mimic_joints(), vec!["f2", "f3"]);
    let mut fastest: f64 = 0.0;
    for k in 0..200 {
        let u = if k % 2 == 0 { 1.0 } else { -1.0 };
        p.set_control(&[u]).unwrap();
        p.step(5).unwrap();
        fastest = p.qvel().iter().fold(fastest, |m, v| m.max(v.abs()));
    }
    assert!(fastest < 15.0, "{fastest}");
}

#[test]
fn a_rotor_may_pass_the_velocity_bound_of_other_joints() {
    // Full effort (1 N·m) on the default armature of 1/1000 kg·m²: about 1000 rad/s² with no
    // rated speed to stop it, so 1.5 s ends near 1500 rad/s.
    let run = |limit: &str, kind: &str, watchdog: mac_rapier::Watchdog| {
        let urdf = light_link(limit, SMALL_INERTIA).replace("revolute", kind);
        let opts = RapierOptions {
            watchdog,
            ..no_floor(Drive::RatedSpeed, Some(1000.0))
        };
        let mut p = RapierPhysics::from_urdf_str(&urdf, opts).unwrap();
        spin(&mut p, 150)
    };
    let default = mac_rapier::Watchdog::default();
    // A rotor: `continuous`, or a Gazebo export's ±1e16 range.
    let v = run(r#"effort="1" velocity="0""#, "continuous", default).unwrap();
    assert!((1300.0..=1600.0).contains(&v), "{v}");
    let wide = r#"lower="-1e16" upper="1e16" effort="1" velocity="0""#;
    let v = run(wide, "revolute", default).unwrap();
    assert!((1300.0..=1600.0).contains(&v), "{v}");
    // A joint with a reachable range is held to `max_velocity`.
    let limited = r#"lower="-3000" upper="3000" effort="1" velocity="0""#;
    let e = run(limited, "revolute", default).unwrap_err();
    assert!(e.to_string().contains("bound 1000"), "{e}");
    // And a rotor to `max_spin_velocity`.
    let tight = mac_rapier::Watchdog {
        max_spin_velocity: 500.0,
        ..default
    };
    let e = run(wide, "revolute", tight).unwrap_err();
    assert!(e.to_string().contains("bound 500"), "{e}");
}

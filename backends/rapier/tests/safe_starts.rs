//! Safe starts: a floating robot starts just above the floor, a dropped quadruped stays finite
//! and comes to rest, parent-child contacts are filtered by default, a body started deep inside
//! the floor is pushed back up, and a robot that diverges at once gets an error saying what to
//! try.

#![allow(clippy::unwrap_used)]

mod common;

use mac_rapier::{Base, JointExtras, RapierOptions, RapierPhysics, robots};
use mac_rl::physics::{Physics, PhysicsError};

fn sprung_joints(p: &str) -> std::collections::BTreeMap<String, JointExtras> {
    let probe = RapierPhysics::from_urdf_str(p, RapierOptions::default()).unwrap();
    probe
        .joint_names()
        .iter()
        .map(|j| {
            (
                j.to_string(),
                JointExtras {
                    stiffness: Some(20.0),
                    ..JointExtras::default()
                },
            )
        })
        .collect()
}

#[test]
fn a_dropped_quadruped_starts_just_above_the_floor_and_comes_to_rest() {
    let urdf = common::quadruped_urdf();
    let opts = RapierOptions {
        base: Base::Floating,
        joints: sprung_joints(&urdf),
        ..RapierOptions::default()
    };
    let mut p = RapierPhysics::from_urdf_str(&urdf, opts).unwrap();
    assert!(p.looks_legged());
    let low = p.lowest_point().unwrap();
    assert!((low - 0.01).abs() < 1e-3, "lowest point starts at {low}");
    assert!((p.qpos0()[2] - 0.34).abs() < 1e-3, "{:?}", p.qpos0());
    p.step(300).unwrap();
    let (q, v) = (p.qpos(), p.qvel());
    assert!(q.iter().chain(&v).all(|x| x.is_finite()));
    let speed = v.iter().map(|x| x.abs()).fold(0.0, f64::max);
    eprintln!("after 3 s: torso z {:.3}, largest speed {speed:.2e}", q[2]);
    assert!(speed < 0.05, "still moving: {v:?}");
    assert!(q[2] > 0.2, "it stands: {q:?}");
    assert!(p.lowest_point().unwrap() > -0.01);
}

#[test]
fn a_given_height_is_kept_and_arms_do_not_look_legged() {
    let opts = RapierOptions {
        base: Base::Floating,
        auto_height: None,
        base_pose: mac_rapier::BasePose {
            position: [0.0, 0.0, 1.0],
            ..Default::default()
        },
        ..RapierOptions::default()
    };
    let p = RapierPhysics::from_urdf_str(&common::quadruped_urdf(), opts).unwrap();
    assert_eq!(p.qpos0()[2], 1.0);
    assert!(!robots::two_link_arm().unwrap().looks_legged());
}

/// Two boxes that overlap at their hinge.
const OVERLAPPING: &str = r#"<robot name="overlap">
  <link name="base"><collision><geometry><box size="0.4 0.4 0.4"/></geometry></collision></link>
  <link name="lid">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0.2 0.1 0"/><geometry><box size="0.4 0.4 0.4"/></geometry></collision>
  </link>
  <joint name="hinge" type="revolute">
    <parent link="base"/><child link="lid"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="10"/>
  </joint>
</robot>"#;

#[test]
fn parent_child_contacts_are_filtered_unless_asked_for() {
    let run = |pc: bool| {
        let opts = RapierOptions {
            self_collisions: true,
            parent_child_collisions: pc,
            floor: None,
            ..RapierOptions::default()
        };
        let mut p = RapierPhysics::from_urdf_str(OVERLAPPING, opts).unwrap();
        let r = p.step(50);
        (r, p.qpos()[0], p.qvel()[0])
    };
    let (r, q, v) = run(false);
    r.unwrap();
    assert!(
        q.abs() < 1e-6 && v.abs() < 1e-6,
        "filtered: the lid stays put ({q}, {v})"
    );
    let (r, q, v) = run(true);
    eprintln!("with parent-child contacts: {r:?}, q {q}, v {v}");
    assert!(
        r.is_err() || q.abs() > 1e-3 || v.abs() > 1e-3,
        "the overlap pushes"
    );
}

#[test]
fn early_divergence_says_what_to_try() {
    // A quadruped whose base is fixed with its legs deep in the floor, and a tiny watchdog
    // so the violent start counts as divergence.
    let opts = RapierOptions {
        base_pose: mac_rapier::BasePose {
            position: [0.0, 0.0, 0.2],
            ..Default::default()
        },
        watchdog: mac_rapier::Watchdog {
            max_velocity: 1.0,
            ..Default::default()
        },
        ..RapierOptions::default()
    };
    let mut p = RapierPhysics::from_urdf_str(&common::quadruped_urdf(), opts).unwrap();
    match p.step(20) {
        Err(PhysicsError::Diverged { reason, .. }) => {
            for part in [
                "Base::Floating",
                "--floating",
                "inside the floor",
                "--height",
            ] {
                assert!(reason.contains(part), "`{reason}` should mention `{part}`");
            }
        }
        other => panic!("expected a divergence, got {other:?}"),
    }
}

#[test]
fn a_fixed_base_on_the_floor_is_told_to_lift_it() {
    // The quadruped's feet exactly on the floor with its base welded to the world (a mobile
    // base's wheels pressed on the floor look the same), and a tiny watchdog.
    let urdf = common::quadruped_urdf();
    let probe = RapierPhysics::from_urdf_str(&urdf, RapierOptions::default()).unwrap();
    let low = probe.lowest_point().unwrap();
    let at = |z: f64| RapierOptions {
        base_pose: mac_rapier::BasePose {
            position: [0.0, 0.0, z],
            ..Default::default()
        },
        watchdog: mac_rapier::Watchdog {
            max_velocity: 1e-6,
            ..Default::default()
        },
        ..RapierOptions::default()
    };
    let reason = |z: f64| {
        let mut p = RapierPhysics::from_urdf_str(&urdf, at(z)).unwrap();
        let full = vec![1.0; p.n_actuators()];
        p.set_control(&full).unwrap();
        match p.step(20) {
            Err(PhysicsError::Diverged { reason, .. }) => reason,
            other => panic!("expected a divergence, got {other:?}"),
        }
    };
    assert!(
        reason(-low).contains("start on the floor"),
        "{}",
        reason(-low)
    );
    // Mounted 5 cm above it, the hint is not given.
    assert!(!reason(0.05 - low).contains("start on the floor"));
}

/// One free body of mass 1 and moment `moment` with the collision `geometry`, and a light tag
/// on a fixed joint (the backend loads articulated robots, not single bodies), floating with
/// its root at height `z` (no automatic height) and the soft-CCD distance `soft_ccd`.
fn floating_body(geometry: &str, moment: f64, z: f64, soft_ccd: f64) -> RapierPhysics {
    let urdf = format!(
        r#"<robot name="body"><link name="body">
        <inertial><mass value="1"/><inertia ixx="{moment}" iyy="{moment}" izz="{moment}" ixy="0" ixz="0" iyz="0"/></inertial>
        <collision><geometry>{geometry}</geometry></collision>
      </link><link name="tag">
        <inertial><mass value="0.01"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial>
      </link><joint name="tag" type="fixed"><parent link="body"/><child link="tag"/></joint></robot>"#
    );
    let opts = RapierOptions {
        base: Base::Floating,
        auto_height: None,
        base_pose: mac_rapier::BasePose {
            position: [0.0, 0.0, z],
            ..Default::default()
        },
        soft_ccd,
        ..RapierOptions::default()
    };
    RapierPhysics::from_urdf_str(&urdf, opts).unwrap()
}

#[test]
fn a_body_deep_inside_the_floor_is_pushed_up_not_through_it() {
    // A 20 cm cube (with a massless tag on a fixed joint: the backend loads articulated robots)
    // whose centre starts 0.6 m below the floor: below the middle of the 1 m deep
    // box the floor once was, whose contacts pushed it out through the bottom. The half-space
    // floor pushes it up from any depth.
    let mut p = floating_body(
        r#"<box size="0.2 0.2 0.2"/>"#,
        0.007,
        -0.6,
        RapierOptions::default().soft_ccd,
    );
    assert!(p.lowest_point().unwrap() < -0.69);
    p.step(200).unwrap();
    let low = p.lowest_point().unwrap();
    eprintln!(
        "after 2 s: centre z {:.3}, lowest point {low:.4}",
        p.qpos()[2]
    );
    assert!(
        low > -0.01 && low < 0.01,
        "the cube rests on the floor: lowest point {low}"
    );
}

#[test]
fn a_fast_foot_meets_the_floor_instead_of_sinking_into_it() {
    // A 2 cm ball (a foot; the tag makes it an articulated robot) 15 cm above the floor, falling
    // at 10 m/s: 10 cm per 0.01 s step. Without soft-CCD no contact is foreseen in the second
    // step, which ends 5 cm deep, and the floor pushes it out over the next steps; with the
    // default prediction the contact is in the solve of the step that reaches it. (The first
    // step only moves it: Rapier predicts from the link velocities of the last step.)
    let deepest = |soft_ccd: f64| {
        let mut p = floating_body(r#"<sphere radius="0.02"/>"#, 2e-4, 0.17, soft_ccd);
        let mut qvel = vec![0.0; p.qvel().len()];
        qvel[2] = -10.0;
        let qpos = p.qpos();
        p.set_state(&qpos, &qvel).unwrap();
        let mut low = f64::INFINITY;
        for _ in 0..20 {
            p.step(1).unwrap();
            low = low.min(p.lowest_point().unwrap());
        }
        low
    };
    let (without, with) = (deepest(0.0), deepest(RapierOptions::default().soft_ccd));
    eprintln!("deepest: {without:.4} m without soft-CCD, {with:.4} m with the default");
    assert!(without < -0.03, "without soft-CCD it sinks: {without}");
    assert!(
        with > -0.01,
        "with the default it stays on the floor: {with}"
    );
}

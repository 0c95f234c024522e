//! The shipped robots carry the same model on both engines: every body's mass and inertia,
//! every joint's damping, armature and spring, every actuator's gear and range agree between
//! MuJoCo's MJCF and Rapier's URDF (the engines' contact and solver models are what differ).

use mac_bench::parity::{differ, parity};
use mac_rl::physics::TaskParams;

fn assert_same(robot: &str, task: &str, params: &TaskParams) {
    let p = parity(robot, task, params, None, None).expect("both engines load the robot");
    let (m, r) = (&p.mujoco, &p.rapier);
    assert!(!differ(m.timestep, r.timestep), "{robot}: time step");
    assert_eq!(m.gravity, r.gravity, "{robot}: gravity");
    assert_eq!(m.bodies.len(), r.bodies.len(), "{robot}: bodies");
    for (a, b) in m.bodies.iter().zip(&r.bodies) {
        assert_eq!(a.name, b.name, "{robot}: body order");
        assert!(
            !differ(a.mass, b.mass),
            "{robot} {}: mass {} vs {}",
            a.name,
            a.mass,
            b.mass
        );
        for k in 0..3 {
            assert!(
                !differ(a.inertia[k], b.inertia[k]),
                "{robot} {}: inertia {:?} vs {:?}",
                a.name,
                a.inertia,
                b.inertia
            );
        }
    }
    for a in &m.joints {
        let b = r.joints.iter().find(|b| b.name == a.name).expect(&a.name);
        for (what, x, y) in [
            ("damping", a.damping, b.damping),
            ("armature", a.armature, b.armature),
            ("stiffness", a.stiffness, b.stiffness),
        ] {
            assert!(
                !differ(x, y),
                "{robot} {task} {}: {what} {x} vs {y}",
                a.name
            );
        }
        // MuJoCo's unlimited planar root slides are Rapier's ±1000 m guards.
        if let (Some(x), Some(y)) = (a.range, b.range) {
            assert!(
                !differ(x[0], y[0]) && !differ(x[1], y[1]),
                "{robot} {}",
                a.name
            );
        }
    }
    assert_eq!(m.actuators.len(), r.actuators.len());
    for (a, b) in m.actuators.iter().zip(&r.actuators) {
        assert_eq!(a.joint, b.joint, "{robot}: actuator order");
        assert!(
            !differ(a.gear, b.gear),
            "{robot} {task} {}: gear {} vs {}",
            a.joint,
            a.gear,
            b.gear
        );
        assert_eq!(a.ctrl_range, b.ctrl_range, "{robot} {}", a.joint);
    }
}

#[test]
fn the_paper_robots_have_one_model_on_both_engines() {
    assert_same("half_cheetah", "nominal", &TaskParams::nominal());
    assert_same("ant", "nominal", &TaskParams::nominal());
    // A perturbed task too: the disabled joint's gain reaches both gears.
    let b = mac_rl::task::paper::benchmark("half_cheetah_disabled").expect("family");
    let t = &b.family.test[0];
    assert_same("half_cheetah", &t.name, &t.params);
    let ant = mac_rl::task::paper::benchmark("ant_disabled").expect("family");
    let halved = &ant.family.test[0];
    assert_same("ant", &halved.name, &halved.params);
    let p = parity("half_cheetah", &t.name, &t.params, None, None).unwrap();
    assert!(
        p.mujoco.actuators.iter().any(|a| a.gear == 0.0),
        "{}: a blocked actuator has gear 0",
        t.name
    );
}

#[test]
fn both_engines_answer_the_same_actions_on_the_same_clock() {
    let b = mac_rl::task::paper::benchmark("half_cheetah_disabled").expect("family");
    let p = parity(
        "half_cheetah",
        "nominal",
        &TaskParams::nominal(),
        Some(b.task.control_dt()),
        None,
    )
    .expect("both engines run");
    let (m, r) = (p.mujoco_open_loop.unwrap(), p.rapier_open_loop.unwrap());
    assert_eq!(m.time.len(), mac_bench::parity::OPEN_LOOP_STEPS);
    assert_eq!(m.time, r.time, "one control period on both engines");
    for t in [&m, &r] {
        assert!(
            t.height
                .iter()
                .chain(&t.pitch)
                .chain(&t.forward_speed)
                .all(|v| v.is_finite())
        );
    }
    // Equal models from an equal start: after the first control step the torsos are within a
    // centimetre (the engines part later, as chaotic contact dynamics do).
    assert!(
        (m.height[0] - r.height[0]).abs() < 0.01,
        "{} vs {}",
        m.height[0],
        r.height[0]
    );
    // The random-rollout statistics: the same count of steps on both, every actuated joint's
    // share of its range in (0, 1.2] (MuJoCo's soft limits let a joint pass its range a little),
    // and on the flat ground the cheetah stays within a metre of its standing height.
    let (m, r) = (p.mujoco_rollouts.unwrap(), p.rapier_rollouts.unwrap());
    let n =
        mac_bench::parity::rollouts::ROLLOUT_EPISODES * mac_bench::parity::rollouts::ROLLOUT_STEPS;
    assert_eq!((m.steps, r.steps), (n, n));
    for s in [&m, &r] {
        assert_eq!(s.joints.len(), 6);
        assert!(
            s.joints.iter().all(|j| j.span > 0.0 && j.span <= 1.2),
            "{s:?}"
        );
        assert!(s.height_mean > 0.2 && s.height_mean < 1.5, "{s:?}");
        assert!(
            s.speed_quantiles[0] <= s.speed_quantiles[1]
                && s.speed_quantiles[1] <= s.speed_quantiles[2]
        );
    }
}

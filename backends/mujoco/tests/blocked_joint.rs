//! HalfCheetah-disabled: the blocked joint's actuator has no effect on the motion.

mod common;

use mac_mujoco::robots;
use mac_rl::physics::Physics;
use mac_rl::task::cheetah::{JOINTS, disabled_family};

/// Runs 40 substeps from a fixed state with `action`, returning qpos, qvel and the actuator forces.
fn run(p: &mut mac_mujoco::MujocoPhysics, action: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    p.reset().expect("reset");
    let mut q = p.qpos0();
    q[1] = 0.1;
    p.set_state(&q, &[0.0; 9]).expect("state");
    p.set_control(action).expect("control");
    p.step(40).expect("step");
    (p.qpos(), p.qvel(), p.actuator_force())
}

#[test]
fn blocked_actuator_does_not_move_its_joint() {
    let fam = disabled_family();
    for mt in fam.train.iter().chain(&fam.test).skip(1) {
        let mut p = robots::half_cheetah().expect("cheetah");
        p.apply(&mt.params).expect("task applies");
        let j = p
            .actuator_gains()
            .iter()
            .position(|g| *g == 0.0)
            .expect("one blocked actuator");
        let mut plus = [0.3; 6];
        let mut minus = [0.3; 6];
        plus[j] = 1.0;
        minus[j] = -1.0;
        let (q1, v1, f1) = run(&mut p, &plus);
        let (q2, v2, _) = run(&mut p, &minus);
        assert_eq!(f1[j], 0.0, "{}: blocked actuator exerts no force", mt.name);
        assert_eq!(
            q1, q2,
            "{}: joint {} blocked, qpos must not depend on it",
            mt.name, JOINTS[j]
        );
        assert_eq!(
            v1, v2,
            "{}: qvel must not depend on the blocked control",
            mt.name
        );

        // The same experiment on another joint shows the test can see an effect.
        let k = (j + 1) % 6;
        let mut other = plus;
        other[k] = -1.0;
        let (q3, _, _) = run(&mut p, &other);
        let joint_q = 3 + k;
        assert!(
            (q3[joint_q] - q1[joint_q]).abs() > 1e-3,
            "{}: an active actuator ({}) must move its joint",
            mt.name,
            JOINTS[k]
        );
    }
}

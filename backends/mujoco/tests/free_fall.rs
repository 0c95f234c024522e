//! Ant-gravity: before any contact the torso falls as z(t) = z0 + ½ g t² under every task's
//! gravity.

mod common;

use mac_mujoco::robots;
use mac_rl::physics::Physics;
use mac_rl::task::ant::{GRAVITY_TEST, GRAVITY_TRAIN, gravity};

#[test]
fn torso_free_fall_matches_constant_acceleration() {
    let mut ant = robots::ant().expect("ant loads");
    let z_axis = ant.joint_qpos_index("root").expect("root joint") + 2;
    for g in GRAVITY_TRAIN.iter().chain(&GRAVITY_TEST) {
        ant.apply(&gravity(*g)).expect("gravity applies");
        assert_eq!(ant.gravity(), [0.0, 0.0, *g]);
        // High above the floor, every joint inside its range and at rest: in a uniform field no
        // internal force arises, so the torso follows the free-fall parabola.
        let mut qpos = ant.qpos0();
        qpos[z_axis] = 3.0;
        for k in 0..4 {
            let ankle = ant
                .joint_qpos_index(&format!("ankle_{}", k + 1))
                .expect("ankle");
            qpos[ankle] = if k % 3 == 0 { 0.87 } else { -0.87 }; // ±50°
        }
        ant.set_state(&qpos, &[0.0; 14]).expect("state");
        ant.set_control(&[0.0; 8]).expect("control");
        let z0 = ant.body_position("torso").expect("torso")[2];
        let n = 30;
        ant.step(n).expect("step");
        let t = ant.time();
        assert!((t - n as f64 * 0.01).abs() < 1e-12);
        let drop = z0 - ant.body_position("torso").expect("torso")[2];
        let expected = -0.5 * g * t * t;
        assert!(
            expected < 2.6,
            "the test must stay clear of the floor (drop {expected})"
        );
        assert!(
            (drop - expected).abs() <= 0.01 * expected,
            "g = {g}: fell {drop} m in {t} s, expected {expected} m"
        );
    }
}

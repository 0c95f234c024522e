//! The core's generic tasks re-exported for users who load their own robot, and the Rapier
//! constructor of [`JointReach`] that knows the layout of ball joints. [`JointReach`] and
//! [`gravity_family`] live in `mac_rl::task::generic` (they are written against `Physics` only);
//! the paper's HalfCheetah and Ant tasks live in `mac_rl::task` and run on the robots of
//! [`crate::robots`] unchanged.

pub use mac_rl::task::generic::{JointReach, gravity_family};

/// [`JointReach`] for a Rapier robot, which may have ball joints: their quaternion entries
/// target the start orientation (`None` target: half a radian or metre from `qpos0` on every
/// other joint). [`JointReach::for_physics`] suits robots without ball joints on any backend.
pub fn joint_reach(physics: &crate::RapierPhysics, target: Option<Vec<f64>>) -> JointReach {
    use mac_rl::physics::Physics as _;
    let floating = physics.is_floating();
    let (qo, vo) = if floating { (7, 6) } else { (0, 0) };
    let q0 = physics.qpos0();
    let balls = physics.ball_joints();
    let target = target.unwrap_or_else(|| {
        let mut t = q0[qo..].to_vec();
        for (name, (qi, _)) in physics.joint_names().iter().zip(physics.joint_offsets()) {
            if !balls.contains(name) {
                t[qi - qo] += 0.5;
            }
        }
        t
    });
    JointReach {
        qpos_offset: qo,
        qvel_offset: vo,
        velocity_dim: physics.qvel().len() - vo,
        ..JointReach::with_target(physics.n_actuators(), target)
    }
}

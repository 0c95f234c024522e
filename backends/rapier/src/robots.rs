//! The robots shipped in `robots/urdf/`, embedded in the crate, with the options that make them
//! match their MuJoCo twins in `robots/mujoco/`.
//!
//! | robot | base | qpos | actuators |
//! |---|---|---|---|
//! | [`half_cheetah`] | fixed, root chain `rootx`, `rootz`, `rooty` | 9 | 6 |
//! | [`ant`] | floating, torso at z 0.75 | 15 | 8 |
//! | [`pendulum`] | fixed, pivot at z 2 | 1 | 1 |
//! | [`two_link_arm`] | fixed, shoulder at z 2 | 2 | 2 |

use std::collections::BTreeMap;

use mac_rl::physics::PhysicsResult;

use crate::{
    ActuatorSpec, Base, BasePose, Drive, Floor, JointExtras, RapierOptions, RapierPhysics,
};

/// `robots/urdf/half_cheetah.urdf`.
pub const HALF_CHEETAH_URDF: &str = include_str!("../../../robots/urdf/half_cheetah.urdf");
/// `robots/urdf/ant.urdf`.
pub const ANT_URDF: &str = include_str!("../../../robots/urdf/ant.urdf");
/// `robots/urdf/pendulum.urdf`.
pub const PENDULUM_URDF: &str = include_str!("../../../robots/urdf/pendulum.urdf");
/// `robots/urdf/two_link_arm.urdf`.
pub const TWO_LINK_ARM_URDF: &str = include_str!("../../../robots/urdf/two_link_arm.urdf");

/// HalfCheetah leg joints with MuJoCo's stiffness and gear, in actuator order.
const CHEETAH_LEGS: [(&str, f64, f64); 6] = [
    ("bthigh", 240.0, 120.0),
    ("bshin", 180.0, 90.0),
    ("bfoot", 120.0, 60.0),
    ("fthigh", 180.0, 120.0),
    ("fshin", 120.0, 60.0),
    ("ffoot", 60.0, 30.0),
];

/// Options of the half-cheetah: MuJoCo's step 0.01 s, armature 0.1 and joint stiffness on the
/// legs, gears 120/90/60/120/60/30, friction 0.4, floor at z 0. Damping comes from the URDF.
pub fn half_cheetah_options() -> RapierOptions {
    let joints: BTreeMap<String, JointExtras> = CHEETAH_LEGS
        .iter()
        .map(|(name, stiffness, _)| {
            (
                name.to_string(),
                JointExtras {
                    armature: Some(0.1),
                    stiffness: Some(*stiffness),
                    ..JointExtras::default()
                },
            )
        })
        .collect();
    RapierOptions {
        timestep: 0.01,
        base: Base::Fixed,
        actuators: Some(
            CHEETAH_LEGS
                .iter()
                .map(|(name, _, gear)| ActuatorSpec::new(*name, *gear))
                .collect(),
        ),
        joints,
        friction: 0.4,
        floor: Some(Floor {
            height: 0.0,
            friction: 0.4,
        }),
        drive: Drive::Torque,
        rated_acceleration: None,
        // Measured and published without it; the capsules are thick and slow.
        soft_ccd: 0.0,
        ..RapierOptions::default()
    }
}

/// The half-cheetah: `qpos = [rootx, rootz, rooty, bthigh, bshin, bfoot, fthigh, fshin, ffoot]`,
/// controls in MuJoCo's actuator order.
pub fn half_cheetah() -> PhysicsResult<RapierPhysics> {
    half_cheetah_with(half_cheetah_options())
}

/// The half-cheetah with custom options.
pub fn half_cheetah_with(options: RapierOptions) -> PhysicsResult<RapierPhysics> {
    RapierPhysics::from_urdf_str_named(HALF_CHEETAH_URDF, "robots/urdf/half_cheetah.urdf", options)
}

/// Options of the ant: floating torso at z 0.75, ankles at ±1 rad in `qpos0`, armature 1 on every
/// hinge (damping 1 comes from the URDF), gear 150 in MuJoCo's actuator order (hip_4, ankle_4,
/// hip_1, …), friction 1.
pub fn ant_options() -> RapierOptions {
    let order = [4, 1, 2, 3];
    let mut actuators = Vec::new();
    for k in order {
        actuators.push(ActuatorSpec::new(format!("hip_{k}"), 150.0));
        actuators.push(ActuatorSpec::new(format!("ankle_{k}"), 150.0));
    }
    RapierOptions {
        timestep: 0.01,
        base: Base::Floating,
        base_pose: BasePose {
            position: [0.0, 0.0, 0.75],
            orientation: [1.0, 0.0, 0.0, 0.0],
        },
        // The standard model's start height, not the automatic one.
        auto_height: None,
        // The ankles start inside their ranges, at the ±1 rad of the standard file's
        // `init_qpos`: MuJoCo starts them at 0 and lets its soft limits push them in, but
        // Rapier's hard limits would correct a 30° violation in one step and kick the torso.
        initial_joints: [
            ("ankle_1", 1.0),
            ("ankle_2", -1.0),
            ("ankle_3", -1.0),
            ("ankle_4", 1.0),
        ]
        .into_iter()
        .map(|(j, q)| (j.to_string(), q))
        .collect(),
        actuators: Some(actuators),
        default_armature: 1.0,
        drive: Drive::Torque,
        rated_acceleration: None,
        friction: 1.0,
        floor: Some(Floor {
            height: 0.0,
            friction: 1.0,
        }),
        soft_ccd: 0.0,
        ..RapierOptions::default()
    }
}

/// The ant: `qpos = [x, y, z, qw, qx, qy, qz, hip_1, ankle_1, …, hip_4, ankle_4]`.
pub fn ant() -> PhysicsResult<RapierPhysics> {
    ant_with(ant_options())
}

/// The ant with custom options.
pub fn ant_with(options: RapierOptions) -> PhysicsResult<RapierPhysics> {
    RapierPhysics::from_urdf_str_named(ANT_URDF, "robots/urdf/ant.urdf", options)
}

/// Options of the pendulum: a 1 kg bob 1 m below a pivot at z 2 turning about +y, one motor of
/// gear 2 N·m, no floor contact possible.
pub fn pendulum_options() -> RapierOptions {
    RapierOptions {
        actuators: Some(vec![ActuatorSpec::new("hinge", 2.0)]),
        drive: Drive::Torque,
        rated_acceleration: None,
        soft_ccd: 0.0,
        ..RapierOptions::default()
    }
}

/// The pendulum: `qpos = [hinge]`, 0 hanging down.
pub fn pendulum() -> PhysicsResult<RapierPhysics> {
    pendulum_with(pendulum_options())
}

/// The pendulum with custom options.
pub fn pendulum_with(options: RapierOptions) -> PhysicsResult<RapierPhysics> {
    RapierPhysics::from_urdf_str_named(PENDULUM_URDF, "robots/urdf/pendulum.urdf", options)
}

/// Options of the two-link arm: shoulder and elbow motors, gears 5 and 2 N·m.
pub fn two_link_arm_options() -> RapierOptions {
    RapierOptions {
        actuators: Some(vec![
            ActuatorSpec::new("shoulder", 5.0),
            ActuatorSpec::new("elbow", 2.0),
        ]),
        drive: Drive::Torque,
        rated_acceleration: None,
        soft_ccd: 0.0,
        ..RapierOptions::default()
    }
}

/// The two-link arm: `qpos = [shoulder, elbow]`, 0 hanging down.
pub fn two_link_arm() -> PhysicsResult<RapierPhysics> {
    two_link_arm_with(two_link_arm_options())
}

/// The two-link arm with custom options.
pub fn two_link_arm_with(options: RapierOptions) -> PhysicsResult<RapierPhysics> {
    RapierPhysics::from_urdf_str_named(TWO_LINK_ARM_URDF, "robots/urdf/two_link_arm.urdf", options)
}

/// Names accepted by [`load`]: the file stems of `robots/urdf/`.
pub const ROBOTS: [&str; 4] = ["half_cheetah", "ant", "pendulum", "two_link_arm"];

/// The shipped robot with file stem `name` (as `mac_rl::task::paper::Benchmark::robot` names
/// them), with its default options. `half_cheetah_pier` has no URDF twin yet.
pub fn load(name: &str) -> PhysicsResult<RapierPhysics> {
    load_with(name, |_| {})
}

/// [`load`] with the robot's default options changed by `edit` first (for example Rapier's
/// solver iterations), to measure what an option does.
pub fn load_with(
    name: &str,
    edit: impl FnOnce(&mut RapierOptions),
) -> PhysicsResult<RapierPhysics> {
    let with = |mut o: RapierOptions, f: fn(RapierOptions) -> PhysicsResult<RapierPhysics>| {
        edit(&mut o);
        f(o)
    };
    match name {
        "half_cheetah" => with(half_cheetah_options(), half_cheetah_with),
        "ant" => with(ant_options(), ant_with),
        "pendulum" => with(pendulum_options(), pendulum_with),
        "two_link_arm" => with(two_link_arm_options(), two_link_arm_with),
        other => Err(mac_rl::physics::PhysicsError::Model {
            path: format!("robots/urdf/{other}.urdf"),
            message: format!(
                "no such robot for the rapier backend (available: {})",
                ROBOTS.join(", ")
            ),
        }),
    }
}

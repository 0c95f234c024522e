//! A user's URDF robot, loaded from the handful of choices a command line offers: base,
//! start height, package folders, actuated joints and gear. `custom_urdf` (the example) and
//! `mac-bench video --urdf` load robots through it, so the same flags give the same robot.

use std::path::{Path, PathBuf};

use mac_rl::physics::PhysicsResult;

use crate::{ActuatorSpec, Base, BasePose, RapierOptions, RapierPhysics};

/// How to load a user's URDF robot.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CustomRobot {
    /// The root moves freely (legged robots) instead of being fixed to the world.
    pub floating: bool,
    /// Height of the root at the start, metres; `None`: 0 for a fixed base, and for a floating
    /// one the lowest collision point just above the floor.
    pub height: Option<f64>,
    /// Folders holding the packages of `package://` mesh URIs.
    pub package_paths: Vec<PathBuf>,
    /// Joints to actuate; empty: every revolute and prismatic joint (or all joints, when a
    /// gear is given).
    pub actuate: Vec<String>,
    /// Torque (N·m) or force (N) per unit control; 0 keeps the URDF's `<limit effort>`.
    pub gear: f64,
}

impl CustomRobot {
    /// The Rapier options these choices make (actuators left to the URDF).
    pub fn options(&self) -> RapierOptions {
        RapierOptions {
            base: if self.floating {
                Base::Floating
            } else {
                Base::Fixed
            },
            base_pose: BasePose {
                position: [0.0, 0.0, self.height.unwrap_or(0.0)],
                ..BasePose::default()
            },
            auto_height: if self.height.is_some() {
                None
            } else {
                RapierOptions::default().auto_height
            },
            package_paths: self.package_paths.clone(),
            ..RapierOptions::default()
        }
    }

    /// Loads `urdf` with these choices. Naming joints or a gear loads the file twice: once to
    /// learn its joints, then with the actuators set.
    pub fn load(&self, urdf: &Path) -> PhysicsResult<RapierPhysics> {
        let mut options = self.options();
        if !self.actuate.is_empty() || self.gear > 0.0 {
            let joints: Vec<String> = if self.actuate.is_empty() {
                let probe = RapierPhysics::from_urdf_file(urdf, options.clone())?;
                probe.joint_names().iter().map(|s| s.to_string()).collect()
            } else {
                self.actuate.clone()
            };
            let gear = if self.gear > 0.0 { self.gear } else { 1.0 };
            options.actuators = Some(joints.iter().map(|j| ActuatorSpec::new(j, gear)).collect());
        }
        RapierPhysics::from_urdf_file(urdf, options)
    }
}

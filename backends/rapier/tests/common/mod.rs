//! Shared test helpers: the pendulum environments and small URDFs.

#![allow(dead_code, clippy::unwrap_used)]

use std::sync::Arc;

use mac_rapier::tasks::{JointReach, gravity_family};
use mac_rapier::{ActuatorSpec, RapierOptions, RapierPhysics, robots};
use mac_rl::env::ControlEnv;
use mac_rl::physics::{Physics, TaskParams};
use mac_rl::task::{Task, TaskFamily};

/// The pendulum with a 5 N·m motor: too weak to spin it over the top against the gravities of
/// [`pendulum_family`] (the angle stays in one well), strong enough to hold 0.3 rad in all.
pub fn strong_pendulum() -> RapierPhysics {
    robots::pendulum_with(RapierOptions {
        actuators: Some(vec![ActuatorSpec::new("hinge", 5.0)]),
        ..robots::pendulum_options()
    })
    .unwrap()
}

/// Hold the pendulum at 0.3 rad: the torque needed grows with gravity.
pub fn hold_task(p: &RapierPhysics) -> Arc<dyn Task> {
    let mut t = JointReach::for_physics(p, Some(vec![0.3]));
    t.init_noise = 0.3;
    Arc::new(t)
}

/// Gravity 6, 9, 12, 15 m/s² for training; 7.5 and 13.5 held out.
pub fn pendulum_family() -> TaskFamily {
    gravity_family("pendulum_gravity", &[6.0, 9.0, 12.0, 15.0], &[7.5, 13.5])
}

pub fn pendulum_env(params: &TaskParams) -> ControlEnv<RapierPhysics> {
    let p = strong_pendulum();
    let task = hold_task(&p);
    ControlEnv::with_params(p, task, params.clone()).unwrap()
}

/// A URDF with one link on one joint of the given type and axis, no gravity effect on a
/// vertical axis; `extra` is spliced into the joint element.
pub fn one_joint_urdf(kind: &str, axis: &str) -> String {
    format!(
        r#"<robot name="one_joint">
  <link name="base"/>
  <link name="arm">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <collision>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <geometry><box size="1 0.1 0.1"/></geometry>
    </collision>
  </link>
  <joint name="j" type="{kind}">
    <parent link="base"/>
    <child link="arm"/>
    <origin xyz="0 0 1" rpy="0 0 0"/>
    <axis xyz="{axis}"/>
    <limit lower="-10" upper="10" effort="1" velocity="10"/>
  </joint>
</robot>"#
    )
}

/// Steps `p` until time `t` (whole substeps).
pub fn run_for(p: &mut dyn Physics, t: f64) {
    let n = (t / p.timestep()).round() as usize;
    p.step(n).unwrap();
}

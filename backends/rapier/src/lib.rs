//! # mac-rapier
//!
//! A pure-Rust physics backend for mac-rl: [`RapierPhysics`] implements
//! [`mac_rl::physics::Physics`] over [Rapier](https://rapier.rs)'s reduced-coordinate multibody
//! solver, with robots loaded from URDF by `rapier3d-urdf`. The same tasks, models and planners
//! that run on MuJoCo run here.
//!
//! ```no_run
//! use mac_rapier::{RapierOptions, RapierPhysics};
//! use mac_rl::physics::Physics;
//!
//! let mut robot = RapierPhysics::from_urdf_file("my_robot.urdf", RapierOptions::default())?;
//! robot.set_control(&vec![0.1; robot.n_actuators()])?;
//! robot.step(5)?;
//! println!("{:?}", robot.qpos());
//! # Ok::<(), mac_rl::physics::PhysicsError>(())
//! ```
//!
//! ## Features
//! - Load a URDF from a file or a string; fixed or floating base ([`Base`]); Z-up gravity;
//!   configurable physics step and Rapier solver iterations ([`RapierOptions`]).
//! - MuJoCo's generalised-coordinate layout (see [`RapierPhysics`]), so a task written for the
//!   MuJoCo robots runs on their URDF twins in [`robots`].
//! - Actuators on named joints with gear and control range ([`ActuatorSpec`]); by default one
//!   motor per revolute, continuous and prismatic joint. Torques are re-applied every substep
//!   (Rapier would otherwise keep stale user forces).
//! - `<dynamics damping friction>` (which `rapier3d-urdf` ignores) become the multibody's
//!   implicit joint damping and dry friction; armature and joint springs, which URDF cannot
//!   express, come from [`JointExtras`].
//! - Collision shapes from `<collision>`: boxes, cylinders, spheres, capsules, and meshes with the
//!   `stl`, `wavefront` or `collada` cargo features. An optional floor ([`Floor`]).
//! - Start poses: a base pose and initial joint positions define `qpos0`.
//! - A watchdog: non-finite states, or velocities and positions beyond [`Watchdog`]'s bounds,
//!   end the step with [`PhysicsError::Diverged`](mac_rl::physics::PhysicsError::Diverged).
//! - [`Physics::apply`](mac_rl::physics::Physics::apply) supports gravity, actuator gains, joint
//!   damping and limb scaling (the multibody is rebuilt from the scaled URDF).
//! - Errors name the file and the problem: malformed XML, a joint naming a missing link, an
//!   unknown actuated joint, an unsupported joint type, a missing mesh file.
//!
//! ## Limitations
//! - Refused with an error: `mimic` joints, `planar`, `floating` and `spherical` joints, kinematic
//!   loops, several root links, `package://` mesh paths.
//! - Ignored: `<limit effort velocity>` (except as the default gear), `<safety_controller>`,
//!   `<calibration>`, `<transmission>`, visual shapes.
//! - Joint limits are hard constraints (MuJoCo's are soft), contacts use Rapier's soft-contact
//!   model, and Rapier computes in `f32`: trajectories agree with MuJoCo's qualitatively, not to
//!   the digit (see `robots/README.md`).
//! - Empty links on fixed joints (pure frames such as `tool0`) are merged away by the loader and
//!   have no body to query.

mod geom;
mod load;
mod options;
mod physics;
pub mod robots;
mod scale;
pub mod tasks;

pub use options::{ActuatorSpec, Base, BasePose, Floor, JointExtras, RapierOptions, Watchdog};
pub use physics::RapierPhysics;
pub use rapier3d;
pub use rapier3d_urdf::urdf_rs;

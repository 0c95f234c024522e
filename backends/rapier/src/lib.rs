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
//!   configurable physics step and Rapier solver iterations ([`RapierOptions`]);
//!   [`RapierOptions::fast`] steps with one substep for speed.
//! - MuJoCo's generalised-coordinate layout (see [`RapierPhysics`]), so a task written for the
//!   MuJoCo robots runs on their URDF twins in [`robots`].
//! - [`view`]: every collider's shape and world pose, for renderers (`mac-bench video` draws
//!   Rapier episodes from them with MuJoCo's renderer).
//! - Joints: fixed, revolute, continuous, prismatic, and spherical (three rotational degrees of
//!   freedom: a unit quaternion `w, x, y, z` in `qpos`, the child's angular velocity in its own
//!   frame in `qvel`, as MuJoCo's ball joints; passive). `mimic` joints follow their leader
//!   (`q = multiplier × q_leader + offset`) through a stiff implicit motor; they keep their
//!   place in `qpos` but are never actuators.
//! - Actuators on named joints with gear and control range ([`ActuatorSpec`]); by default one
//!   motor per revolute, continuous and prismatic joint that mimics nothing. By default
//!   ([`Drive::RatedSpeed`]) an effort acts through an implicit motor capped at the joint's
//!   URDF `<limit velocity>`, and actuated joints carry an armature of gear / 1000 rad/s²
//!   ([`RapierOptions::rated_acceleration`]): what keeps robots from the wild stable under full
//!   effort; a mimic joint carries its leader's armature (scaled by the multiplier), as it is
//!   geared to the same actuator. [`Drive::Torque`] applies explicit torques, re-applied every
//!   substep (Rapier would otherwise keep stale user forces); the shipped robots use it.
//! - Inertias made usable: CAD rounding residues (negative moments down to −10⁻¹²) read as 0,
//!   principal moments of massive links raised to a small floor (a point mass or a rod with
//!   no moment about its axis would make the mass matrix singular), tensors no solid body has
//!   (a negative principal moment with a positive diagonal, or one moment above the sum of the
//!   other two) made physical by raising the smallest moment, and links with collision shapes
//!   but no `<inertial>` given the shapes' mass at 1000 kg/m³; a joint whose limits exclude
//!   0 starts at its nearest limit; a joint that moves nothing (an empty child subtree) becomes
//!   fixed. Each is a loader note.
//! - `<dynamics damping friction>` (which `rapier3d-urdf` ignores) become the multibody's
//!   implicit joint damping and dry friction; armature and joint springs, which URDF cannot
//!   express, come from [`JointExtras`].
//! - Collision shapes from `<collision>`: boxes, cylinders, spheres, capsules, and STL, OBJ and
//!   Collada (`.dae`) meshes with their `<scale>`. Links that move get the mesh's convex hull
//!   (or a convex decomposition), cut down to at most 128 vertices
//!   ([`RapierOptions::max_hull_vertices`]); links that never move keep the triangles
//!   ([`MeshShapes`]). Mesh paths may be relative, absolute, `file://` or
//!   `package://` URIs, resolved as ROS tools do (see [`RapierOptions::package_paths`]).
//! - Safe starts: parent-child contacts are filtered ([`RapierOptions::parent_child_collisions`]),
//!   a floating robot starts with its lowest point just above the floor
//!   ([`RapierOptions::auto_height`]), and a robot that diverges in its first half second gets
//!   an error that says what to try (a floating base, a start height, no self-collisions).
//! - Lenient reading: a stray element inside `<geometry>` (such as `<material>`) is dropped, a
//!   number such as `-1.57.` is read as C's `strtod` reads it (−1.57), as other simulators do, a
//!   `<collision>` or `<visual>` whose `<mesh>` has no `filename` is skipped (and so is a
//!   `<texture>` without one), a `<mimic>` on a fixed joint is dropped, a `<mimic>` naming a
//!   joint the file lacks reads it with the follower's prefix or is dropped, and a joint limit with
//!   lower > upper is read as no limit; [`RapierPhysics::loader_notes`] lists these fixes.
//!   `package:///pkg/path` is read as `package://pkg/path`, and a binary STL whose header
//!   starts with `solid` is read as binary.
//!   A file is refused as xacro only when it uses xacro (`<xacro:…>` elements, `$(…)`/`${…}`
//!   substitutions outside comments), not for the `xmlns:xacro` that expanded files keep.
//! - Mimic chains: a joint that mimics a mimic joint follows the chain's root leader
//!   (multipliers multiplied, offsets composed); a loop among mimic joints is refused.
//! - An empty root link (a `world` or `base` frame on fixed joints) is kept as the root, fixed
//!   or floating.
//! - An optional floor ([`Floor`]). Start poses: a base pose and initial joint positions define
//!   `qpos0`.
//! - A watchdog: non-finite states, or velocities and positions beyond [`Watchdog`]'s bounds,
//!   end the step with [`PhysicsError::Diverged`](mac_rl::physics::PhysicsError::Diverged); so
//!   does a panic of Rapier's solver on a state turned non-finite inside its substeps. A rotor
//!   (a revolute joint that turns without end and has no rated speed) has its own, higher
//!   velocity bound, and its angle need only be finite.
//! - [`Physics::apply`](mac_rl::physics::Physics::apply) supports gravity, actuator gains, joint
//!   damping and limb scaling (the multibody is rebuilt from the scaled URDF).
//! - Errors name the file and the problem: malformed XML, xacro (expand it first), a joint naming
//!   a missing link, an unknown actuated joint, an unsupported joint type, a mesh that cannot
//!   be found (a `package://` miss names the package and the folders searched) or read,
//!   negative or non-finite masses and sizes.
//!
//! ## Limitations
//! - Refused with an error: `planar` and `floating` joints, kinematic loops, several root links,
//!   actuators on ball or mimic joints, xacro files, mesh formats other than STL, OBJ
//!   and Collada, URI schemes other than `package://` and `file://`.
//! - `<limit effort>` is the default gear and `<limit velocity>` the rated speed of
//!   [`Drive::RatedSpeed`]; neither bounds an explicit [`Drive::Torque`]. Ignored:
//!   `<safety_controller>`,
//!   `<calibration>`, `<transmission>`, `<gazebo>`, visual shapes (their mesh files need not
//!   exist), limits of ball joints, spring extras on ball joints.
//! - A mimic joint pulls its follower only: the leader feels no reaction, and a follower pushed
//!   hard (a contact) lags its target until the motor catches up.
//! - Joint limits are hard constraints (MuJoCo's are soft), contacts use Rapier's soft-contact
//!   model, and Rapier computes in `f32`: trajectories agree with MuJoCo's qualitatively, not to
//!   the digit (see `robots/README.md`).
//! - Empty links on fixed joints (pure frames such as `tool0`) are merged away by the loader and
//!   have no body to query.
//! - Speed: Rapier rebuilds a multibody's dense mass matrix at every solver substep, one product
//!   per link, so a legged robot at the default four substeps steps well below MuJoCo's speed;
//!   [`RapierOptions::fast`] is one substep, at some cost in stability (the crate's README
//!   compares both engines on the same URDFs). Rapier's swept CCD is off: it never moves a
//!   multibody link, and the soft CCD ([`RapierOptions::soft_ccd`]) does its work.

mod custom;
mod geom;
mod lenient;
mod mesh;
mod options;
mod physics;
pub mod robots;
mod scale;
pub mod tasks;
mod urdf;
pub mod view;

pub use custom::CustomRobot;
pub use mesh::{write_obj, write_stl};
pub use options::{
    ActuatorSpec, Base, BasePose, Drive, Floor, JointExtras, MeshShapes, RapierOptions, Watchdog,
};
pub use physics::RapierPhysics;
pub use rapier3d;
pub use rapier3d_urdf::urdf_rs;

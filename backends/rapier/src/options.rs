//! Loader and simulation options: small documented structs where each field states its default.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// How the URDF's root link is attached to the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Base {
    /// The root link is welded to the world (robot arms, planar robots built on dummy slide
    /// joints such as the half-cheetah). Generalised coordinates are the joints only.
    #[default]
    Fixed,
    /// The root link moves freely (legged robots). `qpos` starts with the root pose
    /// `[x, y, z, qw, qx, qy, qz]` and `qvel` with `[vx, vy, vz, wx, wy, wz]`, as MuJoCo's free
    /// joint: linear velocity of the root frame's origin in the world frame, angular velocity in
    /// the root body's frame.
    Floating,
}

/// The pose of the root link at `qpos0`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BasePose {
    /// Position in metres. Default `(0, 0, 0)`.
    pub position: [f64; 3],
    /// Orientation as a unit quaternion `w, x, y, z` (normalised on load). Default identity.
    pub orientation: [f64; 4],
}

impl Default for BasePose {
    fn default() -> Self {
        Self {
            position: [0.0; 3],
            orientation: [1.0, 0.0, 0.0, 0.0],
        }
    }
}

/// One actuator: a motor producing `gear × gain × clamp(ctrl, ctrl_range)` on a joint (a torque
/// on revolute joints, a force on prismatic ones), like MuJoCo's `<motor>`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorSpec {
    /// The URDF joint it drives (revolute, continuous or prismatic).
    pub joint: String,
    /// Torque (N·m) or force (N) per unit control.
    pub gear: f64,
    /// Controls are clamped into this range before the gear is applied.
    pub ctrl_range: [f64; 2],
}

impl ActuatorSpec {
    /// A motor on `joint` with gear `gear` and control range `[-1, 1]`.
    pub fn new(joint: impl Into<String>, gear: f64) -> Self {
        Self {
            joint: joint.into(),
            gear,
            ctrl_range: [-1.0, 1.0],
        }
    }
}

/// How an actuator's effort acts on its joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Drive {
    /// The effort `gear × ctrl` is applied as an explicit torque (or force), whatever the
    /// joint's speed, like MuJoCo's `<motor>`. The shipped robots use it, as their MJCF twins.
    Torque,
    /// The same effort, capped by the joint's rated speed (URDF `<limit velocity>`): an implicit
    /// motor drives the joint towards `sign(ctrl) × velocity` with at most `|gear × ctrl|`, so
    /// below the rated speed it is the torque above, and it never pushes a joint past it. A
    /// light link under a large effort limit (fingers, feet, grippers) then reaches its rated
    /// speed in one step instead of diverging. Joints without a positive velocity limit get
    /// [`Drive::Torque`]. The default, for robots from the wild.
    #[default]
    RatedSpeed,
}

/// Joint properties URDF cannot express (or that override its `<dynamics>`).
///
/// `None` keeps the URDF value (damping, friction) or zero (armature, stiffness).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JointExtras {
    /// Viscous damping (N·m·s/rad or N·s/m); overrides `<dynamics damping>`.
    pub damping: Option<f64>,
    /// Dry friction (MuJoCo's `frictionloss`); overrides `<dynamics friction>`.
    pub friction: Option<f64>,
    /// Reflected rotor inertia added to the joint's diagonal of the mass matrix (MuJoCo's
    /// `armature`).
    pub armature: Option<f64>,
    /// Passive spring stiffness towards `spring_ref` (MuJoCo's `stiffness`).
    pub stiffness: Option<f64>,
    /// Rest position of the spring. Default 0.
    pub spring_ref: Option<f64>,
}

/// A flat floor under the robot (URDF describes robots, not worlds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Floor {
    /// Height of the floor surface in metres. Default 0.
    pub height: f64,
    /// Coulomb friction coefficient. Pairs combine with the maximum of both coefficients, as
    /// MuJoCo does. Default 1.0.
    pub friction: f64,
}

impl Default for Floor {
    fn default() -> Self {
        Self {
            height: 0.0,
            friction: 1.0,
        }
    }
}

/// How a `<collision><mesh>` becomes a Rapier collision shape.
///
/// Rapier's contacts between two triangle meshes are not supported and a moving triangle mesh
/// has no volume, so links that move get convex shapes; links that never move (the root of a
/// fixed base and what is welded to it) may keep the exact triangles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MeshShapes {
    /// Convex hull on links that move, the triangle mesh on links that never move (default).
    #[default]
    Auto,
    /// Convex hull on every link.
    ConvexHull,
    /// Convex decomposition (V-HACD, for concave parts such as a gripper's palm) on links that
    /// move, the triangle mesh on links that never move. Slower to load than a hull.
    ConvexDecomposition,
    /// The triangle mesh on every link (moving meshes touch the floor and primitive shapes, not
    /// other meshes).
    TriMesh,
}

/// Bounds of the divergence watchdog: a step whose state leaves them is a
/// [`mac_rl::physics::PhysicsError::Diverged`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Watchdog {
    /// Largest allowed |generalised velocity| component (m/s or rad/s). Default 1000.
    pub max_velocity: f64,
    /// Largest allowed |generalised position| component (m, rad or quaternion). Default 1e4.
    pub max_position: f64,
    /// Largest allowed |velocity| of a revolute joint that turns without end and has no
    /// `<limit velocity>` (a rotor: `continuous`, or a range past `max_position` on both
    /// sides), in rad/s; such a joint's angle is only required to be finite. Default 1e4: a
    /// drone's rotors run at 1 000-3 000 rad/s, and nothing with a bounded effort and an
    /// armature reaches 10⁴ rad/s in seconds except through a numerical blow-up.
    pub max_spin_velocity: f64,
}

impl Default for Watchdog {
    fn default() -> Self {
        Self {
            max_velocity: 1e3,
            max_position: 1e4,
            max_spin_velocity: 1e4,
        }
    }
}

/// Everything [`crate::RapierPhysics`] needs besides the URDF itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RapierOptions {
    /// Physics step in seconds. Default 0.01 (MuJoCo's robots' step).
    pub timestep: f64,
    /// Rapier's solver iterations (its internal substeps) per physics step. Default 4.
    /// Each substep rebuilds and factorises every multibody's mass matrix, most of the
    /// step's cost on a legged robot.
    pub solver_iterations: usize,
    /// Rapier's projected Gauss-Seidel iterations on the contacts and limits inside each
    /// substep. Default 1 (Rapier's own). More of them tighten the constraints without the
    /// mass matrix being rebuilt, a cheaper lever than `solver_iterations`.
    pub pgs_iterations: usize,
    /// World gravity in m/s², Z up. Default `(0, 0, -9.81)`.
    pub gravity: [f64; 3],
    /// Fixed or floating root. Default [`Base::Fixed`].
    pub base: Base,
    /// Root pose at `qpos0`. Default: the origin, identity orientation.
    pub base_pose: BasePose,
    /// Joint positions at `qpos0` (rad or m), by joint name; unnamed joints start at 0.
    /// Default: none.
    pub initial_joints: BTreeMap<String, f64>,
    /// Actuators in control-vector order. `None` (the default) puts one motor on every revolute,
    /// continuous and prismatic joint in URDF order, with gear = the joint's `<limit effort>`
    /// (1 when the effort is 0) and control range `[-1, 1]`.
    pub actuators: Option<Vec<ActuatorSpec>>,
    /// How actuator efforts act on their joints. Default [`Drive::RatedSpeed`].
    pub drive: Drive,
    /// Per-joint extras (armature, stiffness) and overrides of `<dynamics>`. Default: none.
    pub joints: BTreeMap<String, JointExtras>,
    /// Armature of every joint without an explicit one. Default 0.
    pub default_armature: f64,
    /// Actuated joints without an explicit armature get at least `gear / rated_acceleration`
    /// (the gear is the URDF `<limit effort>` by default, 1 without one): the reflected rotor inertia of an actuator that reaches this
    /// acceleration (rad/s² or m/s²) on its own at full effort. Geared actuators carry such an
    /// inertia (MuJoCo's half-cheetah has armature 0.1 for gears of 30-120, its ant 1 for 150);
    /// without it a light link under a large effort limit is thrown past any bound in one step.
    /// `None` adds nothing. Default `Some(1000.0)`; the shipped robots set `None` and their own.
    pub rated_acceleration: Option<f64>,
    /// Damping (N·m·s/rad or N·s/m) of every joint whose URDF has no `<dynamics>` and that has
    /// no override in `joints`. Default 0 (the shipped robots set their own). With
    /// `default_armature`, the lever that keeps light links (fingers, feet) of robots from the
    /// wild stable under full-effort torques; see the crate's README.
    pub default_damping: f64,
    /// Friction coefficient of the robot's collision shapes. Default 1.0.
    pub friction: f64,
    /// Collisions between the robot's own links (MuJoCo's gym robots have none). Default false.
    pub self_collisions: bool,
    /// With `self_collisions`, also collide a link with its parent. Default false: adjacent
    /// links usually overlap at the joint, and ROS tools, Gazebo, PyBullet and MuJoCo all
    /// filter these pairs.
    pub parent_child_collisions: bool,
    /// Floating base only: lift the root so that the robot's lowest collision point at `qpos0`
    /// sits this many metres above the floor, replacing `base_pose.position[2]`.
    /// `None` keeps the given height. Default `Some(0.01)`.
    pub auto_height: Option<f64>,
    /// How collision meshes become shapes. Default [`MeshShapes::Auto`].
    pub mesh_shapes: MeshShapes,
    /// Folders searched for the packages of `package://name/...` mesh URIs, before the
    /// `ROS_PACKAGE_PATH` and `AMENT_PREFIX_PATH` environment variables and the folders above the
    /// URDF file. A folder matches if it is the package (its name is the package's), contains
    /// it, or contains it a few levels down (a ROS workspace's `src/`). Default: none.
    pub package_paths: Vec<PathBuf>,
    /// A floor to stand on. Default `Some(Floor::default())`, a plane at z = 0.
    pub floor: Option<Floor>,
    /// Directory relative mesh paths are resolved against. Default: the URDF file's directory
    /// (the current directory for URDF given as a string).
    pub mesh_dir: Option<PathBuf>,
    /// Divergence bounds.
    pub watchdog: Watchdog,
    /// Rapier's soft continuous collision detection for every robot link: contacts are
    /// predicted this far (m) along a link's motion in the step, so a foot swung at metres per
    /// second meets the floor instead of sinking into it between two steps and being pushed out
    /// over the next ones. 0 turns it off. Default 0.1, chosen on the floating legged robots
    /// of `example-robot-data` whose feet sank more than 5 cm without it (the `legged-*` runs
    /// of the corpus table in the crate's README). The shipped robots set 0, as they were
    /// measured.
    pub soft_ccd: f64,
    /// Merge every link attached by a fixed joint into its parent link before the multibody is
    /// built (one body: masses, centres of mass and inertias combined, shapes moved along),
    /// except a root's child. Rapier rebuilds the mass matrix at every substep with one dense
    /// product per link, fixed links included, so a legged robot with fixed feet and covers
    /// steps faster with its dynamics unchanged beyond rounding. The merged links are listed in
    /// the loader notes and are no longer bodies: `body_position` and the other body queries do
    /// not know their names (their shapes are the parent's). Default false.
    pub fuse_fixed_links: bool,
    /// At most this many vertices on the convex hull of a moving link's collision mesh (MuJoCo's
    /// `maxhullvert`). Rapier bounds a convex shape by transforming every vertex of it at every
    /// step, so a hull of hundreds of CAD vertices costs more than the rest of the step. A
    /// larger hull is cut down greedily: the extreme points along the axes, then the vertex
    /// farthest outside what is kept, until the limit; the kept hull lies inside the full one,
    /// and the loader notes how far out (mm) the farthest dropped vertex lies. `None` keeps
    /// every vertex; at least 4. Default `Some(128)`: of none, 32, 64 and 128 on the corpus of
    /// the crate's README (seed 0; the `hull-*` rows of its options table), the fewest that
    /// kept as many robots stable as whole hulls, checked again under seed 1. The shipped
    /// robots have no meshes.
    pub max_hull_vertices: Option<usize>,
}

impl RapierOptions {
    /// The defaults stepped for speed: one solver substep per step instead of 4, with 4
    /// Gauss-Seidel passes on the contacts and limits inside it instead of 1. Rapier rebuilds a
    /// multibody's mass matrix once per substep, most of a legged robot's step, so a step costs
    /// about a third of the default's. What it gives up: constraints are solved against one
    /// mass matrix per step, so a chain of light links coupled by mimic joints follows its
    /// leader more loosely, and fewer robots of the corpus stay above the floor under random
    /// full-effort torques (the `fast` rows of the corpus table in the crate's README). The
    /// speed comparison with MuJoCo on the same URDFs, `scripts/urdf-speed.sh`, measures it.
    pub fn fast() -> Self {
        Self {
            solver_iterations: 1,
            pgs_iterations: 4,
            ..Self::default()
        }
    }
}

impl Default for RapierOptions {
    fn default() -> Self {
        Self {
            timestep: 0.01,
            solver_iterations: 4,
            pgs_iterations: 1,
            gravity: [0.0, 0.0, -9.81],
            base: Base::Fixed,
            base_pose: BasePose::default(),
            initial_joints: BTreeMap::new(),
            actuators: None,
            drive: Drive::RatedSpeed,
            joints: BTreeMap::new(),
            default_armature: 0.0,
            rated_acceleration: Some(1000.0),
            default_damping: 0.0,
            friction: 1.0,
            self_collisions: false,
            parent_child_collisions: false,
            auto_height: Some(0.01),
            mesh_shapes: MeshShapes::Auto,
            package_paths: Vec::new(),
            floor: Some(Floor::default()),
            mesh_dir: None,
            watchdog: Watchdog::default(),
            soft_ccd: 0.1,
            fuse_fixed_links: false,
            max_hull_vertices: Some(128),
        }
    }
}

//! The URDF loader: parsing and validating a URDF ([`validate`]), merging fixed links into
//! their parents ([`fuse`]), building the Rapier multibody from it ([`build`]), mimic joints
//! ([`mimic`]), start-pose heuristics ([`placement`]) and
//! reading the state back in MuJoCo's layout ([`state`]).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mac_rl::physics::{PhysicsError, PhysicsResult};
use rapier3d::prelude::*;
use rapier3d_urdf::urdf_rs::{self, JointType, Robot};

use crate::lenient;
use crate::mesh::MeshCache;

mod build;
mod fuse;
mod inertia;
mod mimic;
mod placement;
mod state;
mod validate;

pub(crate) use build::build;
pub(crate) use fuse::fuse_fixed_links;
pub(crate) use mimic::{joint_axis, update_mimics};
pub(crate) use placement::lowest_point;
pub(crate) use state::{read_qpos, read_qvel};
pub(crate) use validate::validate;

/// The URDF as parsed, with where it came from (for error messages and mesh lookup).
#[derive(Debug, Clone)]
pub(crate) struct Source {
    /// The file path, or `<string>`.
    pub label: String,
    /// The parsed robot (nominal, unscaled).
    pub robot: Robot,
    /// Directory relative mesh paths are resolved against.
    pub mesh_dir: PathBuf,
    /// The URDF file's directory (`None` for text), whose ancestors may hold `package://`
    /// packages.
    pub urdf_dir: Option<PathBuf>,
    /// Hash of the URDF text.
    pub text_hash: u64,
    /// What the lenient pre-pass changed.
    pub notes: Vec<String>,
    /// Collision mesh files by their URDF `filename`, resolved by [`validate`].
    pub mesh_paths: HashMap<String, PathBuf>,
    /// Meshes read and converted so far.
    pub meshes: Arc<MeshCache>,
}

pub(crate) fn model_error(label: &str, message: impl Into<String>) -> PhysicsError {
    PhysicsError::Model {
        path: label.to_string(),
        message: message.into(),
    }
}

/// FNV-1a over bytes, for provenance hashes.
pub(crate) fn fnv(bytes: &[u8], seed: u64) -> u64 {
    let mut h = seed ^ 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h = (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3);
    }
    h
}

impl Source {
    /// Parses URDF text; `label` names the file in errors.
    pub fn parse(
        text: &str,
        label: &str,
        mesh_dir: PathBuf,
        urdf_dir: Option<PathBuf>,
    ) -> PhysicsResult<Self> {
        let (clean, notes) = lenient::prepare(text).map_err(|e| model_error(label, e))?;
        let robot = urdf_rs::read_from_string(&clean)
            .map_err(|e| model_error(label, format!("malformed URDF: {e}")))?;
        let mut robot = robot;
        let mut notes = notes;
        inertia::to_link_axes(&mut robot);
        notes.extend(inertia::condition(&mut robot));
        notes.extend(mimic::repair_leaders(&mut robot));
        notes.extend(inertia::fix_empty_joints(&mut robot));
        notes.extend(inertia::massless_shapes_note(&robot));
        notes.extend(validate::displaced_collision_notes(&robot));
        notes.extend(robot.joints.iter().filter(|j| inverted_limit(j)).map(|j| {
            format!(
                "joint `{}` has limit lower {} > upper {}: read as no limit, as \
                 PyBullet does",
                j.name, j.limit.lower, j.limit.upper
            )
        }));
        notes.extend(robot.joints.iter().filter_map(|j| {
            let q = start_in_limits(j)?;
            Some(format!(
                "joint `{}` starts at {q} (its nearest limit), not 0, which lies outside its \
                 limits [{}, {}]; `initial_joints` sets another start",
                j.name, j.limit.lower, j.limit.upper
            ))
        }));
        Ok(Self {
            label: label.to_string(),
            robot,
            mesh_dir,
            urdf_dir,
            text_hash: fnv(text.as_bytes(), 0),
            notes,
            mesh_paths: HashMap::new(),
            meshes: Arc::default(),
        })
    }

    /// Reads and parses a URDF file.
    pub fn read(path: &Path, mesh_dir: Option<PathBuf>) -> PhysicsResult<Self> {
        let label = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| model_error(&label, format!("cannot read the file: {e}")))?;
        let dir = path
            .parent()
            .map(Path::to_path_buf)
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or_else(|| PathBuf::from("."));
        let mesh_dir = mesh_dir.unwrap_or_else(|| dir.clone());
        Self::parse(&text, &label, mesh_dir, Some(dir))
    }
}

/// Kind of a movable joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum JointKind {
    /// One rotational degree of freedom (revolute or continuous).
    Revolute,
    /// One translational degree of freedom.
    Prismatic,
    /// Three rotational degrees of freedom (URDF `spherical`): a unit quaternion in `qpos`,
    /// three angular velocities in `qvel`.
    Ball,
}

impl JointKind {
    /// Entries in `qpos`.
    pub fn nq(self) -> usize {
        if self == Self::Ball { 4 } else { 1 }
    }

    /// Entries in `qvel` (degrees of freedom).
    pub fn nv(self) -> usize {
        if self == Self::Ball { 3 } else { 1 }
    }
}

/// A movable URDF joint as it lives in the multibody.
#[derive(Debug, Clone)]
pub(crate) struct JointSlot {
    pub name: String,
    pub kind: JointKind,
    /// Multibody link id of the child body.
    pub link: usize,
    /// Index of the joint's (first) degree of freedom in the multibody's generalised velocity.
    pub dof: usize,
    /// Spatial axis index (0..3 linear, 3..6 angular) of the (first) free degree of freedom.
    pub axis: usize,
    pub child: RigidBodyHandle,
    pub parent: RigidBodyHandle,
    /// Joint axis in the child body's frame.
    pub axis_in_child: Vector,
    /// Joint anchor in the child body's frame.
    pub anchor_in_child: Vector,
    /// URDF `<dynamics damping>` or its override.
    pub damping: f64,
    /// URDF `<limit velocity>` when positive and finite (rad/s or m/s).
    pub rated_speed: Option<f64>,
    /// A revolute joint that turns without end and has no rated speed (a rotor): the watchdog
    /// holds it to [`crate::Watchdog::max_spin_velocity`] and its angle only to being finite.
    pub endless: bool,
}

/// A joint that follows another: `q = multiplier × q_leader + offset`, enforced by a stiff
/// implicit motor on the follower whose target is updated every substep.
#[derive(Debug, Clone)]
pub(crate) struct MimicSlot {
    pub follower: usize,
    pub leader: usize,
    pub multiplier: f64,
    pub offset: f64,
}

/// An actuator bound to a joint slot.
#[derive(Debug, Clone)]
pub(crate) struct ActuatorSlot {
    pub joint: usize,
    pub gear: f64,
    pub range: [f64; 2],
}

/// A named link.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BodySlot {
    pub handle: RigidBodyHandle,
    /// Multibody link id (the root has id 0).
    pub link: usize,
}

/// Everything that changes during a simulation, cloned for snapshots and resets.
#[derive(Clone)]
pub(crate) struct World {
    pub bodies: RigidBodySet,
    pub colliders: ColliderSet,
    pub islands: IslandManager,
    pub broad_phase: BroadPhaseBvh,
    pub narrow_phase: NarrowPhase,
    pub impulse_joints: ImpulseJointSet,
    pub multibody_joints: MultibodyJointSet,
    pub soft_bodies: SoftBodySet,
    pub time: f64,
    pub ctrl: Vec<f64>,
}

impl World {
    pub fn multibody(&self, index: MultibodyIndex) -> &Multibody {
        self.multibody_joints
            .get_multibody(index)
            .unwrap_or_else(|| unreachable!("the robot's multibody exists for the model's life"))
    }

    pub fn multibody_mut(&mut self, index: MultibodyIndex) -> &mut Multibody {
        self.multibody_joints
            .get_multibody_mut(index)
            .unwrap_or_else(|| unreachable!("the robot's multibody exists for the model's life"))
    }
}

/// A compiled robot: the world at `qpos0` and the maps from names to Rapier objects.
#[derive(Clone)]
pub(crate) struct Model {
    pub template: World,
    pub multibody: MultibodyIndex,
    pub root: BodySlot,
    pub floating: bool,
    pub joints: Vec<JointSlot>,
    pub joint_index: HashMap<String, usize>,
    pub actuators: Vec<ActuatorSlot>,
    pub bodies: HashMap<String, BodySlot>,
    /// Every link's rigid body (for clearing forces).
    pub link_bodies: Vec<RigidBodyHandle>,
    pub qpos0: Vec<f64>,
    /// Mimic joints, updated before every substep.
    pub mimics: Vec<MimicSlot>,
    /// What to try if the robot diverges.
    pub start_hint: String,
    /// Whether the start itself is suspect (a legged robot on a fixed base, links inside the
    /// floor, self-collisions on): then every divergence gets the hint, not only early ones.
    pub start_suspect: bool,
    /// Whether the robot looks legged (see [`placement::looks_legged`]).
    pub legged: bool,
    /// Unique id of this build, so snapshots of another build are refused.
    pub build_id: u64,
}

impl Model {
    /// Lengths of `qpos` and `qvel`.
    pub fn dims(&self) -> (usize, usize) {
        let (q, v) = if self.floating { (7, 6) } else { (0, 0) };
        self.joints
            .iter()
            .fold((q, v), |(q, v), j| (q + j.kind.nq(), v + j.kind.nv()))
    }
}

/// A revolute or prismatic joint whose `<limit>` has lower > upper: simulated without a limit
/// (PyBullet, for one, reads such a range as no limit).
fn inverted_limit(j: &urdf_rs::Joint) -> bool {
    matches!(j.joint_type, JointType::Revolute | JointType::Prismatic)
        && j.limit.lower > j.limit.upper
}

/// A revolute or prismatic joint whose limits exclude 0 (the loader's start): the nearest
/// limit, where it starts instead. A start outside hard limits would be corrected in one step,
/// with an impulse that throws light links past any velocity bound.
pub(crate) fn start_in_limits(j: &urdf_rs::Joint) -> Option<f64> {
    let (lo, hi) = (j.limit.lower, j.limit.upper);
    let limited = matches!(j.joint_type, JointType::Revolute | JointType::Prismatic);
    (limited && lo <= hi && !(lo..=hi).contains(&0.0)).then(|| 0.0_f64.clamp(lo, hi))
}

fn movable(t: &JointType) -> Option<JointKind> {
    match t {
        JointType::Revolute | JointType::Continuous => Some(JointKind::Revolute),
        JointType::Prismatic => Some(JointKind::Prismatic),
        JointType::Spherical => Some(JointKind::Ball),
        _ => None,
    }
}

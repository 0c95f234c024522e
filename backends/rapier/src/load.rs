//! Parsing and validating a URDF, and building the Rapier multibody from it.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mac_rl::physics::{PhysicsError, PhysicsResult};
use rapier3d::prelude::*;
use rapier3d_urdf::urdf_rs::{self, Geometry, JointType, Robot};
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};

use crate::geom::{pose_of, quat_wxyz, to_quat};
use crate::lenient;
use crate::mesh::{self, MeshCache, PackageSearch};
use crate::options::{Base, RapierOptions};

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
    /// Whether the robot looks legged (see [`looks_legged`]).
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

fn movable(t: &JointType) -> Option<JointKind> {
    match t {
        JointType::Revolute | JointType::Continuous => Some(JointKind::Revolute),
        JointType::Prismatic => Some(JointKind::Prismatic),
        JointType::Spherical => Some(JointKind::Ball),
        _ => None,
    }
}

/// A number that stays finite as Rapier's `f32`.
fn finite(v: f64) -> bool {
    (v as f32).is_finite()
}

fn finite_pose(p: &urdf_rs::Pose) -> bool {
    p.xyz.0.iter().chain(p.rpy.0.iter()).all(|v| finite(*v))
}

fn geometry_ok(g: &Geometry) -> bool {
    let ok = |v: f64| finite(v) && v >= 0.0;
    match g {
        Geometry::Box { size } => size.0.iter().all(|v| ok(*v)),
        Geometry::Cylinder { radius, length } | Geometry::Capsule { radius, length } => {
            ok(*radius) && ok(*length)
        }
        Geometry::Sphere { radius } => ok(*radius),
        Geometry::Mesh { scale, .. } => scale.is_none_or(|s| s.0.iter().all(|v| finite(*v))),
    }
}

/// Checks the numbers of links and joints (non-finite or negative values would poison the
/// solver).
fn validate_numbers(robot: &Robot) -> Result<(), String> {
    for l in &robot.links {
        let i = &l.inertial;
        let m = [i.inertia.ixx, i.inertia.iyy, i.inertia.izz];
        let off = [i.inertia.ixy, i.inertia.ixz, i.inertia.iyz];
        if !(finite_pose(&i.origin)
            && finite(i.mass.value)
            && i.mass.value >= 0.0
            && m.iter().all(|v| finite(*v) && *v >= 0.0)
            && off.iter().all(|v| finite(*v)))
        {
            return Err(format!(
                "link `{}` has a negative or non-finite mass, inertia or inertial origin",
                l.name
            ));
        }
        for c in &l.collision {
            if !finite_pose(&c.origin) || !geometry_ok(&c.geometry) {
                return Err(format!(
                    "link `{}` has a collision shape with a negative or non-finite size or origin",
                    l.name
                ));
            }
        }
    }
    for j in &robot.joints {
        let d = j.dynamics.as_ref();
        let lim = [j.limit.lower, j.limit.upper];
        if !finite_pose(&j.origin)
            || j.axis.xyz.0.iter().any(|v| !finite(*v))
            || lim.iter().any(|v| v.is_nan())
            || d.is_some_and(|d| {
                !(finite(d.damping) && finite(d.friction) && d.damping >= 0.0 && d.friction >= 0.0)
            })
        {
            return Err(format!(
                "joint `{}` has a non-finite origin, axis or limit, or a negative or non-finite \
                 damping or friction",
                j.name
            ));
        }
    }
    Ok(())
}

fn joint_type_name(t: &JointType) -> &'static str {
    match t {
        JointType::Revolute => "revolute",
        JointType::Continuous => "continuous",
        JointType::Prismatic => "prismatic",
        JointType::Fixed => "fixed",
        JointType::Floating => "floating",
        JointType::Planar => "planar",
        JointType::Spherical => "spherical",
    }
}

/// Why a joint type is not modelled, and what to do instead.
fn unsupported_joint_hint(t: &JointType) -> &'static str {
    match t {
        JointType::Floating => {
            "; for a free-moving root use Base::Floating (custom_urdf --floating) and drop the \
             floating joint to the world"
        }
        JointType::Planar => "; model it as two prismatic joints and a revolute one",
        _ => "",
    }
}

/// Checks the robot and the options against each other and resolves the collision meshes;
/// every problem is a [`PhysicsError::Model`] naming the file.
pub(crate) fn validate(
    src: &Source,
    opts: &RapierOptions,
) -> PhysicsResult<HashMap<String, PathBuf>> {
    let label = src.label.as_str();
    let robot = &src.robot;
    let err = |m: String| model_error(label, m);
    if !(opts.timestep.is_finite() && opts.timestep > 0.0) {
        return Err(err(format!(
            "timestep must be positive, got {}",
            opts.timestep
        )));
    }
    if opts.solver_iterations == 0 {
        return Err(err("solver_iterations must be at least 1".into()));
    }
    if opts.auto_height.is_some_and(|h| !h.is_finite()) {
        return Err(err("options.auto_height must be finite".into()));
    }
    if robot.links.is_empty() {
        return Err(err("the robot has no link".into()));
    }
    validate_numbers(robot).map_err(err)?;
    let mut links = HashSet::new();
    for l in &robot.links {
        if !links.insert(l.name.as_str()) {
            return Err(err(format!("link `{}` is defined twice", l.name)));
        }
    }
    let mut joints = HashSet::new();
    let mut has_parent = HashSet::new();
    for j in &robot.joints {
        if !joints.insert(j.name.as_str()) {
            return Err(err(format!("joint `{}` is defined twice", j.name)));
        }
        for (role, link) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains(link.as_str()) {
                return Err(err(format!(
                    "joint `{}` names {role} link `{link}`, which the file does not define",
                    j.name
                )));
            }
        }
        if j.parent.link == j.child.link {
            return Err(err(format!(
                "joint `{}` connects link `{}` to itself",
                j.name, j.child.link
            )));
        }
        if !has_parent.insert(j.child.link.as_str()) {
            return Err(err(format!(
                "link `{}` is the child of more than one joint (kinematic loops are not supported)",
                j.child.link
            )));
        }
        if movable(&j.joint_type).is_none() && j.joint_type != JointType::Fixed {
            return Err(err(format!(
                "joint `{}` has type {}, which the rapier backend cannot model \
                 (supported: fixed, revolute, continuous, prismatic, spherical){}",
                j.name,
                joint_type_name(&j.joint_type),
                unsupported_joint_hint(&j.joint_type)
            )));
        }
        if matches!(
            j.joint_type,
            JointType::Revolute | JointType::Continuous | JointType::Prismatic
        ) {
            let a = j.axis.xyz.0;
            let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            if !(n.is_finite() && n > 1e-9) {
                return Err(err(format!(
                    "joint `{}` has a zero or invalid axis",
                    j.name
                )));
            }
        }
        if matches!(j.joint_type, JointType::Revolute | JointType::Prismatic)
            && j.limit.lower > j.limit.upper
        {
            return Err(err(format!(
                "joint `{}` has limit lower {} > upper {}",
                j.name, j.limit.lower, j.limit.upper
            )));
        }
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !has_parent.contains(n))
        .collect();
    if roots.len() != 1 {
        return Err(err(format!(
            "the robot must be one tree with one root link, found {} roots: {:?}",
            roots.len(),
            roots
        )));
    }
    validate_mimics(robot).map_err(err)?;

    // Collision meshes (visual shapes are not simulated, so their files are not needed).
    let packages = PackageSearch::new(&opts.package_paths, src.urdf_dir.clone());
    let mut mesh_paths = HashMap::new();
    for l in &robot.links {
        for c in &l.collision {
            if let Geometry::Mesh { filename, .. } = &c.geometry {
                let p = mesh::resolve(filename, &src.mesh_dir, &packages)
                    .and_then(|p| mesh::mesh_format(&p).map(|_| p))
                    .map_err(|e| err(format!("link `{}`: {e}", l.name)))?;
                mesh_paths.insert(filename.clone(), p);
            }
        }
    }

    let movable_joints: HashMap<&str, &urdf_rs::Joint> = robot
        .joints
        .iter()
        .filter(|j| movable(&j.joint_type).is_some())
        .map(|j| (j.name.as_str(), j))
        .collect();
    let known = || {
        let mut v: Vec<&str> = movable_joints.keys().copied().collect();
        v.sort_unstable();
        v.join(", ")
    };
    if let Some(acts) = &opts.actuators {
        for a in acts {
            let Some(j) = movable_joints.get(a.joint.as_str()) else {
                return Err(err(format!(
                    "actuated joint `{}` is not a movable joint of the robot (movable joints: {})",
                    a.joint,
                    known()
                )));
            };
            if j.joint_type == JointType::Spherical {
                return Err(err(format!(
                    "actuated joint `{}` is spherical: ball joints are passive here (actuate \
                     revolute, continuous or prismatic joints)",
                    a.joint
                )));
            }
            if let Some(m) = &j.mimic {
                return Err(err(format!(
                    "actuated joint `{}` mimics `{}`: actuate the leader instead",
                    a.joint, m.joint
                )));
            }
            if !(a.gear.is_finite() && a.ctrl_range.iter().all(|v| v.is_finite()))
                || a.ctrl_range[0] > a.ctrl_range[1]
            {
                return Err(err(format!(
                    "actuator on `{}` has an invalid gear or control range",
                    a.joint
                )));
            }
        }
    }
    for (what, names) in [
        (
            "initial_joints",
            opts.initial_joints.keys().collect::<Vec<_>>(),
        ),
        ("joints", opts.joints.keys().collect::<Vec<_>>()),
    ] {
        for n in names {
            let Some(j) = movable_joints.get(n.as_str()) else {
                return Err(err(format!(
                    "options.{what} names joint `{n}`, which is not a movable joint of the robot \
                     (movable joints: {})",
                    known()
                )));
            };
            if what == "initial_joints" && j.joint_type == JointType::Spherical {
                return Err(err(format!(
                    "options.initial_joints names spherical joint `{n}`, which has no single \
                     coordinate (set its orientation with set_state)"
                )));
            }
        }
    }
    if opts.initial_joints.values().any(|v| !v.is_finite()) {
        return Err(err("options.initial_joints has a non-finite value".into()));
    }
    let q = opts.base_pose.orientation;
    let qn = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !(qn.is_finite() && qn > 1e-9) || opts.base_pose.position.iter().any(|v| !v.is_finite()) {
        return Err(err(
            "options.base_pose has a zero or non-finite orientation or position".into(),
        ));
    }
    Ok(mesh_paths)
}

/// Mimic joints: the leader exists and is a one-coordinate joint, and no chain of mimics loops.
fn validate_mimics(robot: &Robot) -> Result<(), String> {
    let by_name: HashMap<&str, &urdf_rs::Joint> =
        robot.joints.iter().map(|j| (j.name.as_str(), j)).collect();
    let scalar = |j: &urdf_rs::Joint| {
        matches!(
            j.joint_type,
            JointType::Revolute | JointType::Continuous | JointType::Prismatic
        )
    };
    for j in &robot.joints {
        let Some(m) = &j.mimic else { continue };
        if !scalar(j) {
            return Err(format!(
                "joint `{}` ({}) mimics `{}`: only revolute, continuous and prismatic joints \
                 can mimic",
                j.name,
                joint_type_name(&j.joint_type),
                m.joint
            ));
        }
        let multiplier = m.multiplier.unwrap_or(1.0);
        let offset = m.offset.unwrap_or(0.0);
        if !(finite(multiplier) && finite(offset)) {
            return Err(format!(
                "joint `{}` mimics `{}` with a non-finite multiplier or offset",
                j.name, m.joint
            ));
        }
        let mut seen = HashSet::from([j.name.as_str()]);
        let mut leader = m.joint.as_str();
        loop {
            let Some(l) = by_name.get(leader) else {
                return Err(format!(
                    "joint `{}` mimics `{leader}`, which the file does not define",
                    j.name
                ));
            };
            if !scalar(l) {
                return Err(format!(
                    "joint `{}` mimics `{leader}`, a {} joint: the leader must be revolute, \
                     continuous or prismatic",
                    j.name,
                    joint_type_name(&l.joint_type)
                ));
            }
            if !seen.insert(leader) {
                return Err(format!(
                    "mimic joints loop: `{}` follows itself through `{leader}`",
                    j.name
                ));
            }
            match &l.mimic {
                Some(next) => leader = next.joint.as_str(),
                None => break,
            }
        }
    }
    Ok(())
}

static BUILDS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

fn urdf_joint_names(robot: &Robot) -> Vec<(String, JointKind)> {
    robot
        .joints
        .iter()
        .filter_map(|j| movable(&j.joint_type).map(|k| (j.name.clone(), k)))
        .collect()
}

/// Builds the multibody for `robot` (the nominal or a scaled copy of `src.robot`).
pub(crate) fn build(src: &Source, robot: &Robot, opts: &RapierOptions) -> PhysicsResult<Model> {
    let label = src.label.as_str();
    let err = |m: String| model_error(label, m);
    let floating = opts.base == Base::Floating;
    let base_pose = Pose::from_parts(
        Vector::new(
            opts.base_pose.position[0] as Real,
            opts.base_pose.position[1] as Real,
            opts.base_pose.position[2] as Real,
        ),
        to_quat(opts.base_pose.orientation),
    );
    let blueprint = ColliderBuilder::default()
        .density(0.0)
        .friction(opts.friction as Real)
        .friction_combine_rule(CoefficientCombineRule::Max);
    let loader = UrdfLoaderOptions {
        create_colliders_from_collision_shapes: true,
        create_colliders_from_visual_shapes: false,
        apply_imported_mass_props: true,
        enable_joint_collisions: opts.parent_child_collisions,
        make_roots_fixed: !floating,
        shift: base_pose,
        collider_blueprint: blueprint.clone(),
        rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
        ..UrdfLoaderOptions::default()
    };
    // What rapier3d-urdf sees: meshes become empty placeholders (it skips zero boxes, and the
    // link keeps its shape so it is not merged away) because we attach them ourselves with a
    // shape per link and resolved paths; spherical joints get the X axis so that their joint
    // rotation is the URDF child frame's rotation.
    let mut prepared = robot.clone();
    for l in &mut prepared.links {
        for c in &mut l.collision {
            if matches!(c.geometry, Geometry::Mesh { .. }) {
                c.geometry = Geometry::Box {
                    size: urdf_rs::Vec3([0.0; 3]),
                };
            }
        }
    }
    for j in &mut prepared.joints {
        if j.joint_type == JointType::Spherical {
            j.axis.xyz = urdf_rs::Vec3([1.0, 0.0, 0.0]);
        }
    }
    let urdf = UrdfRobot::from_robot(&prepared, loader, &src.mesh_dir);
    // The loader silently skips shapes it cannot build: refuse instead.
    for link in &urdf.links {
        let l = &robot.links[link.urdf_link_index];
        let primitives = l
            .collision
            .iter()
            .filter(|c| !matches!(c.geometry, Geometry::Mesh { .. }))
            .count();
        if primitives > link.colliders.len() {
            return Err(err(format!(
                "link `{}`: {} collision shape(s) could not be loaded",
                l.name,
                primitives - link.colliders.len()
            )));
        }
    }
    let urdf_link_of: Vec<usize> = urdf.links.iter().map(|l| l.urdf_link_index).collect();
    // Which rapier link / joint came from which URDF link / joint.
    let link_names: Vec<String> = urdf
        .links
        .iter()
        .map(|l| robot.links[l.urdf_link_index].name.clone())
        .collect();
    let joint_sources: Vec<usize> = urdf
        .joints
        .iter()
        .map(|j| j.source_urdf_joint_index())
        .collect();

    let mut bodies = RigidBodySet::new();
    let mut colliders = ColliderSet::new();
    let mut multibody_joints = MultibodyJointSet::new();
    let mb_opts = if opts.self_collisions {
        UrdfMultibodyOptions::empty()
    } else {
        UrdfMultibodyOptions::DISABLE_SELF_CONTACTS
    };
    let handles = urdf.insert_using_multibody_joints(
        &mut bodies,
        &mut colliders,
        &mut multibody_joints,
        mb_opts,
    );
    let link_bodies: Vec<RigidBodyHandle> = handles.links.iter().map(|l| l.body).collect();
    let still = still_links(robot, floating);
    for (k, &ui) in urdf_link_of.iter().enumerate() {
        let l = &robot.links[ui];
        for c in &l.collision {
            let Geometry::Mesh { filename, scale } = &c.geometry else {
                continue;
            };
            let path = src
                .mesh_paths
                .get(filename)
                .ok_or_else(|| err(format!("internal: mesh `{filename}` was not resolved")))?;
            let (shape, local) = src
                .meshes
                .shape(
                    path,
                    scale.map(|s| s.0).unwrap_or([1.0; 3]),
                    opts.mesh_shapes,
                    !still.contains(l.name.as_str()),
                )
                .map_err(|e| err(format!("link `{}`: {e}", l.name)))?;
            let mut collider = blueprint.clone().position(pose_of(&c.origin) * local);
            collider.shape = shape;
            colliders.insert_with_parent(collider, link_bodies[k], &mut bodies);
        }
    }
    // Rapier computes mass properties lazily at the first step; the start pose and the
    // velocities of `set_state` need them now.
    for h in &link_bodies {
        if let Some(rb) = bodies.get_mut(*h) {
            rb.recompute_mass_properties_from_colliders(&colliders);
        }
    }

    if let Some(floor) = opts.floor {
        let ground = bodies.insert(RigidBodyBuilder::fixed().translation(Vector::new(
            0.0,
            0.0,
            (floor.height - 0.5) as Real,
        )));
        colliders.insert_with_parent(
            ColliderBuilder::cuboid(500.0, 500.0, 0.5)
                .friction(floor.friction as Real)
                .friction_combine_rule(CoefficientCombineRule::Max),
            ground,
            &mut bodies,
        );
    }

    // The root: the link that is nobody's child.
    let children: HashSet<&str> = robot.joints.iter().map(|j| j.child.link.as_str()).collect();
    let root_pos = link_names
        .iter()
        .position(|n| !children.contains(n.as_str()))
        .ok_or_else(|| err("no root link after loading".into()))?;
    let root_handle = handles.links[root_pos].body;
    let mb_link = *multibody_joints
        .rigid_body_link(root_handle)
        .ok_or_else(|| {
            err(
                "the robot has no movable or fixed joint: the rapier backend simulates \
             articulated robots, not single free bodies"
                    .into(),
            )
        })?;
    let multibody = mb_link.multibody;
    {
        let mb = multibody_joints
            .get_multibody_mut(multibody)
            .ok_or_else(|| err("internal: multibody missing".into()))?;
        // Settle the root joint type (free or fixed) so degree-of-freedom indices are final.
        mb.forward_kinematics(&bodies, true);
    }
    let mut body_map = HashMap::new();
    for (name, h) in link_names.iter().zip(&link_bodies) {
        let link = multibody_joints
            .rigid_body_link(*h)
            .filter(|l| l.multibody == multibody)
            .map(|l| l.id)
            .ok_or_else(|| {
                err(format!(
                    "link `{name}` is not connected to the root `{}`",
                    link_names[root_pos]
                ))
            })?;
        body_map.insert(name.clone(), BodySlot { handle: *h, link });
    }

    // Movable joints in URDF order.
    let names = urdf_joint_names(robot);
    let mut joints = Vec::with_capacity(names.len());
    let mb = multibody_joints
        .get_multibody(multibody)
        .ok_or_else(|| err("internal: multibody missing".into()))?;
    for (name, kind) in &names {
        let ji = robot
            .joints
            .iter()
            .position(|j| &j.name == name)
            .ok_or_else(|| err(format!("internal: joint `{name}` lost")))?;
        let k = joint_sources
            .iter()
            .position(|s| *s == ji)
            .ok_or_else(|| err(format!("joint `{name}` was dropped by the loader")))?;
        let jh = &handles.joints[k];
        let link_id = multibody_joints
            .rigid_body_link(jh.link2)
            .map(|l| l.id)
            .ok_or_else(|| err(format!("joint `{name}` is not in the multibody")))?;
        let link = mb
            .link(link_id)
            .ok_or_else(|| err(format!("internal: link of `{name}` missing")))?;
        let data = &link.joint.data;
        let bits = data.locked_axes.bits();
        let axis = (0..6)
            .find(|i| bits & (1 << i) == 0)
            .ok_or_else(|| err(format!("joint `{name}` has no free axis")))?;
        let unit = match axis % 3 {
            0 => Vector::X,
            1 => Vector::Y,
            _ => Vector::Z,
        };
        debug_assert!(*kind != JointKind::Ball || axis == 3);
        let uj = &robot.joints[ji];
        let extras = opts.joints.get(name);
        let damping = extras
            .and_then(|e| e.damping)
            .or(uj.dynamics.as_ref().map(|d| d.damping))
            .unwrap_or(0.0);
        joints.push(JointSlot {
            name: name.clone(),
            kind: *kind,
            link: link_id,
            dof: link.assembly_id(),
            axis,
            child: jh.link2,
            parent: jh.link1,
            axis_in_child: data.local_frame2.rotation * unit,
            anchor_in_child: data.local_frame2.translation,
            damping,
        });
    }
    let joint_index: HashMap<String, usize> = joints
        .iter()
        .enumerate()
        .map(|(i, j)| (j.name.clone(), i))
        .collect();

    let mimics: Vec<MimicSlot> = robot
        .joints
        .iter()
        .filter_map(|u| {
            let m = u.mimic.as_ref()?;
            Some(MimicSlot {
                follower: *joint_index.get(&u.name)?,
                leader: *joint_index.get(&m.joint)?,
                multiplier: m.multiplier.unwrap_or(1.0),
                offset: m.offset.unwrap_or(0.0),
            })
        })
        .collect();

    // Passive joint properties: rapier puts a default damping of 0.1 on angular degrees of
    // freedom (including the free root's); MuJoCo's models have none, so start from zero.
    {
        let mb = multibody_joints
            .get_multibody_mut(multibody)
            .ok_or_else(|| err("internal: multibody missing".into()))?;
        mb.damping_mut().fill(0.0);
        mb.armature_mut().fill(0.0);
        mb.frictions_mut().fill(0.0);
        for j in &joints {
            let uj = robot.joints.iter().find(|u| u.name == j.name);
            let extras = opts.joints.get(&j.name).cloned().unwrap_or_default();
            let friction = extras
                .friction
                .or(uj.and_then(|u| u.dynamics.as_ref()).map(|d| d.friction))
                .unwrap_or(0.0);
            let armature = extras.armature.unwrap_or(opts.default_armature);
            for d in j.dof..j.dof + j.kind.nv() {
                mb.damping_mut()[d] = j.damping as Real;
                mb.frictions_mut()[d] = friction as Real;
                mb.armature_mut()[d] = armature as Real;
            }
            if let Some(k) = extras.stiffness
                && j.kind != JointKind::Ball
            {
                let rest = extras.spring_ref.unwrap_or(0.0);
                if let Some(link) = mb.link_mut(j.link) {
                    link.joint.set_spring(j.axis, k as Real, rest as Real);
                }
            }
        }
        for m in &mimics {
            let j = &joints[m.follower];
            if let Some(link) = mb.link_mut(j.link) {
                link.joint.data.set_motor(
                    joint_axis(j.axis),
                    0.0,
                    0.0,
                    MIMIC_STIFFNESS,
                    MIMIC_DAMPING,
                );
            }
        }
        // Start pose: move the joints from q = 0 (where the loader leaves them); followers
        // start where their leaders put them.
        let mut q: Vec<f64> = joints
            .iter()
            .map(|j| opts.initial_joints.get(&j.name).copied().unwrap_or(0.0))
            .collect();
        for _ in 0..mimics.len() {
            for m in &mimics {
                q[m.follower] = m.multiplier * q[m.leader] + m.offset;
            }
        }
        let mut disp = vec![Real::default(); mb.ndofs()];
        for (j, q) in joints.iter().zip(&q) {
            if j.kind != JointKind::Ball {
                disp[j.dof] = *q as Real;
            }
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&bodies, false);
        mb.update_rigid_bodies(&mut bodies, true);
    }
    let lifted = if let (true, Some(clearance), Some(floor)) =
        (floating, opts.auto_height, opts.floor)
        && let Some(low) = lowest_point(&bodies, &colliders, &link_bodies, None)
    {
        // The whole robot moves up (or down) so its lowest point clears the floor.
        let dz = floor.height + clearance - low;
        let root_body = handles.links[root_pos].body;
        let mut pose = *bodies[root_body].position();
        pose.translation.z += dz as Real;
        bodies[root_body].set_position(pose, false);
        let mb = multibody_joints
            .get_multibody_mut(multibody)
            .ok_or_else(|| err("internal: multibody missing".into()))?;
        mb.forward_kinematics(&bodies, true);
        mb.update_rigid_bodies(&mut bodies, true);
        true
    } else {
        false
    };
    let legged = looks_legged(robot);
    let (start_hint, start_suspect) = start_hint(
        opts,
        legged,
        lifted,
        opts.floor.and_then(|f| {
            let moving: Vec<RigidBodyHandle> = link_bodies
                .iter()
                .zip(&urdf_link_of)
                .filter(|(_, ui)| floating || !still.contains(robot.links[**ui].name.as_str()))
                .map(|(h, _)| *h)
                .collect();
            lowest_point(&bodies, &colliders, &moving, None).map(|low| f.height - low)
        }),
    );

    let actuators: Vec<ActuatorSlot> = match &opts.actuators {
        Some(list) => list
            .iter()
            .map(|a| ActuatorSlot {
                joint: joint_index[&a.joint],
                gear: a.gear,
                range: a.ctrl_range,
            })
            .collect(),
        None => joints
            .iter()
            .enumerate()
            .filter(|(i, j)| j.kind != JointKind::Ball && !mimics.iter().any(|m| m.follower == *i))
            .map(|(i, j)| {
                let effort = robot
                    .joints
                    .iter()
                    .find(|u| u.name == j.name)
                    .map(|u| u.limit.effort)
                    .unwrap_or(0.0);
                ActuatorSlot {
                    joint: i,
                    gear: if effort > 0.0 { effort } else { 1.0 },
                    range: [-1.0, 1.0],
                }
            })
            .collect(),
    };

    let template = World {
        bodies,
        colliders,
        islands: IslandManager::new(),
        broad_phase: BroadPhaseBvh::new(),
        narrow_phase: NarrowPhase::new(),
        impulse_joints: ImpulseJointSet::new(),
        multibody_joints,
        soft_bodies: SoftBodySet::new(),
        time: 0.0,
        ctrl: vec![0.0; actuators.len()],
    };
    let root = body_map[&link_names[root_pos]];
    let mut model = Model {
        template,
        multibody,
        root,
        floating,
        joints,
        joint_index,
        actuators,
        bodies: body_map,
        link_bodies,
        qpos0: Vec::new(),
        mimics,
        start_hint,
        start_suspect,
        legged,
        build_id: BUILDS.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
    };
    model.qpos0 = read_qpos(&model, &model.template);
    Ok(model)
}

/// Stiffness and damping of the implicit motor that makes a mimic joint follow its leader
/// (acceleration-based: independent of the link's inertia; critically damped at 1000 rad/s).
const MIMIC_STIFFNESS: Real = 1.0e6;
const MIMIC_DAMPING: Real = 2.0e3;

fn joint_axis(i: usize) -> JointAxis {
    match i {
        0 => JointAxis::LinX,
        1 => JointAxis::LinY,
        2 => JointAxis::LinZ,
        3 => JointAxis::AngX,
        4 => JointAxis::AngY,
        _ => JointAxis::AngZ,
    }
}

/// Points the mimic motors at `multiplier × leader + offset` (and the leader's velocity
/// scaled), for the next substep.
pub(crate) fn update_mimics(model: &Model, world: &mut World) {
    if model.mimics.is_empty() {
        return;
    }
    let mb = world.multibody_mut(model.multibody);
    for m in &model.mimics {
        let (l, f) = (&model.joints[m.leader], &model.joints[m.follower]);
        let q = mb
            .link(l.link)
            .map(|k| k.joint.coords()[l.axis])
            .unwrap_or(0.0);
        let v = mb.generalized_velocity()[l.dof];
        let (k, c) = (m.multiplier as Real, m.offset as Real);
        if let Some(link) = mb.link_mut(f.link) {
            link.joint.data.set_motor(
                joint_axis(f.axis),
                k * q + c,
                k * v,
                MIMIC_STIFFNESS,
                MIMIC_DAMPING,
            );
        }
    }
}

/// Links that never move: with a fixed base, the root and what is welded to it by fixed joints.
fn still_links(robot: &Robot, floating: bool) -> HashSet<&str> {
    let mut still = HashSet::new();
    if floating {
        return still;
    }
    let children: HashSet<&str> = robot.joints.iter().map(|j| j.child.link.as_str()).collect();
    still.extend(
        robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !children.contains(n)),
    );
    loop {
        let before = still.len();
        for j in &robot.joints {
            if j.joint_type == JointType::Fixed && still.contains(j.parent.link.as_str()) {
                still.insert(j.child.link.as_str());
            }
        }
        if still.len() == before {
            return still;
        }
    }
}

/// A robot "looks legged" when at least two limbs of two or more movable joints in a row hang
/// off its root (quadrupeds, humanoids, hexapods; also two-armed torsos).
pub(crate) fn looks_legged(robot: &Robot) -> bool {
    let root_group = still_links(robot, false);
    let mut by_parent: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    for j in &robot.joints {
        by_parent.entry(j.parent.link.as_str()).or_default().push(j);
    }
    // Longest chain of movable joints below `link` (the tree is checked acyclic before).
    fn depth<'a>(
        link: &'a str,
        by_parent: &HashMap<&'a str, Vec<&'a urdf_rs::Joint>>,
        guard: usize,
    ) -> usize {
        if guard == 0 {
            return 0;
        }
        by_parent
            .get(link)
            .map(|js| {
                js.iter()
                    .map(|j| {
                        usize::from(j.joint_type != JointType::Fixed)
                            + depth(j.child.link.as_str(), by_parent, guard - 1)
                    })
                    .max()
                    .unwrap_or(0)
            })
            .unwrap_or(0)
    }
    let limbs = robot
        .joints
        .iter()
        .filter(|j| root_group.contains(j.parent.link.as_str()) && j.joint_type != JointType::Fixed)
        .filter(|j| 1 + depth(j.child.link.as_str(), &by_parent, robot.joints.len()) >= 2)
        .count();
    limbs >= 2
}

/// The lowest world height of the colliders on `bodies` (`except` one body), or `None` if they
/// have none.
pub(crate) fn lowest_point(
    bodies: &RigidBodySet,
    colliders: &ColliderSet,
    on: &[RigidBodyHandle],
    except: Option<RigidBodyHandle>,
) -> Option<f64> {
    let on: HashSet<RigidBodyHandle> = on.iter().copied().filter(|h| Some(*h) != except).collect();
    colliders
        .iter()
        .filter_map(|(_, c)| {
            let parent = c.parent().filter(|p| on.contains(p))?;
            let pose = bodies.get(parent)?.position() * c.position_wrt_parent()?;
            Some(f64::from(c.shape().compute_aabb(&pose).mins.z))
        })
        .reduce(f64::min)
}

/// What to try when the robot diverges, given how it starts (`inside`: how deep its lowest
/// moving point starts below the floor), and whether the start itself is suspect.
fn start_hint(
    opts: &RapierOptions,
    legged: bool,
    lifted: bool,
    inside: Option<f64>,
) -> (String, bool) {
    let mut tips = Vec::new();
    let floating = opts.base == Base::Floating;
    if !floating && legged {
        tips.push(
            "the base is fixed to the world but the robot looks legged: try a floating base \
             (Base::Floating, custom_urdf --floating)"
                .to_string(),
        );
    }
    if let Some(d) = inside.filter(|d| *d > 1e-3) {
        tips.push(if floating {
            format!(
                "the robot starts {d:.3} m inside the floor: start higher (base_pose, \
                 custom_urdf --height) or let the height be automatic (auto_height)"
            )
        } else {
            format!(
                "moving links start {d:.3} m inside the floor: lift the base (base_pose, \
                 custom_urdf --height) or float it"
            )
        });
    }
    if floating && !lifted && opts.floor.is_some() && inside.is_none_or(|d| d <= 1e-3) {
        tips.push("check the start height (base_pose, custom_urdf --height)".to_string());
    }
    if opts.self_collisions {
        tips.push(
            "self-collisions are on and links that overlap at the start push each other apart: \
             try self_collisions = false"
                .to_string(),
        );
    }
    let suspect = !tips.is_empty();
    tips.push("a smaller timestep or more solver_iterations".to_string());
    (format!("try: {}", tips.join("; ")), suspect)
}

/// Generalised positions of `world` in the model's layout.
pub(crate) fn read_qpos(model: &Model, world: &World) -> Vec<f64> {
    let mb = world.multibody(model.multibody);
    let mut q = Vec::with_capacity(model.dims().0);
    if model.floating {
        let pose = world.bodies[model.root.handle].position();
        let t = pose.translation;
        q.extend([f64::from(t.x), f64::from(t.y), f64::from(t.z)]);
        q.extend(quat_wxyz(pose.rotation));
    }
    for j in &model.joints {
        let Some(link) = mb.link(j.link) else {
            q.extend(std::iter::repeat_n(0.0, j.kind.nq()));
            continue;
        };
        match j.kind {
            JointKind::Ball => q.extend(quat_wxyz(link.joint.joint_rot())),
            _ => q.push(f64::from(link.joint.coords()[j.axis])),
        }
    }
    q
}

/// Generalised velocities of `world` in the model's layout (see [`crate::Base::Floating`]; a
/// ball joint's three are the child's angular velocity relative to its parent, in the child's
/// joint frame, as MuJoCo's).
pub(crate) fn read_qvel(model: &Model, world: &World) -> Vec<f64> {
    let mb = world.multibody(model.multibody);
    let v = mb.generalized_velocity();
    let mut out = Vec::with_capacity(model.dims().1);
    if model.floating {
        let rb = &world.bodies[model.root.handle];
        let pose = rb.position();
        let v_com = Vector::new(v[0], v[1], v[2]);
        let w = Vector::new(v[3], v[4], v[5]);
        let v_origin = v_com + w.cross(pose.translation - rb.center_of_mass());
        let w_body = pose.rotation.inverse() * w;
        out.extend([v_origin.x, v_origin.y, v_origin.z].map(f64::from));
        out.extend([w_body.x, w_body.y, w_body.z].map(f64::from));
    }
    for j in &model.joints {
        match j.kind {
            JointKind::Ball => {
                // Rapier's three are in the parent's joint frame.
                let rot = mb
                    .link(j.link)
                    .map(|l| l.joint.joint_rot())
                    .unwrap_or(Rotation::IDENTITY);
                let w = rot.inverse() * Vector::new(v[j.dof], v[j.dof + 1], v[j.dof + 2]);
                out.extend([w.x, w.y, w.z].map(f64::from));
            }
            _ => out.push(f64::from(v[j.dof])),
        }
    }
    out
}

//! Parsing and validating a URDF, and building the Rapier multibody from it.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use mac_rl::physics::{PhysicsError, PhysicsResult};
use rapier3d::prelude::*;
use rapier3d_urdf::urdf_rs::{self, Geometry, JointType, Robot};
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};

use crate::geom::{quat_wxyz, to_quat};
use crate::options::{Base, RapierOptions};

/// The URDF as parsed, with where it came from (for error messages and mesh lookup).
#[derive(Debug, Clone)]
pub(crate) struct Source {
    /// The file path, or `<string>`.
    pub label: String,
    /// The parsed robot (nominal, unscaled).
    pub robot: Robot,
    /// Directory meshes are resolved against.
    pub mesh_dir: PathBuf,
    /// Hash of the URDF text.
    pub text_hash: u64,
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
    pub fn parse(text: &str, label: &str, mesh_dir: PathBuf) -> PhysicsResult<Self> {
        let robot = urdf_rs::read_from_string(text)
            .map_err(|e| model_error(label, format!("malformed URDF: {e}")))?;
        Ok(Self {
            label: label.to_string(),
            robot,
            mesh_dir,
            text_hash: fnv(text.as_bytes(), 0),
        })
    }

    /// Reads and parses a URDF file.
    pub fn read(path: &Path, mesh_dir: Option<PathBuf>) -> PhysicsResult<Self> {
        let label = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| model_error(&label, format!("cannot read the file: {e}")))?;
        let dir = mesh_dir.unwrap_or_else(|| {
            path.parent()
                .map(Path::to_path_buf)
                .unwrap_or_else(|| PathBuf::from("."))
        });
        Self::parse(&text, &label, dir)
    }
}

/// Kind of a movable joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum JointKind {
    /// One rotational degree of freedom (revolute or continuous).
    Revolute,
    /// One translational degree of freedom.
    Prismatic,
}

/// A movable URDF joint as it lives in the multibody.
#[derive(Debug, Clone)]
pub(crate) struct JointSlot {
    pub name: String,
    pub kind: JointKind,
    /// Multibody link id of the child body.
    pub link: usize,
    /// Index of the joint's degree of freedom in the multibody's generalised velocity.
    pub dof: usize,
    /// Spatial axis index (0..3 linear, 3..6 angular) of the free degree of freedom.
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
    /// Unique id of this build, so snapshots of another build are refused.
    pub build_id: u64,
}

fn movable(t: &JointType) -> Option<JointKind> {
    match t {
        JointType::Revolute | JointType::Continuous => Some(JointKind::Revolute),
        JointType::Prismatic => Some(JointKind::Prismatic),
        _ => None,
    }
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

/// Resolves a mesh reference against `mesh_dir` (accepting `file://` prefixes).
pub(crate) fn mesh_path(mesh_dir: &Path, filename: &str) -> PathBuf {
    let f = filename.strip_prefix("file://").unwrap_or(filename);
    let p = Path::new(f);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        mesh_dir.join(p)
    }
}

fn mesh_feature_enabled(ext: &str) -> bool {
    match ext {
        "stl" => cfg!(feature = "stl"),
        "obj" => cfg!(feature = "wavefront"),
        "dae" => cfg!(feature = "collada"),
        _ => false,
    }
}

/// Checks the robot and the options against each other; every problem is a
/// [`PhysicsError::Model`] naming the file.
pub(crate) fn validate(src: &Source, opts: &RapierOptions) -> PhysicsResult<()> {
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
    if robot.links.is_empty() {
        return Err(err("the robot has no link".into()));
    }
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
        if !has_parent.insert(j.child.link.as_str()) {
            return Err(err(format!(
                "link `{}` is the child of more than one joint (kinematic loops are not supported)",
                j.child.link
            )));
        }
        if movable(&j.joint_type).is_none() && j.joint_type != JointType::Fixed {
            return Err(err(format!(
                "joint `{}` has type {}, which the rapier backend cannot model \
                 (supported: fixed, revolute, continuous, prismatic)",
                j.name,
                joint_type_name(&j.joint_type)
            )));
        }
        if let Some(m) = &j.mimic {
            return Err(err(format!(
                "joint `{}` mimics `{}`; mimic joints are not supported",
                j.name, m.joint
            )));
        }
        if movable(&j.joint_type).is_some() {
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
            && (j.limit.lower.is_nan() || j.limit.upper.is_nan() || j.limit.lower > j.limit.upper)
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
    for l in &robot.links {
        let geoms = l
            .collision
            .iter()
            .map(|c| &c.geometry)
            .chain(l.visual.iter().map(|v| &v.geometry));
        for g in geoms {
            if let Geometry::Mesh { filename, .. } = g {
                let p = mesh_path(&src.mesh_dir, filename);
                if filename.starts_with("package://") {
                    return Err(err(format!(
                        "link `{}` references mesh `{filename}`: `package://` paths are not \
                         resolved; use a path relative to the mesh directory",
                        l.name
                    )));
                }
                if !p.is_file() {
                    return Err(err(format!(
                        "link `{}` references mesh `{filename}`, which does not exist at {}",
                        l.name,
                        p.display()
                    )));
                }
            }
        }
        for c in &l.collision {
            if let Geometry::Mesh { filename, .. } = &c.geometry {
                let ext = Path::new(filename)
                    .extension()
                    .and_then(|e| e.to_str())
                    .map(str::to_ascii_lowercase)
                    .unwrap_or_default();
                if !mesh_feature_enabled(&ext) {
                    return Err(err(format!(
                        "link `{}` has collision mesh `{filename}`: mesh format `.{ext}` is not \
                         enabled (build mac-rapier with feature `stl`, `wavefront` or `collada`)",
                        l.name
                    )));
                }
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
        let mut v: Vec<&str> = robot
            .joints
            .iter()
            .filter(|j| movable(&j.joint_type).is_some())
            .map(|j| j.name.as_str())
            .collect();
        v.sort_unstable();
        v.join(", ")
    };
    if let Some(acts) = &opts.actuators {
        for a in acts {
            if !movable_joints.contains_key(a.joint.as_str()) {
                return Err(err(format!(
                    "actuated joint `{}` is not a movable joint of the robot (movable joints: {})",
                    a.joint,
                    known()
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
            if !movable_joints.contains_key(n.as_str()) {
                return Err(err(format!(
                    "options.{what} names joint `{n}`, which is not a movable joint of the robot \
                     (movable joints: {})",
                    known()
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
    let loader = UrdfLoaderOptions {
        create_colliders_from_collision_shapes: true,
        create_colliders_from_visual_shapes: false,
        apply_imported_mass_props: true,
        enable_joint_collisions: false,
        make_roots_fixed: !floating,
        shift: base_pose,
        collider_blueprint: ColliderBuilder::default()
            .density(0.0)
            .friction(opts.friction as Real)
            .friction_combine_rule(CoefficientCombineRule::Max),
        rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
        ..UrdfLoaderOptions::default()
    };
    let urdf = UrdfRobot::from_robot(robot, loader, &src.mesh_dir);
    // The loader silently skips meshes it cannot read: refuse instead.
    for link in &urdf.links {
        let l = &robot.links[link.urdf_link_index];
        if l.collision.len() > link.colliders.len() {
            return Err(err(format!(
                "link `{}`: {} collision shape(s) could not be loaded",
                l.name,
                l.collision.len() - link.colliders.len()
            )));
        }
    }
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
            mb.damping_mut()[j.dof] = j.damping as Real;
            mb.frictions_mut()[j.dof] = friction as Real;
            mb.armature_mut()[j.dof] = extras.armature.unwrap_or(opts.default_armature) as Real;
            if let Some(k) = extras.stiffness {
                let rest = extras.spring_ref.unwrap_or(0.0);
                if let Some(link) = mb.link_mut(j.link) {
                    link.joint.set_spring(j.axis, k as Real, rest as Real);
                }
            }
        }
        // Start pose: move the joints from q = 0 (where the loader leaves them).
        let mut disp = vec![Real::default(); mb.ndofs()];
        for j in &joints {
            if let Some(q) = opts.initial_joints.get(&j.name) {
                disp[j.dof] = *q as Real;
            }
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&bodies, false);
        mb.update_rigid_bodies(&mut bodies, true);
    }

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
        build_id: BUILDS.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
    };
    model.qpos0 = read_qpos(&model, &model.template);
    Ok(model)
}

/// Generalised positions of `world` in the model's layout.
pub(crate) fn read_qpos(model: &Model, world: &World) -> Vec<f64> {
    let mb = world.multibody(model.multibody);
    let mut q = Vec::with_capacity(model.joints.len() + 7);
    if model.floating {
        let pose = world.bodies[model.root.handle].position();
        let t = pose.translation;
        q.extend([f64::from(t.x), f64::from(t.y), f64::from(t.z)]);
        q.extend(quat_wxyz(pose.rotation));
    }
    for j in &model.joints {
        let c = mb
            .link(j.link)
            .map(|l| l.joint.coords()[j.axis])
            .unwrap_or(0.0);
        q.push(f64::from(c));
    }
    q
}

/// Generalised velocities of `world` in the model's layout (see [`crate::Base::Floating`]).
pub(crate) fn read_qvel(model: &Model, world: &World) -> Vec<f64> {
    let mb = world.multibody(model.multibody);
    let v = mb.generalized_velocity();
    let mut out = Vec::with_capacity(model.joints.len() + 6);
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
        out.push(f64::from(v[j.dof]));
    }
    out
}

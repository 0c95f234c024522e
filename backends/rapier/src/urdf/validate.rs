//! Checking a parsed URDF and the options against each other before anything is built, and
//! resolving its collision meshes.

use std::collections::{HashMap, HashSet};
use std::path::PathBuf;

use mac_rl::physics::PhysicsResult;
use rapier3d_urdf::urdf_rs::{self, Geometry, JointType, Robot};

use super::{Source, model_error, movable};
use crate::mesh::{self, PackageSearch};
use crate::options::RapierOptions;

/// A number that stays finite as Rapier's `f32`.
pub(super) fn finite(v: f64) -> bool {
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

pub(super) fn joint_type_name(t: &JointType) -> &'static str {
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
/// every problem is a [`PhysicsError::Model`](mac_rl::physics::PhysicsError::Model) naming the
/// file.
pub(crate) fn validate(
    src: &Source,
    opts: &RapierOptions,
) -> PhysicsResult<HashMap<String, PathBuf>> {
    let err = |m: String| model_error(&src.label, m);
    validate_solver_options(opts).map_err(err)?;
    validate_tree(&src.robot).map_err(err)?;
    super::mimic::validate_mimics(&src.robot).map_err(err)?;
    let mesh_paths = resolve_meshes(src, opts).map_err(err)?;
    validate_joint_options(&src.robot, opts).map_err(err)?;
    let q = opts.base_pose.orientation;
    let qn = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !(qn.is_finite() && qn > 1e-9) || opts.base_pose.position.iter().any(|v| !v.is_finite()) {
        return Err(err(
            "options.base_pose has a zero or non-finite orientation or position".into(),
        ));
    }
    Ok(mesh_paths)
}

/// The timestep, solver iterations and automatic height.
fn validate_solver_options(opts: &RapierOptions) -> Result<(), String> {
    if !(opts.timestep.is_finite() && opts.timestep > 0.0) {
        return Err(format!("timestep must be positive, got {}", opts.timestep));
    }
    if opts.solver_iterations == 0 {
        return Err("solver_iterations must be at least 1".into());
    }
    if opts.max_hull_vertices.is_some_and(|n| n < 4) {
        return Err(format!(
            "max_hull_vertices {:?}: a hull with volume has at least 4 vertices (None keeps them all)",
            opts.max_hull_vertices
        ));
    }
    if opts.pgs_iterations == 0 {
        return Err("pgs_iterations must be at least 1".into());
    }
    if !(opts.default_armature.is_finite()
        && opts.default_armature >= 0.0
        && opts.default_damping.is_finite()
        && opts.default_damping >= 0.0)
    {
        return Err(
            "options.default_armature and default_damping must be finite and non-negative".into(),
        );
    }
    if opts.auto_height.is_some_and(|h| !h.is_finite()) {
        return Err("options.auto_height must be finite".into());
    }
    if !(opts.soft_ccd.is_finite() && opts.soft_ccd >= 0.0) {
        return Err(format!(
            "options.soft_ccd must be finite and non-negative (0 turns it off), got {}",
            opts.soft_ccd
        ));
    }
    Ok(())
}

/// Links and joints form one tree of supported joints with sane numbers.
fn validate_tree(robot: &Robot) -> Result<(), String> {
    if robot.links.is_empty() {
        return Err("the robot has no link".into());
    }
    validate_numbers(robot)?;
    let mut links = HashSet::new();
    for l in &robot.links {
        if !links.insert(l.name.as_str()) {
            return Err(format!("link `{}` is defined twice", l.name));
        }
    }
    let mut joints = HashSet::new();
    let mut has_parent = HashSet::new();
    for j in &robot.joints {
        if !joints.insert(j.name.as_str()) {
            return Err(format!("joint `{}` is defined twice", j.name));
        }
        for (role, link) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains(link.as_str()) {
                return Err(format!(
                    "joint `{}` names {role} link `{link}`, which the file does not define",
                    j.name
                ));
            }
        }
        if j.parent.link == j.child.link {
            return Err(format!(
                "joint `{}` connects link `{}` to itself",
                j.name, j.child.link
            ));
        }
        if !has_parent.insert(j.child.link.as_str()) {
            return Err(format!(
                "link `{}` is the child of more than one joint (kinematic loops are not supported)",
                j.child.link
            ));
        }
        if movable(&j.joint_type).is_none() && j.joint_type != JointType::Fixed {
            return Err(format!(
                "joint `{}` has type {}, which the rapier backend cannot model \
                 (supported: fixed, revolute, continuous, prismatic, spherical){}",
                j.name,
                joint_type_name(&j.joint_type),
                unsupported_joint_hint(&j.joint_type)
            ));
        }
        if matches!(
            j.joint_type,
            JointType::Revolute | JointType::Continuous | JointType::Prismatic
        ) {
            let a = j.axis.xyz.0;
            let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            if !(n.is_finite() && n > 1e-9) {
                return Err(format!("joint `{}` has a zero or invalid axis", j.name));
            }
        }
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !has_parent.contains(n))
        .collect();
    if roots.len() != 1 {
        return Err(format!(
            "the robot must be one tree with one root link, found {} roots: {:?}",
            roots.len(),
            roots
        ));
    }
    Ok(())
}

/// Resolves every collision mesh (visual shapes are not simulated, so their files are not
/// needed) and checks its format.
fn resolve_meshes(src: &Source, opts: &RapierOptions) -> Result<HashMap<String, PathBuf>, String> {
    let packages = PackageSearch::new(&opts.package_paths, src.urdf_dir.clone());
    let mut mesh_paths = HashMap::new();
    for l in &src.robot.links {
        for c in &l.collision {
            if let Geometry::Mesh { filename, .. } = &c.geometry {
                let p = mesh::resolve(filename, &src.mesh_dir, &packages)
                    .and_then(|p| mesh::mesh_format(&p).map(|_| p))
                    .map_err(|e| format!("link `{}`: {e}", l.name))?;
                mesh_paths.insert(filename.clone(), p);
            }
        }
    }
    Ok(mesh_paths)
}

/// Actuators, initial joint positions and joint extras name movable joints they can apply to.
fn validate_joint_options(robot: &Robot, opts: &RapierOptions) -> Result<(), String> {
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
                return Err(format!(
                    "actuated joint `{}` is not a movable joint of the robot (movable joints: {})",
                    a.joint,
                    known()
                ));
            };
            if j.joint_type == JointType::Spherical {
                return Err(format!(
                    "actuated joint `{}` is spherical: ball joints are passive here (actuate \
                     revolute, continuous or prismatic joints)",
                    a.joint
                ));
            }
            if let Some(m) = &j.mimic {
                return Err(format!(
                    "actuated joint `{}` mimics `{}`: actuate the leader instead",
                    a.joint, m.joint
                ));
            }
            if !(a.gear.is_finite() && a.ctrl_range.iter().all(|v| v.is_finite()))
                || a.ctrl_range[0] > a.ctrl_range[1]
            {
                return Err(format!(
                    "actuator on `{}` has an invalid gear or control range",
                    a.joint
                ));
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
                return Err(format!(
                    "options.{what} names joint `{n}`, which is not a movable joint of the robot \
                     (movable joints: {})",
                    known()
                ));
            };
            if what == "initial_joints" && j.joint_type == JointType::Spherical {
                return Err(format!(
                    "options.initial_joints names spherical joint `{n}`, which has no single \
                     coordinate (set its orientation with set_state)"
                ));
            }
        }
    }
    if opts.initial_joints.values().any(|v| !v.is_finite()) {
        return Err("options.initial_joints has a non-finite value".into());
    }
    Ok(())
}

/// How far (m) a collision mesh may sit from the visual drawn with the same mesh file before the
/// loader says so: a real offset between the two is millimetres, a typo (an angle written into
/// `xyz`) is metres.
pub(super) const DISPLACED_COLLISION: f64 = 0.25;

/// One note per link whose collision mesh is the file of one of its visuals, at the same
/// scale, placed more than [`DISPLACED_COLLISION`] away from the nearest such visual (the
/// orientations are not compared: Alex's typo left them different). The collision
/// is simulated as written; the note names the likely defect of the file (Alex's `leftNub`:
/// `xyz="0 1.57 0"` beside `rpy="0 1.57 0"` on its visual), since such a shape swings on a
/// lever the drawing does not show and hits the floor where nothing is seen.
pub(super) fn displaced_collision_notes(robot: &Robot) -> Vec<String> {
    let mesh_of = |g: &Geometry| match g {
        Geometry::Mesh { filename, scale } => Some((filename.clone(), scale.map(|s| s.0))),
        _ => None,
    };
    let mut notes = Vec::new();
    for link in &robot.links {
        for c in &link.collision {
            let Some(cm) = mesh_of(&c.geometry) else {
                continue;
            };
            let offsets = link.visual.iter().filter_map(|v| {
                let same = mesh_of(&v.geometry).is_some_and(|vm| vm == cm);
                let dist = (0..3)
                    .map(|i| (c.origin.xyz.0[i] - v.origin.xyz.0[i]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                same.then_some((dist, v))
            });
            let nearest = offsets.min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((dist, v)) = nearest.filter(|(d, _)| *d > DISPLACED_COLLISION) {
                let file = cm.0.rsplit('/').next().unwrap_or(&cm.0).to_string();
                notes.push(format!(
                    "link `{}`: its collision mesh {file} is the mesh of its visual placed \
                     {dist:.2} m away from it (collision xyz {:?}, visual xyz {:?}, visual rpy \
                     {:?}): likely a defect of the file; simulated as written",
                    link.name, c.origin.xyz.0, v.origin.xyz.0, v.origin.rpy.0
                ));
            }
        }
    }
    notes
}

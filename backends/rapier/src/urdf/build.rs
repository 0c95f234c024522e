//! Building the Rapier multibody of a validated URDF: `rapier3d-urdf` inserts the links and
//! joints, then each step here adds what it leaves out (meshes, the floor, passive joint
//! properties, mimic motors, the start pose) and maps URDF names to Rapier objects.

use std::collections::{HashMap, HashSet};

use mac_rl::physics::{PhysicsError, PhysicsResult};
use rapier3d::prelude::*;
use rapier3d_urdf::urdf_rs::{self, Geometry, JointType, Robot};
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot, UrdfRobotHandles};

use super::placement::{looks_legged, lowest_point, start_hint, still_links};
use super::{
    ActuatorSlot, BodySlot, JointKind, JointSlot, Model, Source, World, inverted_limit, mimic,
    model_error, movable, start_in_limits, state,
};
use crate::geom::{pose_of, to_quat};
use crate::options::{Base, RapierOptions};

static BUILDS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

/// What the build steps share: the file's label for errors and the options.
struct Ctx<'a> {
    src: &'a Source,
    robot: &'a Robot,
    opts: &'a RapierOptions,
    floating: bool,
}

impl Ctx<'_> {
    fn err(&self, message: impl Into<String>) -> PhysicsError {
        model_error(&self.src.label, message)
    }
}

/// The Rapier objects of the robot as `rapier3d-urdf` inserted them, with which came from what.
struct Inserted {
    bodies: RigidBodySet,
    colliders: ColliderSet,
    multibody_joints: MultibodyJointSet,
    handles: UrdfRobotHandles<Option<MultibodyJointHandle>>,
    /// Every link's rigid body, in the loader's link order.
    link_bodies: Vec<RigidBodyHandle>,
    /// The URDF link index of each loader link.
    urdf_link_of: Vec<usize>,
    /// The URDF name of each loader link.
    link_names: Vec<String>,
    /// The URDF joint index of each loader joint.
    joint_sources: Vec<usize>,
}

/// Builds the multibody for `robot` (the nominal or a scaled copy of `src.robot`).
pub(crate) fn build(src: &Source, robot: &Robot, opts: &RapierOptions) -> PhysicsResult<Model> {
    let cx = Ctx {
        src,
        robot,
        opts,
        floating: opts.base == Base::Floating,
    };
    let blueprint = ColliderBuilder::default()
        .density(0.0)
        .friction(opts.friction as Real)
        .friction_combine_rule(CoefficientCombineRule::Max);
    let mut ins = insert_robot(&cx, &blueprint)?;
    let still = still_links(robot, cx.floating);
    attach_meshes(&cx, &mut ins, &blueprint, &still)?;
    weigh_massless_shapes(robot, &mut ins);
    // Rapier computes mass properties lazily at the first step; the start pose and the
    // velocities of `set_state` need them now.
    for h in &ins.link_bodies {
        if let Some(rb) = ins.bodies.get_mut(*h) {
            rb.recompute_mass_properties_from_colliders(&ins.colliders);
        }
    }
    add_floor(opts, &mut ins);
    let (root_pos, multibody) = find_root(&cx, &mut ins)?;
    let body_map = map_bodies(&cx, &ins, root_pos, multibody)?;
    let joints = joint_slots(&cx, &ins, multibody)?;
    let joint_index: HashMap<String, usize> = joints
        .iter()
        .enumerate()
        .map(|(i, j)| (j.name.clone(), i))
        .collect();
    let mimics = mimic::mimic_slots(robot, &joint_index);
    let actuators = actuator_slots(&cx, &joints, &joint_index, &mimics);
    {
        let mb = ins
            .multibody_joints
            .get_multibody_mut(multibody)
            .ok_or_else(|| cx.err("internal: multibody missing"))?;
        set_passive_properties(&cx, mb, &joints, &actuators, &mimics);
        mimic::set_mimic_motors(mb, &joints, &mimics);
        pose_joints(&cx, mb, &ins.bodies, &joints, &mimics);
        mb.update_rigid_bodies(&mut ins.bodies, true);
    }
    let lifted = lift_to_floor(&cx, &mut ins, root_pos, multibody)?;
    let legged = looks_legged(robot);
    let (start_hint, start_suspect) = start_hint(
        opts,
        legged,
        lifted,
        opts.floor.and_then(|f| {
            let moving: Vec<RigidBodyHandle> = ins
                .link_bodies
                .iter()
                .zip(&ins.urdf_link_of)
                .filter(|(_, ui)| cx.floating || !still.contains(robot.links[**ui].name.as_str()))
                .map(|(h, _)| *h)
                .collect();
            lowest_point(&ins.bodies, &ins.colliders, &moving, None).map(|low| f.height - low)
        }),
    );

    let root = body_map[&ins.link_names[root_pos]];
    let template = World {
        bodies: ins.bodies,
        colliders: ins.colliders,
        islands: IslandManager::new(),
        broad_phase: BroadPhaseBvh::new(),
        narrow_phase: NarrowPhase::new(),
        impulse_joints: ImpulseJointSet::new(),
        multibody_joints: ins.multibody_joints,
        soft_bodies: SoftBodySet::new(),
        time: 0.0,
        ctrl: vec![0.0; actuators.len()],
    };
    let mut model = Model {
        template,
        multibody,
        root,
        floating: cx.floating,
        joints,
        joint_index,
        actuators,
        bodies: body_map,
        link_bodies: ins.link_bodies,
        qpos0: Vec::new(),
        mimics,
        start_hint,
        start_suspect,
        legged,
        build_id: BUILDS.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
    };
    model.qpos0 = state::read_qpos(&model, &model.template);
    Ok(model)
}

/// The robot as `rapier3d-urdf` should see it: meshes become empty placeholders (it skips zero
/// boxes, and the link keeps its shape so it is not merged away) because [`attach_meshes`] adds
/// them with a shape per link and resolved paths; spherical joints get the X axis so that their
/// joint rotation is the URDF child frame's rotation. An empty root link (a `world` or `base`
/// frame) gets a placeholder too: the loader would merge it away and weld its fixed children to
/// the world, leaving no root (and a floating robot nailed down).
fn prepared_robot(robot: &Robot) -> Robot {
    let mut prepared = robot.clone();
    let children: HashSet<&str> = robot.joints.iter().map(|j| j.child.link.as_str()).collect();
    for l in &mut prepared.links {
        if !children.contains(l.name.as_str()) && l.collision.is_empty() && l.visual.is_empty() {
            l.collision.push(urdf_rs::Collision {
                name: None,
                origin: urdf_rs::Pose::default(),
                geometry: Geometry::Box {
                    size: urdf_rs::Vec3([0.0; 3]),
                },
            });
        }
    }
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
    prepared
}

/// Density (kg/m³, water's) given to the collision shapes of links without a mass, as MuJoCo
/// infers a body's inertia from its geoms when its URDF link has no `<inertial>`.
pub(super) const MASSLESS_SHAPE_DENSITY: f64 = 1000.0;

/// Gives the collision shapes of links without a mass the density [`MASSLESS_SHAPE_DENSITY`]
/// (the loader notes them): a massless link that touches something takes an unbounded
/// acceleration, which diverges at the first contact (Romeo's fingers).
fn weigh_massless_shapes(robot: &Robot, ins: &mut Inserted) {
    for (h, ui) in ins.link_bodies.iter().zip(&ins.urdf_link_of) {
        if robot.links[*ui].inertial.mass.value != 0.0 {
            continue;
        }
        let Some(rb) = ins.bodies.get(*h) else {
            continue;
        };
        for c in rb.colliders() {
            if let Some(c) = ins.colliders.get_mut(*c) {
                c.set_density(MASSLESS_SHAPE_DENSITY as Real);
            }
        }
    }
}

/// Runs `rapier3d-urdf` on the robot and inserts its links and joints as one multibody.
fn insert_robot(cx: &Ctx<'_>, blueprint: &ColliderBuilder) -> PhysicsResult<Inserted> {
    let (opts, robot) = (cx.opts, cx.robot);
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
        enable_joint_collisions: opts.parent_child_collisions,
        make_roots_fixed: !cx.floating,
        shift: base_pose,
        collider_blueprint: blueprint.clone(),
        rigid_body_blueprint: RigidBodyBuilder::dynamic()
            .can_sleep(false)
            .soft_ccd_prediction(opts.soft_ccd as Real),
        ..UrdfLoaderOptions::default()
    };
    let urdf = UrdfRobot::from_robot(&prepared_robot(robot), loader, &cx.src.mesh_dir);
    // The loader silently skips shapes it cannot build: refuse instead.
    for link in &urdf.links {
        let l = &robot.links[link.urdf_link_index];
        let primitives = l
            .collision
            .iter()
            .filter(|c| !matches!(c.geometry, Geometry::Mesh { .. }))
            .count();
        if primitives > link.colliders.len() {
            return Err(cx.err(format!(
                "link `{}`: {} collision shape(s) could not be loaded",
                l.name,
                primitives - link.colliders.len()
            )));
        }
    }
    let urdf_link_of: Vec<usize> = urdf.links.iter().map(|l| l.urdf_link_index).collect();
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
    let link_bodies = handles.links.iter().map(|l| l.body).collect();
    Ok(Inserted {
        bodies,
        colliders,
        multibody_joints,
        handles,
        link_bodies,
        urdf_link_of,
        link_names,
        joint_sources,
    })
}

/// Attaches every link's collision meshes (resolved by validation, converted through the
/// source's cache): hulls on moving links, triangles on links in `still`.
fn attach_meshes(
    cx: &Ctx<'_>,
    ins: &mut Inserted,
    blueprint: &ColliderBuilder,
    still: &HashSet<&str>,
) -> PhysicsResult<()> {
    for (k, &ui) in ins.urdf_link_of.iter().enumerate() {
        let l = &cx.robot.links[ui];
        for c in &l.collision {
            let Geometry::Mesh { filename, scale } = &c.geometry else {
                continue;
            };
            let path =
                cx.src.mesh_paths.get(filename).ok_or_else(|| {
                    cx.err(format!("internal: mesh `{filename}` was not resolved"))
                })?;
            let (shape, local) = cx
                .src
                .meshes
                .shape(
                    path,
                    scale.map(|s| s.0).unwrap_or([1.0; 3]),
                    cx.opts.mesh_shapes,
                    !still.contains(l.name.as_str()),
                    cx.opts.max_hull_vertices,
                )
                .map_err(|e| cx.err(format!("link `{}`: {e}", l.name)))?;
            let mut collider = blueprint.clone().position(pose_of(&c.origin) * local);
            collider.shape = shape;
            ins.colliders
                .insert_with_parent(collider, ins.link_bodies[k], &mut ins.bodies);
        }
    }
    Ok(())
}

/// The optional floor: a fixed half-space below the floor's height (a box of finite depth lets
/// a link pushed through its top leave through its bottom; a half-space pushes it back up from
/// any depth).
fn add_floor(opts: &RapierOptions, ins: &mut Inserted) {
    let Some(floor) = opts.floor else { return };
    let ground = ins
        .bodies
        .insert(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, floor.height as Real)));
    ins.colliders.insert_with_parent(
        ColliderBuilder::halfspace(rapier3d::na::Unit::new_unchecked(Vector::Z))
            .friction(floor.friction as Real)
            .friction_combine_rule(CoefficientCombineRule::Max),
        ground,
        &mut ins.bodies,
    );
}

/// The root (the link that is nobody's child) as a loader link index, and its multibody, with
/// the root joint type (free or fixed) settled so degree-of-freedom indices are final.
fn find_root(cx: &Ctx<'_>, ins: &mut Inserted) -> PhysicsResult<(usize, MultibodyIndex)> {
    let children: HashSet<&str> = cx
        .robot
        .joints
        .iter()
        .map(|j| j.child.link.as_str())
        .collect();
    let root_pos = ins
        .link_names
        .iter()
        .position(|n| !children.contains(n.as_str()))
        .ok_or_else(|| {
            let roots: Vec<&str> = cx
                .robot
                .links
                .iter()
                .map(|l| l.name.as_str())
                .filter(|n| !children.contains(n))
                .collect();
            cx.err(format!(
                "no root link after loading: rapier3d-urdf merged away the root link {roots:?} \
                 (kept links: {:?})",
                ins.link_names
            ))
        })?;
    let root_handle = ins.handles.links[root_pos].body;
    let mb_link = *ins
        .multibody_joints
        .rigid_body_link(root_handle)
        .ok_or_else(|| {
            cx.err(
                "the robot has no movable or fixed joint: the rapier backend simulates \
             articulated robots, not single free bodies",
            )
        })?;
    let multibody = mb_link.multibody;
    let mb = ins
        .multibody_joints
        .get_multibody_mut(multibody)
        .ok_or_else(|| cx.err("internal: multibody missing"))?;
    mb.forward_kinematics(&ins.bodies, true);
    Ok((root_pos, multibody))
}

/// Every loader link by URDF name, with its multibody link id.
fn map_bodies(
    cx: &Ctx<'_>,
    ins: &Inserted,
    root_pos: usize,
    multibody: MultibodyIndex,
) -> PhysicsResult<HashMap<String, BodySlot>> {
    let mut body_map = HashMap::new();
    for (name, h) in ins.link_names.iter().zip(&ins.link_bodies) {
        let link = ins
            .multibody_joints
            .rigid_body_link(*h)
            .filter(|l| l.multibody == multibody)
            .map(|l| l.id)
            .ok_or_else(|| {
                cx.err(format!(
                    "link `{name}` is not connected to the root `{}`",
                    ins.link_names[root_pos]
                ))
            })?;
        body_map.insert(name.clone(), BodySlot { handle: *h, link });
    }
    Ok(body_map)
}

/// The movable joints in URDF order, each bound to its multibody link and free axis.
fn joint_slots(
    cx: &Ctx<'_>,
    ins: &Inserted,
    multibody: MultibodyIndex,
) -> PhysicsResult<Vec<JointSlot>> {
    let mb = ins
        .multibody_joints
        .get_multibody(multibody)
        .ok_or_else(|| cx.err("internal: multibody missing"))?;
    cx.robot
        .joints
        .iter()
        .enumerate()
        .filter_map(|(ji, uj)| movable(&uj.joint_type).map(|kind| (ji, uj, kind)))
        .map(|(ji, uj, kind)| joint_slot(cx, ins, mb, ji, uj, kind))
        .collect()
}

/// The slot of URDF joint `ji` (`uj`, of `kind`).
fn joint_slot(
    cx: &Ctx<'_>,
    ins: &Inserted,
    mb: &Multibody,
    ji: usize,
    uj: &urdf_rs::Joint,
    kind: JointKind,
) -> PhysicsResult<JointSlot> {
    let name = &uj.name;
    let k = ins
        .joint_sources
        .iter()
        .position(|s| *s == ji)
        .ok_or_else(|| cx.err(format!("joint `{name}` was dropped by the loader")))?;
    let jh = &ins.handles.joints[k];
    let link_id = ins
        .multibody_joints
        .rigid_body_link(jh.link2)
        .map(|l| l.id)
        .ok_or_else(|| cx.err(format!("joint `{name}` is not in the multibody")))?;
    let link = mb
        .link(link_id)
        .ok_or_else(|| cx.err(format!("internal: link of `{name}` missing")))?;
    let data = &link.joint.data;
    let bits = data.locked_axes.bits();
    let axis = (0..6)
        .find(|i| bits & (1 << i) == 0)
        .ok_or_else(|| cx.err(format!("joint `{name}` has no free axis")))?;
    let unit = match axis % 3 {
        0 => Vector::X,
        1 => Vector::Y,
        _ => Vector::Z,
    };
    debug_assert!(kind != JointKind::Ball || axis == 3);
    let rated_speed = Some(uj.limit.velocity).filter(|v| v.is_finite() && *v > 0.0);
    let damping = cx
        .opts
        .joints
        .get(name)
        .and_then(|e| e.damping)
        .or(uj.dynamics.as_ref().map(|d| d.damping))
        .unwrap_or(cx.opts.default_damping);
    Ok(JointSlot {
        name: name.clone(),
        kind,
        link: link_id,
        dof: link.assembly_id(),
        axis,
        child: jh.link2,
        parent: jh.link1,
        axis_in_child: data.local_frame2.rotation * unit,
        anchor_in_child: data.local_frame2.translation,
        damping,
        rated_speed,
        endless: kind == JointKind::Revolute && rated_speed.is_none() && endless(cx, uj),
    })
}

/// Whether a revolute joint turns without end: `continuous`, an inverted range (read as no
/// limit), or a range that reaches past the watchdog's position bound on both sides (Gazebo
/// exports give rotors `±1e16`).
fn endless(cx: &Ctx<'_>, uj: &urdf_rs::Joint) -> bool {
    let wide = cx.opts.watchdog.max_position;
    uj.joint_type == JointType::Continuous
        || inverted_limit(uj)
        || (uj.limit.lower <= -wide && uj.limit.upper >= wide)
}

/// Passive joint properties: rapier puts a default damping of 0.1 on angular degrees of
/// freedom (including the free root's); MuJoCo's models have none, so start from zero, then
/// set each joint's damping, friction, armature and spring.
fn set_passive_properties(
    cx: &Ctx<'_>,
    mb: &mut Multibody,
    joints: &[JointSlot],
    actuators: &[ActuatorSlot],
    mimics: &[super::MimicSlot],
) {
    mb.damping_mut().fill(0.0);
    mb.armature_mut().fill(0.0);
    mb.frictions_mut().fill(0.0);
    for (i, j) in joints.iter().enumerate() {
        let uj = cx.robot.joints.iter().find(|u| u.name == j.name);
        let extras = cx.opts.joints.get(&j.name).cloned().unwrap_or_default();
        let friction = extras
            .friction
            .or(uj.and_then(|u| u.dynamics.as_ref()).map(|d| d.friction))
            .unwrap_or(0.0);
        // The actuator's effort (its gear: the URDF effort limit by default, 1 without one).
        let gear_of = |joint: usize| {
            actuators
                .iter()
                .filter(|a| a.joint == joint)
                .map(|a| a.gear.abs())
                .fold(0.0, f64::max)
        };
        // A mimic joint is geared to its leader's actuator, so it carries that actuator's
        // reflected inertia too (scaled by the coupling): without it a light follower (a
        // finger phalanx) is thrown by the leader's full effort.
        let gear = mimics
            .iter()
            .find(|m| m.follower == i)
            .map_or_else(|| gear_of(i), |m| gear_of(m.leader) * m.multiplier.abs());
        let rated = match cx.opts.rated_acceleration {
            Some(a) if a > 0.0 => gear / a,
            _ => 0.0,
        };
        let armature = extras
            .armature
            .unwrap_or(cx.opts.default_armature.max(rated));
        for d in j.dof..j.dof + j.kind.nv() {
            mb.damping_mut()[d] = j.damping as Real;
            mb.frictions_mut()[d] = friction as Real;
            mb.armature_mut()[d] = armature as Real;
        }
        if uj.is_some_and(inverted_limit)
            && let Some(link) = mb.link_mut(j.link)
        {
            // rapier3d-urdf set the inverted range as a limit, which no position satisfies.
            link.joint.data.limit_axes &= !JointAxesMask::from(mimic::joint_axis(j.axis));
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
}

/// Start pose: moves the joints from q = 0 (where the loader leaves them) to the options'
/// initial positions; followers start where their leaders put them.
fn pose_joints(
    cx: &Ctx<'_>,
    mb: &mut Multibody,
    bodies: &RigidBodySet,
    joints: &[JointSlot],
    mimics: &[super::MimicSlot],
) {
    let mut q: Vec<f64> = joints
        .iter()
        .map(|j| {
            cx.opts
                .initial_joints
                .get(&j.name)
                .copied()
                .unwrap_or_else(|| {
                    cx.robot
                        .joints
                        .iter()
                        .find(|u| u.name == j.name)
                        .and_then(start_in_limits)
                        .unwrap_or(0.0)
                })
        })
        .collect();
    mimic::follow_leaders(&mut q, mimics);
    let mut disp = vec![Real::default(); mb.ndofs()];
    for (j, q) in joints.iter().zip(&q) {
        if j.kind != JointKind::Ball {
            disp[j.dof] = *q as Real;
        }
    }
    mb.apply_displacements(&disp);
    mb.forward_kinematics(bodies, false);
}

/// With a floating base, a floor and automatic height, moves the whole robot up (or down) so
/// its lowest point clears the floor; whether it did.
fn lift_to_floor(
    cx: &Ctx<'_>,
    ins: &mut Inserted,
    root_pos: usize,
    multibody: MultibodyIndex,
) -> PhysicsResult<bool> {
    let (true, Some(clearance), Some(floor)) = (cx.floating, cx.opts.auto_height, cx.opts.floor)
    else {
        return Ok(false);
    };
    let Some(low) = lowest_point(&ins.bodies, &ins.colliders, &ins.link_bodies, None) else {
        return Ok(false);
    };
    let dz = floor.height + clearance - low;
    let root_body = ins.handles.links[root_pos].body;
    let mut pose = *ins.bodies[root_body].position();
    pose.translation.z += dz as Real;
    ins.bodies[root_body].set_position(pose, false);
    let mb = ins
        .multibody_joints
        .get_multibody_mut(multibody)
        .ok_or_else(|| cx.err("internal: multibody missing"))?;
    mb.forward_kinematics(&ins.bodies, true);
    mb.update_rigid_bodies(&mut ins.bodies, true);
    Ok(true)
}

/// The actuators of the options, or by default one motor per revolute, continuous and
/// prismatic joint that mimics nothing, geared by its URDF effort limit (1 without one).
fn actuator_slots(
    cx: &Ctx<'_>,
    joints: &[JointSlot],
    joint_index: &HashMap<String, usize>,
    mimics: &[super::MimicSlot],
) -> Vec<ActuatorSlot> {
    match &cx.opts.actuators {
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
                let effort = cx
                    .robot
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
    }
}

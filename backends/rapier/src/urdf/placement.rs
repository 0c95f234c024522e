//! Start-pose heuristics: which links never move, whether a robot looks legged, how low it
//! reaches, and what to suggest when it diverges.

use std::collections::{HashMap, HashSet};

use rapier3d::prelude::*;
use rapier3d_urdf::urdf_rs::{self, JointType, Robot};

use crate::options::{Base, RapierOptions};

/// Links that never move: with a fixed base, the root and what is welded to it by fixed joints.
pub(super) fn still_links(robot: &Robot, floating: bool) -> HashSet<&str> {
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
/// have none: the shapes' own lowest points (support points, mesh vertices), not their bounding
/// boxes, whose corners lie below a rotated mesh or box.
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
            Some(f64::from(lowest_z(c.shape(), &pose)))
        })
        .reduce(f64::min)
}

/// The lowest world height of `shape` at `pose`: its support point towards −z when it is
/// convex, its lowest vertex when it is a triangle mesh, the lowest of its parts when it is a
/// compound, and its bounding box's floor otherwise.
fn lowest_z(shape: &dyn Shape, pose: &Pose) -> Real {
    if let Some(convex) = shape.as_support_map() {
        return convex.support_point(pose, -Vector::Z).z;
    }
    if let Some(mesh) = shape.as_trimesh() {
        return mesh
            .vertices()
            .iter()
            .map(|v| (pose * *v).z)
            .fold(Real::INFINITY, Real::min);
    }
    if let Some(compound) = shape.as_compound() {
        return compound
            .shapes()
            .iter()
            .map(|(p, part)| lowest_z(part.as_ref(), &(pose * p)))
            .fold(Real::INFINITY, Real::min);
    }
    shape.compute_aabb(pose).mins.z
}

/// What to try when the robot diverges, given how it starts (`inside`: how deep its lowest
/// moving point starts below the floor), and whether the start itself is suspect.
pub(super) fn start_hint(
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
    if !floating && inside.is_some_and(|d| (-1e-3..=1e-3).contains(&d)) {
        // Welded to the world, links pressed on the floor (a mobile base's wheels) are
        // over-constrained: TIAGo's wheel angles jumped by 10⁶ rad within a step.
        tips.push(
            "moving links start on the floor while the base is fixed to the world: lift the base \
             a little (base_pose, custom_urdf --height) or float it"
                .to_string(),
        );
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

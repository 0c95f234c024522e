//! Mimic joints: checking their chains, and the stiff implicit motors that make a follower track
//! `multiplier × q_leader + offset`.

use std::collections::HashMap;

use rapier3d::prelude::*;
use rapier3d_urdf::urdf_rs::{self, JointType, Robot};

use super::validate::{finite, joint_type_name};
use super::{JointSlot, MimicSlot, Model, World};

/// Mimic joints: the leader exists and is a one-coordinate joint, and no chain of mimics loops.
pub(super) fn validate_mimics(robot: &Robot) -> Result<(), String> {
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
        let mut chain = vec![j.name.as_str()];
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
            if let Some(start) = chain.iter().position(|n| *n == leader) {
                let cycle: Vec<String> = chain[start..]
                    .iter()
                    .chain([&leader])
                    .map(|n| format!("`{n}`"))
                    .collect();
                return Err(format!(
                    "mimic joints loop: {} (each mimics the next); a chain of mimic joints must \
                     end at a joint that mimics nothing",
                    cycle.join(" → ")
                ));
            }
            chain.push(leader);
            match &l.mimic {
                Some(next) => leader = next.joint.as_str(),
                None => break,
            }
        }
    }
    Ok(())
}

/// Mimic tags that name a joint the file does not define: a xacro macro instantiated with a
/// prefix (`Left_`) often leaves it off the mimic's leader. The leader becomes the follower's
/// prefix plus the name given when exactly that joint exists; otherwise the tag is dropped and
/// the joint moves on its own. One note per tag changed.
pub(super) fn repair_leaders(robot: &mut Robot) -> Vec<String> {
    let names: std::collections::HashSet<String> =
        robot.joints.iter().map(|j| j.name.clone()).collect();
    let mut notes = Vec::new();
    for j in &mut robot.joints {
        let Some(m) = &mut j.mimic else { continue };
        if names.contains(&m.joint) {
            continue;
        }
        let prefixed = j
            .name
            .match_indices(['_', '/'])
            .map(|(k, sep)| format!("{}{}", &j.name[..k + sep.len()], m.joint))
            .find(|c| names.contains(c));
        match prefixed {
            Some(leader) => {
                notes.push(format!(
                    "joint `{}` mimics `{}`, which the file does not define: read as `{leader}`, \
                     with the prefix the follower's name carries",
                    j.name, m.joint
                ));
                m.joint = leader;
            }
            None => {
                notes.push(format!(
                    "joint `{}` mimics `{}`, which the file does not define: the mimic is \
                     dropped and the joint moves on its own",
                    j.name, m.joint
                ));
                j.mimic = None;
            }
        }
    }
    notes
}

/// Stiffness and damping of the implicit motor that makes a mimic joint follow its leader
/// (acceleration-based: independent of the link's inertia; critically damped at 1000 rad/s).
const MIMIC_STIFFNESS: Real = 1.0e6;
const MIMIC_DAMPING: Real = 2.0e3;

pub(crate) fn joint_axis(i: usize) -> JointAxis {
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

/// The mimic joints among `joint_index`'s slots, each resolved to the root of its chain: a
/// follower of a follower tracks the root leader with the multipliers multiplied and the offsets
/// composed (`q₂ = m₂(m₁ q₀ + o₁) + o₂ = m₂m₁ q₀ + (m₂o₁ + o₂)`). [`validate_mimics`] has refused
/// loops, so a chain ends within as many links as there are joints.
pub(super) fn mimic_slots(robot: &Robot, joint_index: &HashMap<String, usize>) -> Vec<MimicSlot> {
    let by_name: HashMap<&str, &urdf_rs::Joint> =
        robot.joints.iter().map(|j| (j.name.as_str(), j)).collect();
    robot
        .joints
        .iter()
        .filter_map(|u| {
            let m = u.mimic.as_ref()?;
            let (mut multiplier, mut offset) =
                (m.multiplier.unwrap_or(1.0), m.offset.unwrap_or(0.0));
            let mut leader = m.joint.as_str();
            for _ in 0..robot.joints.len() {
                let Some(next) = by_name.get(leader).and_then(|l| l.mimic.as_ref()) else {
                    break;
                };
                offset += multiplier * next.offset.unwrap_or(0.0);
                multiplier *= next.multiplier.unwrap_or(1.0);
                leader = next.joint.as_str();
            }
            Some(MimicSlot {
                follower: *joint_index.get(&u.name)?,
                leader: *joint_index.get(leader)?,
                multiplier,
                offset,
            })
        })
        .collect()
}

/// Puts the (stiff, still untargeted) motor on every follower.
pub(super) fn set_mimic_motors(mb: &mut Multibody, joints: &[JointSlot], mimics: &[MimicSlot]) {
    for m in mimics {
        let j = &joints[m.follower];
        if let Some(link) = mb.link_mut(j.link) {
            link.joint
                .data
                .set_motor(joint_axis(j.axis), 0.0, 0.0, MIMIC_STIFFNESS, MIMIC_DAMPING);
        }
    }
}

/// Sets each follower's coordinate in `q` from its (root) leader's.
pub(super) fn follow_leaders(q: &mut [f64], mimics: &[MimicSlot]) {
    for m in mimics {
        q[m.follower] = m.multiplier * q[m.leader] + m.offset;
    }
}

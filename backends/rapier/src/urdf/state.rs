//! Reading a world's state back in the model's (MuJoCo's) generalised-coordinate layout.

use rapier3d::prelude::*;

use super::{JointKind, Model, World};
use crate::geom::quat_wxyz;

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

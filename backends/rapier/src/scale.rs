//! [`Perturbation::LimbScale`](mac_rl::physics::Perturbation::LimbScale) on a URDF: scales a link
//! and its descendants before the multibody is rebuilt.

use std::collections::HashSet;

use mac_rl::physics::{PhysicsError, PhysicsResult};
use rapier3d_urdf::urdf_rs::{Geometry, Robot};

use crate::geom::{collision_mass_properties, set_inertial};

fn scale_geometry(g: &mut Geometry, size: f64, length: f64) {
    match g {
        Geometry::Capsule { radius, length: l } | Geometry::Cylinder { radius, length: l } => {
            *radius *= size;
            *l *= length;
        }
        Geometry::Sphere { radius } => *radius *= size,
        Geometry::Box { size: s } => {
            // The longest side is taken to run along the limb.
            let long = (0..3).max_by(|a, b| s[*a].total_cmp(&s[*b])).unwrap_or(0);
            for (i, v) in s.0.iter_mut().enumerate() {
                *v *= if i == long { length } else { size };
            }
        }
        Geometry::Mesh { scale, .. } => {
            let s = scale.get_or_insert(rapier3d_urdf::urdf_rs::Vec3([1.0; 3]));
            for v in s.0.iter_mut() {
                *v *= size;
            }
        }
    }
}

/// Scales the link `body` and every link below it: shape radii and sizes by `size`, lengths along
/// the limb (capsule and cylinder lengths, the longest box side, shape offsets and child joint
/// offsets) by `length`. Mass follows the geometry: each scaled link keeps the density implied
/// by its URDF mass and unscaled collision shapes; a link with meshes or no collision shape has
/// its mass scaled by `size² × length` instead.
pub(crate) fn scale_limb(
    robot: &mut Robot,
    body: &str,
    size: f64,
    length: f64,
) -> PhysicsResult<()> {
    if !robot.links.iter().any(|l| l.name == body) {
        return Err(PhysicsError::UnknownName {
            kind: "body",
            name: body.to_string(),
        });
    }
    if !(size.is_finite() && size > 0.0 && length.is_finite() && length > 0.0) {
        return Err(PhysicsError::NonFinite {
            what: "limb scale (must be positive and finite)",
            index: 0,
        });
    }
    let mut limb: HashSet<String> = HashSet::from([body.to_string()]);
    loop {
        let before = limb.len();
        for j in &robot.joints {
            if limb.contains(&j.parent.link) {
                limb.insert(j.child.link.clone());
            }
        }
        if limb.len() == before {
            break;
        }
    }
    for j in robot.joints.iter_mut() {
        if limb.contains(&j.parent.link) {
            for v in j.origin.xyz.0.iter_mut() {
                *v *= length;
            }
        }
    }
    for link in robot.links.iter_mut().filter(|l| limb.contains(&l.name)) {
        let before = collision_mass_properties(link, 1.0);
        let mass = link.inertial.mass.value;
        for c in link.collision.iter_mut() {
            scale_geometry(&mut c.geometry, size, length);
            for v in c.origin.xyz.0.iter_mut() {
                *v *= length;
            }
        }
        for v in link.visual.iter_mut() {
            scale_geometry(&mut v.geometry, size, length);
            for x in v.origin.xyz.0.iter_mut() {
                *x *= length;
            }
        }
        let volume = before.map(|mp| f64::from(mp.mass())).unwrap_or(0.0);
        match collision_mass_properties(link, if volume > 0.0 { mass / volume } else { 0.0 }) {
            Some(mp) if volume > 0.0 && mass > 0.0 => set_inertial(link, &mp),
            _ => {
                let k = size * size * length;
                let i = &mut link.inertial;
                i.mass.value *= k;
                for v in i.origin.xyz.0.iter_mut() {
                    *v *= length;
                }
                let ki = k * length * length;
                let t = &mut i.inertia;
                for v in [
                    &mut t.ixx, &mut t.ixy, &mut t.ixz, &mut t.iyy, &mut t.iyz, &mut t.izz,
                ] {
                    *v *= ki;
                }
            }
        }
    }
    Ok(())
}

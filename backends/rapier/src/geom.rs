//! Small conversions between URDF, MuJoCo conventions and Rapier's math types, and the mass
//! properties of URDF geometry.

use rapier3d::glamx::EulerRot;
use rapier3d::prelude::*;
use rapier3d_urdf::urdf_rs::{self, Geometry};

/// A unit quaternion from MuJoCo's `w, x, y, z` order (normalised; identity if degenerate).
pub(crate) fn to_quat(q: [f64; 4]) -> Rotation {
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !(n.is_finite() && n > 1e-12) {
        return Rotation::IDENTITY;
    }
    Rotation::from_xyzw(
        (q[1] / n) as Real,
        (q[2] / n) as Real,
        (q[3] / n) as Real,
        (q[0] / n) as Real,
    )
}

/// MuJoCo's `w, x, y, z` order of a unit quaternion, with `w ≥ 0` is not enforced (the sign
/// follows the simulation, as MuJoCo's does).
pub(crate) fn quat_wxyz(r: Rotation) -> [f64; 4] {
    [r.w, r.x, r.y, r.z].map(f64::from)
}

/// The pose a URDF `<origin xyz rpy>` describes (fixed-axis roll, pitch, yaw).
pub(crate) fn pose_of(p: &urdf_rs::Pose) -> Pose {
    Pose::from_parts(
        Vector::new(p.xyz[0] as Real, p.xyz[1] as Real, p.xyz[2] as Real),
        Rotation::from_euler(
            EulerRot::ZYX,
            p.rpy[2] as Real,
            p.rpy[1] as Real,
            p.rpy[0] as Real,
        ),
    )
}

/// The shape Rapier builds for a primitive URDF geometry, in the geometry's frame (`None` for
/// meshes and degenerate boxes).
pub(crate) fn primitive_shape(g: &Geometry) -> Option<(SharedShape, Pose)> {
    match g {
        Geometry::Box { size } if size.0.iter().any(|v| *v > 0.0) => Some((
            SharedShape::cuboid(
                (size[0] / 2.0) as Real,
                (size[1] / 2.0) as Real,
                (size[2] / 2.0) as Real,
            ),
            Pose::IDENTITY,
        )),
        Geometry::Cylinder { radius, length } => Some((
            // Rapier's cylinders are along Y, URDF's along Z.
            SharedShape::cylinder((*length / 2.0) as Real, *radius as Real),
            Pose::rotation(Vector::X * std::f32::consts::FRAC_PI_2),
        )),
        Geometry::Capsule { radius, length } => Some((
            SharedShape::capsule_z((*length / 2.0) as Real, *radius as Real),
            Pose::IDENTITY,
        )),
        Geometry::Sphere { radius } => Some((SharedShape::ball(*radius as Real), Pose::IDENTITY)),
        _ => None,
    }
}

/// Mass properties of a link's collision shapes at `density`, in the link frame (`None` if a
/// shape is a mesh or the link has no collision shape).
pub(crate) fn collision_mass_properties(
    link: &urdf_rs::Link,
    density: f64,
) -> Option<MassProperties> {
    if link.collision.is_empty() {
        return None;
    }
    let mut total = MassProperties::default();
    for c in &link.collision {
        let (shape, local) = primitive_shape(&c.geometry)?;
        let mp = shape.mass_properties(density as Real);
        total += mp.transform_by(&(pose_of(&c.origin) * local));
    }
    Some(total)
}

/// Writes `mp` into a URDF `<inertial>` (origin at the centre of mass, axes of the link frame).
pub(crate) fn set_inertial(link: &mut urdf_rs::Link, mp: &MassProperties) {
    let c = mp.local_com;
    let m = mp.reconstruct_inertia_matrix();
    let inertial = &mut link.inertial;
    inertial.origin = urdf_rs::Pose {
        xyz: urdf_rs::Vec3([c.x, c.y, c.z].map(f64::from)),
        rpy: urdf_rs::Vec3([0.0; 3]),
    };
    inertial.mass.value = f64::from(mp.mass());
    inertial.inertia = urdf_rs::Inertia {
        ixx: f64::from(m.x_axis.x),
        ixy: f64::from(m.y_axis.x),
        ixz: f64::from(m.z_axis.x),
        iyy: f64::from(m.y_axis.y),
        iyz: f64::from(m.z_axis.y),
        izz: f64::from(m.z_axis.z),
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_order_round_trips() {
        let q = [0.5f64.sqrt(), 0.0, 0.5f64.sqrt(), 0.0];
        let back = quat_wxyz(to_quat(q));
        for (a, b) in q.iter().zip(&back) {
            assert!((a - b).abs() < 1e-6);
        }
    }

    #[test]
    fn rpy_is_fixed_axis_roll_pitch_yaw() {
        // A pure pitch of 90° maps the z axis onto x.
        let p = urdf_rs::Pose {
            xyz: urdf_rs::Vec3([0.0; 3]),
            rpy: urdf_rs::Vec3([0.0, std::f64::consts::FRAC_PI_2, 0.0]),
        };
        let z = pose_of(&p).rotation * Vector::Z;
        assert!((z - Vector::X).length() < 1e-6);
    }
}

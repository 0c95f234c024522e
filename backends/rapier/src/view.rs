//! The colliders Rapier simulates, as a renderer needs them: each solid part's shape in its own
//! frame, and its world pose now. `mac-bench video` draws these with MuJoCo's renderer, so what
//! a Rapier video shows is exactly the geometry that collides.

use rapier3d::prelude::*;

use crate::RapierPhysics;
use crate::geom::quat_wxyz;

/// The shape of one solid part, in the part's own frame.
#[derive(Debug, Clone, PartialEq)]
pub enum PartShape {
    /// A box of these half extents.
    Box {
        /// Half extents along x, y, z.
        half_extents: [f64; 3],
    },
    /// A sphere.
    Sphere {
        /// Radius.
        radius: f64,
    },
    /// A capsule around the segment from `a` to `b`.
    Capsule {
        /// One end of the segment.
        a: [f64; 3],
        /// The other end.
        b: [f64; 3],
        /// Radius.
        radius: f64,
    },
    /// A cylinder along the part's y axis (Rapier's convention).
    Cylinder {
        /// Half its length.
        half_height: f64,
        /// Radius.
        radius: f64,
    },
    /// A half-space below the part's x-y plane (its outward normal the part's +z): the floor.
    Plane,
    /// A triangle mesh (also convex hulls, and shapes without a closer primitive).
    Mesh {
        /// Vertices.
        vertices: Vec<[f32; 3]>,
        /// Triangles as vertex indices.
        triangles: Vec<[u32; 3]>,
    },
}

/// One solid part: its shape, and whether it belongs to the robot (or to the world: the floor,
/// fixed obstacles).
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    /// The shape in the part's frame.
    pub shape: PartShape,
    /// Whether the part is fixed to the world rather than carried by a robot link.
    pub fixed: bool,
    /// The robot link (URDF name) that carries it, if any.
    pub link: Option<String>,
}

/// A world pose: position and unit quaternion `[w, x, y, z]`.
pub type PartPose = ([f64; 3], [f64; 4]);

impl RapierPhysics {
    /// The solid parts of the scene (compound colliders split into their pieces), in the order
    /// of [`RapierPhysics::part_poses`].
    pub fn parts(&self) -> Vec<Part> {
        let names: std::collections::HashMap<RigidBodyHandle, &str> = self
            .model
            .bodies
            .iter()
            .map(|(name, slot)| (slot.handle, name.as_str()))
            .collect();
        let mut out = Vec::new();
        self.each_part(|shape, _, fixed, body| {
            out.push(Part {
                shape: part_shape(shape),
                fixed,
                link: body.and_then(|h| names.get(&h)).map(|n| n.to_string()),
            })
        });
        out
    }

    /// The world pose of every part of [`RapierPhysics::parts`] now.
    pub fn part_poses(&self) -> Vec<PartPose> {
        let mut out = Vec::new();
        self.each_part(|_, pose, _, _| {
            let t = pose.translation;
            out.push(([t.x, t.y, t.z].map(f64::from), quat_wxyz(pose.rotation)));
        });
        out
    }

    fn each_part(&self, mut f: impl FnMut(&dyn Shape, Pose, bool, Option<RigidBodyHandle>)) {
        let w = &self.world;
        for (_, c) in w.colliders.iter() {
            let (body, fixed) = match c.parent().and_then(|h| w.bodies.get(h)) {
                Some(rb) => (*rb.position(), rb.is_fixed()),
                None => (Pose::IDENTITY, true),
            };
            let local = c.position_wrt_parent().copied().unwrap_or(Pose::IDENTITY);
            let pose = body * local;
            match c.shape().as_compound() {
                Some(compound) => {
                    for (p, s) in compound.shapes() {
                        f(s.as_ref(), pose * *p, fixed, c.parent());
                    }
                }
                None => f(c.shape(), pose, fixed, c.parent()),
            }
        }
    }
}

fn v3(v: Vector) -> [f64; 3] {
    [v.x, v.y, v.z].map(f64::from)
}

fn mesh(vertices: &[Vector], triangles: &[[u32; 3]]) -> PartShape {
    PartShape::Mesh {
        vertices: vertices.iter().map(|v| [v.x, v.y, v.z]).collect(),
        triangles: triangles.to_vec(),
    }
}

fn part_shape(s: &dyn Shape) -> PartShape {
    if let Some(h) = s.as_halfspace()
        && h.normal.z > 0.999
    {
        return PartShape::Plane;
    }
    if let Some(b) = s.as_cuboid() {
        return PartShape::Box {
            half_extents: v3(b.half_extents),
        };
    }
    if let Some(b) = s.as_ball() {
        return PartShape::Sphere {
            radius: f64::from(b.radius),
        };
    }
    if let Some(c) = s.as_capsule() {
        return PartShape::Capsule {
            a: v3(c.segment.a),
            b: v3(c.segment.b),
            radius: f64::from(c.radius),
        };
    }
    if let Some(c) = s.as_cylinder() {
        return PartShape::Cylinder {
            half_height: f64::from(c.half_height),
            radius: f64::from(c.radius),
        };
    }
    if let Some(m) = s.as_trimesh() {
        return mesh(m.vertices(), m.indices());
    }
    if let Some(p) = s.as_convex_polyhedron() {
        let (v, t) = p.to_trimesh();
        return mesh(&v, &t);
    }
    // Anything else (round shapes, height fields): its bounding box.
    let aabb = s.compute_local_aabb();
    let (v, t) = Cuboid::new(aabb.half_extents()).to_trimesh();
    let c = aabb.center();
    let v: Vec<Vector> = v.into_iter().map(|p| p + c).collect();
    mesh(&v, &t)
}

#[cfg(test)]
mod tests {
    use mac_rl::physics::Physics as _;

    use super::*;

    #[test]
    fn the_cheetahs_parts_follow_its_links_and_the_floor_stays() {
        let mut p = crate::robots::half_cheetah().expect("cheetah");
        let parts = p.parts();
        let before = p.part_poses();
        assert_eq!(parts.len(), before.len());
        let floors = parts.iter().filter(|x| x.fixed).count();
        assert_eq!(floors, 1, "the floor");
        assert!(parts.iter().any(|x| x.fixed && x.shape == PartShape::Plane));
        assert!(parts.iter().any(|x| x.link.as_deref() == Some("torso")));
        assert!(
            parts
                .iter()
                .all(|x| x.fixed || x.link.is_some() && !matches!(x.shape, PartShape::Mesh { .. })),
            "the cheetah is capsules and spheres"
        );
        p.set_control(&[1.0; 6]).expect("control");
        p.step(20).expect("step");
        let after = p.part_poses();
        for ((part, a), b) in parts.iter().zip(&before).zip(&after) {
            if part.fixed {
                assert_eq!(a, b, "fixed parts do not move");
            }
        }
        assert!(
            parts
                .iter()
                .zip(before.iter().zip(&after))
                .any(|(x, (a, b))| !x.fixed && a != b),
            "moving parts moved"
        );
    }
}

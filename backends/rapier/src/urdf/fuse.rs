//! Links welded to their parent by a fixed joint, merged into that parent before the multibody
//! is built ([`crate::RapierOptions::fuse_fixed_links`]): Rapier rebuilds a multibody's mass
//! matrix at every substep with one dense product per link, fixed or not, so a quadruped whose
//! feet, hip covers and sensors are fixed links (the A1 has ten) pays for them at every substep.
//! MuJoCo's URDF import does the same merge (`fusestatic`).

use rapier3d::na::{Matrix3, Rotation3, Vector3};
use rapier3d_urdf::urdf_rs::{self, JointType, Robot};

/// A pose as a rotation and a translation (the child's frame in the parent's).
fn frame(p: &urdf_rs::Pose) -> (Rotation3<f64>, Vector3<f64>) {
    let [r, p_, y] = p.rpy.0;
    (
        Rotation3::from_euler_angles(r, p_, y),
        Vector3::from(p.xyz.0),
    )
}

/// `outer ∘ inner`: a pose given in a frame that sits at `outer` in the parent's frame, expressed
/// in the parent's frame.
fn compose(outer: &urdf_rs::Pose, inner: &urdf_rs::Pose) -> urdf_rs::Pose {
    let (ro, to) = frame(outer);
    let (ri, ti) = frame(inner);
    let (roll, pitch, yaw) = (ro * ri).euler_angles();
    let t = ro * ti + to;
    urdf_rs::Pose {
        xyz: urdf_rs::Vec3([t.x, t.y, t.z]),
        rpy: urdf_rs::Vec3([roll, pitch, yaw]),
    }
}

/// Mass, centre of mass and inertia about it, in the frame at `at` of the link's frame.
fn mass_properties(i: &urdf_rs::Inertial, at: &urdf_rs::Pose) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let (ra, ta) = frame(at);
    let (ri, ti) = frame(&i.origin);
    let local = super::inertia::matrix(&i.inertia);
    let r = (ra * ri).into_inner();
    (i.mass.value, ra * ti + ta, r * local * r.transpose())
}

/// The inertial of two bodies taken as one: masses added, the centre of mass their weighted mean,
/// the inertias moved to it (parallel axes) and added, in the parent's frame.
fn merged(
    parent: (f64, Vector3<f64>, Matrix3<f64>),
    child: (f64, Vector3<f64>, Matrix3<f64>),
) -> urdf_rs::Inertial {
    let mass = parent.0 + child.0;
    let com = if mass > 0.0 {
        (parent.1 * parent.0 + child.1 * child.0) / mass
    } else {
        parent.1
    };
    let mut inertia = Matrix3::zeros();
    for (m, c, i) in [parent, child] {
        let d = c - com;
        inertia += i + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * m;
    }
    urdf_rs::Inertial {
        origin: urdf_rs::Pose {
            xyz: urdf_rs::Vec3([com.x, com.y, com.z]),
            rpy: urdf_rs::Vec3([0.0; 3]),
        },
        mass: urdf_rs::Mass { value: mass },
        inertia: super::inertia::tensor(&inertia),
    }
}

/// Merges every link attached by a fixed joint into its parent, unless the parent is a root
/// (a `world` or `base` frame keeps its child: the root's treatment, fixed or floating, is
/// decided on it): the inertials as one body, the collision and visual shapes moved into the
/// parent's frame, the child's own joints re-attached to the parent. Returns one note naming
/// the merged links, or none.
pub(crate) fn fuse_fixed_links(robot: &mut Robot) -> Option<String> {
    let mut fused = Vec::new();
    // Merging never makes a link a root or a root a child, so the roots are found once.
    let children: std::collections::HashSet<String> =
        robot.joints.iter().map(|j| j.child.link.clone()).collect();
    let welded =
        |j: &urdf_rs::Joint| j.joint_type == JointType::Fixed && children.contains(&j.parent.link);
    while let Some(k) = robot.joints.iter().position(welded) {
        let joint = robot.joints.remove(k);
        let Some(c) = robot.links.iter().position(|l| l.name == joint.child.link) else {
            continue;
        };
        let child = robot.links.remove(c);
        let Some(parent) = robot.links.iter_mut().find(|l| l.name == joint.parent.link) else {
            continue;
        };
        let at_parent = urdf_rs::Pose::default();
        parent.inertial = merged(
            mass_properties(&parent.inertial, &at_parent),
            mass_properties(&child.inertial, &joint.origin),
        );
        for mut c in child.collision {
            c.origin = compose(&joint.origin, &c.origin);
            parent.collision.push(c);
        }
        for mut v in child.visual {
            v.origin = compose(&joint.origin, &v.origin);
            parent.visual.push(v);
        }
        for j in robot
            .joints
            .iter_mut()
            .filter(|j| j.parent.link == child.name)
        {
            j.parent.link.clone_from(&joint.parent.link);
            j.origin = compose(&joint.origin, &j.origin);
        }
        fused.push(format!("`{}` into `{}`", child.name, joint.parent.link));
    }
    (!fused.is_empty()).then(|| {
        format!(
            "{} link(s) on fixed joints merged into their parents (one body each, as MuJoCo's \
             URDF import does; they are no longer bodies of their own): {}",
            fused.len(),
            fused.join(", ")
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot(text: &str) -> Robot {
        urdf_rs::read_from_string(text).unwrap()
    }

    #[test]
    fn a_welded_link_adds_its_mass_offset_and_turned_inertia() {
        // A 2 kg parent with its centre at the origin, inertia diag(1, 2, 3); a 1 kg child welded
        // 3 m along x and turned a quarter turn about z, its own inertia diag(0.1, 0.2, 0.3).
        let mut r = robot(
            r#"<robot name="r"><link name="root"/>
            <link name="p"><inertial><mass value="2"/><inertia ixx="1" ixy="0" ixz="0" iyy="2" iyz="0" izz="3"/></inertial></link>
            <link name="c"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.3"/></inertial></link>
            <joint name="hinge" type="revolute"><parent link="root"/><child link="p"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
            <joint name="weld" type="fixed"><parent link="p"/><child link="c"/><origin xyz="3 0 0" rpy="0 0 1.5707963267948966"/></joint>
            </robot>"#,
        );
        let note = fuse_fixed_links(&mut r).unwrap();
        assert!(note.contains("`c` into `p`"), "{note}");
        assert_eq!(r.links.len(), 2);
        let i = &r.links.iter().find(|l| l.name == "p").unwrap().inertial;
        assert!((i.mass.value - 3.0).abs() < 1e-12);
        // Centre of mass at x = 1; the parts 1 m and 2 m from it.
        assert!(
            (i.origin.xyz.0[0] - 1.0).abs() < 1e-12,
            "{:?}",
            i.origin.xyz
        );
        let t = &i.inertia;
        // The child's tensor turned: diag(0.2, 0.1, 0.3). Parallel axes add 2·1² + 1·2² = 6
        // about y and z.
        let want = [1.0 + 0.2, 2.0 + 0.1 + 6.0, 3.0 + 0.3 + 6.0];
        for (got, want) in [t.ixx, t.iyy, t.izz].into_iter().zip(want) {
            assert!((got - want).abs() < 1e-9, "{t:?}");
        }
        assert!(
            t.ixy.abs() < 1e-9 && t.ixz.abs() < 1e-9 && t.iyz.abs() < 1e-9,
            "{t:?}"
        );
    }

    #[test]
    fn a_root_keeps_its_welded_child_and_later_joints_move_to_the_parent() {
        let mut r = robot(
            r#"<robot name="r"><link name="world"/><link name="base"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
            <link name="cover"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
            <link name="arm"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
            <joint name="mount" type="fixed"><parent link="world"/><child link="base"/></joint>
            <joint name="bolt" type="fixed"><parent link="base"/><child link="cover"/><origin xyz="0 0 0.5"/></joint>
            <joint name="elbow" type="revolute"><parent link="cover"/><child link="arm"/><origin xyz="0.1 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
            </robot>"#,
        );
        fuse_fixed_links(&mut r).unwrap();
        let names: Vec<&str> = r.links.iter().map(|l| l.name.as_str()).collect();
        assert_eq!(names, ["world", "base", "arm"]);
        let elbow = r.joints.iter().find(|j| j.name == "elbow").unwrap();
        assert_eq!(elbow.parent.link, "base");
        assert_eq!(elbow.origin.xyz.0, [0.1, 0.0, 0.5]);
    }
}

//! Inertias as exported by CAD tools, made usable: rounding residues (`-5e-20`) read as zero,
//! and principal moments of zero (a link modelled as a point or a line) raised to a small share
//! of the largest or of the mass, because a reduced-coordinate solver in `f32` cannot invert a mass matrix
//! with a zero direction.

use std::collections::HashMap;

use rapier3d::na::{Matrix3, Rotation3, SymmetricEigen};
use rapier3d_urdf::urdf_rs::{Inertia, JointType, Robot};

/// Negative diagonal entries up to this magnitude (kg·m²) are rounding residues, read as 0.
const RESIDUE: f64 = 1e-12;

/// The smallest principal moment a massive link keeps, as a share of its largest.
pub(super) const MIN_PRINCIPAL_SHARE: f64 = 1e-3;

/// And per kilogram of its mass (m²): a uniform sphere of radius 1.6 mm. A link exported as a
/// point mass (all moments about 1e-20) gets this much about every axis.
pub(super) const MIN_MOMENT_PER_KG: f64 = 1e-6;

/// The tensor as a symmetric matrix.
pub(super) fn matrix(i: &Inertia) -> Matrix3<f64> {
    Matrix3::new(
        i.ixx, i.ixy, i.ixz, //
        i.ixy, i.iyy, i.iyz, //
        i.ixz, i.iyz, i.izz,
    )
}

/// The URDF tensor of a symmetric matrix (its upper triangle).
pub(super) fn tensor(m: &Matrix3<f64>) -> Inertia {
    Inertia {
        ixx: m[(0, 0)],
        ixy: m[(0, 1)],
        ixz: m[(0, 2)],
        iyy: m[(1, 1)],
        iyz: m[(1, 2)],
        izz: m[(2, 2)],
    }
}

/// Expresses every link's inertia tensor in the frame of its centre of mass with the link's
/// axes (`I' = R·I·Rᵀ`, the `<inertial><origin rpy>` set to zero): `rapier3d-urdf` reads only
/// the translation of that origin, so a tensor given in rotated axes, as CAD exports write
/// them, would act about the wrong axes.
pub(super) fn to_link_axes(robot: &mut Robot) {
    for link in &mut robot.links {
        let origin = &mut link.inertial.origin;
        let [r, p, y] = origin.rpy.0;
        if r == 0.0 && p == 0.0 && y == 0.0 {
            continue;
        }
        let rot = Rotation3::from_euler_angles(r, p, y).into_inner();
        link.inertial.inertia = tensor(&(rot * matrix(&link.inertial.inertia) * rot.transpose()));
        origin.rpy = rapier3d_urdf::urdf_rs::Vec3([0.0; 3]);
    }
}

/// Fixes the links' inertias in place where the fix is unambiguous, one note per link changed.
/// Larger negative entries are left for validation to refuse.
pub(super) fn condition(robot: &mut Robot) -> Vec<String> {
    let mut notes = Vec::new();
    for link in &mut robot.links {
        let i = &mut link.inertial.inertia;
        let mut residues = Vec::new();
        for (name, v) in [
            ("ixx", &mut i.ixx),
            ("iyy", &mut i.iyy),
            ("izz", &mut i.izz),
        ] {
            if *v < 0.0 && *v >= -RESIDUE {
                residues.push(format!("{name} {v:e}"));
                *v = 0.0;
            }
        }
        if !residues.is_empty() {
            notes.push(format!(
                "link `{}`: inertia {} read as 0 (a rounding residue)",
                link.name,
                residues.join(", ")
            ));
        }
        // Massless links (frames) are merged away by the loader; NaN is refused later.
        let mass = link.inertial.mass.value;
        if mass.is_nan() || mass <= 0.0 {
            continue;
        }
        let m = matrix(i);
        // A negative moment about a frame axis is a sign error, not rounding: validation
        // refuses it rather than guess.
        if !m.iter().all(|v| v.is_finite()) || [i.ixx, i.iyy, i.izz].iter().any(|v| *v < 0.0) {
            continue;
        }
        let eig = SymmetricEigen::new(m);
        let moments = eig.eigenvalues;
        let largest = moments.max();
        let floor =
            (largest * MIN_PRINCIPAL_SHARE).max(link.inertial.mass.value * MIN_MOMENT_PER_KG);
        let Some(raised) = physical_moments([moments[0], moments[1], moments[2]], floor) else {
            continue;
        };
        let fixed = eig.eigenvectors
            * Matrix3::from_diagonal(&raised.into())
            * eig.eigenvectors.transpose();
        let why = if moments.min() < 0.0 || !triangle(moments.as_slice()) {
            "not the inertia of a solid body (a principal moment is negative, or one exceeds \
             the sum of the other two): the smallest moment raised until the largest equals \
             the sum of the other two, and to at least the floor"
        } else {
            "a moving body needs inertia about every axis: the smallest raised to the floor"
        };
        notes.push(format!(
            "link `{}`: principal moments of inertia {:.3e}, {:.3e}, {:.3e} kg·m² read as \
             {:.3e}, {:.3e}, {:.3e}: {why} ({floor:.3e}, the larger of {MIN_PRINCIPAL_SHARE} of \
             the largest and {MIN_MOMENT_PER_KG} m² per kg of its mass)",
            link.name, moments[0], moments[1], moments[2], raised[0], raised[1], raised[2]
        ));
        i.ixx = fixed[(0, 0)];
        i.iyy = fixed[(1, 1)];
        i.izz = fixed[(2, 2)];
        i.ixy = fixed[(0, 1)];
        i.ixz = fixed[(0, 2)];
        i.iyz = fixed[(1, 2)];
    }
    notes
}

/// Whether three principal moments satisfy the triangle inequality (each at most the sum of
/// the other two), as the moments of every solid body do; a relative slack of 1e-6 lets
/// rounding pass.
fn triangle(m: &[f64]) -> bool {
    let sum: f64 = m.iter().sum();
    m.iter().all(|&v| v <= (sum - v) * (1.0 + 1e-6) + 1e-30)
}

/// The principal moments a link is simulated with, or `None` when `moments` can stay: each
/// raised to `floor`, then, when the largest exceeds the sum of the other two (a tensor no solid
/// body has, with a negative moment as its extreme case), the smallest raised until it does
/// not. That is the least change that makes the tensor physical, and it keeps the two larger
/// moments and every axis. Comparable to MuJoCo's `balanceinertia`, which instead replaces the
/// three moments by their mean.
fn physical_moments(moments: [f64; 3], floor: f64) -> Option<[f64; 3]> {
    let mut m = moments.map(|v| v.max(floor));
    let mut order = [0, 1, 2];
    order.sort_by(|&a, &b| m[a].total_cmp(&m[b]));
    let [small, mid, large] = order;
    if !triangle(&m) {
        m[small] = m[small].max(m[large] - m[mid]);
    }
    (m != moments).then_some(m)
}

/// The loader note for links that have collision shapes but no mass: they are simulated with
/// the mass of their shapes at [`super::build::MASSLESS_SHAPE_DENSITY`] (see there).
pub(super) fn massless_shapes_note(robot: &Robot) -> Option<String> {
    let names: Vec<&str> = robot
        .links
        .iter()
        .filter(|l| l.inertial.mass.value == 0.0 && !l.collision.is_empty())
        .map(|l| l.name.as_str())
        .collect();
    let (first, rest) = (names.first()?, names.len() - 1);
    let more = if rest > 0 {
        format!(" and {rest} more")
    } else {
        String::new()
    };
    Some(format!(
        "link `{first}`{more}: collision shapes but no mass: simulated with the mass of the \
         shapes at {} kg/m³ (a massless link that touches something would take an unbounded \
         acceleration)",
        super::build::MASSLESS_SHAPE_DENSITY
    ))
}

/// Movable joints whose child link and everything below it has no mass and no collision shape
/// (a gripper frame exported as `<link name="l_gripper"/>`): they move nothing, and the loader
/// would drop them with their link, so they become fixed joints. One note each.
pub(super) fn fix_empty_joints(robot: &mut Robot) -> Vec<String> {
    let solid: HashMap<&str, bool> = robot
        .links
        .iter()
        .map(|l| {
            let has = l.inertial.mass.value > 0.0 || !l.collision.is_empty();
            (l.name.as_str(), has)
        })
        .collect();
    let mut children: HashMap<&str, Vec<&str>> = HashMap::new();
    for j in &robot.joints {
        children
            .entry(j.parent.link.as_str())
            .or_default()
            .push(j.child.link.as_str());
    }
    // Depth-first over the subtree, with a visit budget in case the file has a loop
    // (validation refuses loops later with its own message).
    let empty_below = |start: &str| {
        let mut todo = vec![start];
        let mut budget = robot.links.len() + 1;
        while let Some(l) = todo.pop() {
            budget = budget.saturating_sub(1);
            if budget == 0 || solid.get(l).copied().unwrap_or(false) {
                return false;
            }
            todo.extend(children.get(l).into_iter().flatten().copied());
        }
        true
    };
    let empty: Vec<bool> = robot
        .joints
        .iter()
        .map(|j| {
            matches!(
                j.joint_type,
                JointType::Revolute | JointType::Continuous | JointType::Prismatic
            ) && j.mimic.is_none()
                && solid.contains_key(j.child.link.as_str())
                && empty_below(&j.child.link)
        })
        .collect();
    let mut notes = Vec::new();
    for (j, e) in robot.joints.iter_mut().zip(empty) {
        if e {
            notes.push(format!(
                "joint `{}` moves link `{}`, which with everything below it has no mass and no \
                 collision shape: read as a fixed joint",
                j.name, j.child.link
            ));
            j.joint_type = JointType::Fixed;
        }
    }
    notes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tensor_in_turned_axes_is_read_in_the_links_axes() {
        // diag(1, 2, 3) in axes turned a quarter turn about z: diag(2, 1, 3) in the link's.
        let mut r = rapier3d_urdf::urdf_rs::read_from_string(
            r#"<robot name="r"><link name="l"><inertial><origin xyz="0.1 0 0" rpy="0 0 1.5707963267948966"/><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="2" iyz="0" izz="3"/></inertial></link></robot>"#,
        )
        .unwrap();
        to_link_axes(&mut r);
        let i = &r.links[0].inertial;
        assert_eq!(i.origin.rpy.0, [0.0; 3]);
        assert_eq!(i.origin.xyz.0, [0.1, 0.0, 0.0]);
        let t = &i.inertia;
        assert!(
            (t.ixx - 2.0).abs() < 1e-12 && (t.iyy - 1.0).abs() < 1e-12,
            "{t:?}"
        );
        assert!((t.izz - 3.0).abs() < 1e-12 && t.ixy.abs() < 1e-12, "{t:?}");
    }
}

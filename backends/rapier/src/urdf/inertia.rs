//! Inertias as exported by CAD tools, made usable: rounding residues (`-5e-20`) read as zero,
//! and principal moments of zero (a link modelled as a point or a line) raised to a small share
//! of the largest or of the mass, because a reduced-coordinate solver in `f32` cannot invert a mass matrix
//! with a zero direction.

use std::collections::HashMap;

use rapier3d::na::{Matrix3, SymmetricEigen};
use rapier3d_urdf::urdf_rs::{Inertia, JointType, Robot};

/// Negative diagonal entries up to this magnitude (kg·m²) are rounding residues, read as 0.
const RESIDUE: f64 = 1e-12;

/// The smallest principal moment a massive link keeps, as a share of its largest.
pub(super) const MIN_PRINCIPAL_SHARE: f64 = 1e-3;

/// And per kilogram of its mass (m²): a uniform sphere of radius 1.6 mm. A link exported as a
/// point mass (all moments about 1e-20) gets this much about every axis.
pub(super) const MIN_MOMENT_PER_KG: f64 = 1e-6;

fn matrix(i: &Inertia) -> Matrix3<f64> {
    Matrix3::new(
        i.ixx, i.ixy, i.ixz, //
        i.ixy, i.iyy, i.iyz, //
        i.ixz, i.iyz, i.izz,
    )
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
        if !m.iter().all(|v| v.is_finite()) {
            continue;
        }
        let eig = SymmetricEigen::new(m);
        let largest = eig.eigenvalues.max();
        let floor =
            (largest * MIN_PRINCIPAL_SHARE).max(link.inertial.mass.value * MIN_MOMENT_PER_KG);
        if eig.eigenvalues.min() >= floor {
            continue;
        }
        // A negative principal moment is not a residue to round: validation refuses it.
        if eig.eigenvalues.min() < -RESIDUE.max(largest * 1e-9) {
            continue;
        }
        let raised = eig.eigenvalues.map(|v| v.max(floor));
        let fixed =
            eig.eigenvectors * Matrix3::from_diagonal(&raised) * eig.eigenvectors.transpose();
        notes.push(format!(
            "link `{}`: principal moments of inertia {:.3e}, {:.3e}, {:.3e} kg·m², the smallest \
             raised to {floor:.3e} (the larger of {MIN_PRINCIPAL_SHARE} of the largest and \
             {MIN_MOMENT_PER_KG} m² per kg of its mass): a moving body needs inertia about every \
             axis",
            link.name, eig.eigenvalues[0], eig.eigenvalues[1], eig.eigenvalues[2]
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

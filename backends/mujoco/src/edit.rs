//! Applying [`TaskParams`] to a parsed model specification before it is compiled.
//!
//! Every perturbation that changes the model (gravity, joint damping, limb scaling) is written
//! into a freshly parsed [`MjSpec`] of the nominal file, and the spec is then compiled: masses,
//! inertias, bounding volumes and everything else MuJoCo derives are recomputed, so collisions stay
//! right and the perturbations are absolute (never cumulative). Actuator gains do not change the
//! model: they are collected here and applied to the control by the physics.

use mac_rl::physics::{Perturbation, PhysicsError, PhysicsResult, TaskParams};
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_editing::MjsBody;

const BACKEND: &str = "mujoco";

/// Writes the model-changing perturbations of `params` into `spec`.
///
/// Returns the actuator gains requested by [`Perturbation::ActuatorGain`] as `(index, gain)`
/// pairs, in order, for the caller to check against the compiled model's actuator count.
pub(crate) fn apply_to_spec(
    spec: &mut MjSpec,
    params: &TaskParams,
) -> PhysicsResult<Vec<(usize, f64)>> {
    let mut gains = Vec::new();
    for p in &params.perturbations {
        match p {
            Perturbation::Gravity { value } => {
                finite("gravity", value)?;
                spec.option_mut().gravity = *value;
            }
            Perturbation::ActuatorGain { index, gain } => {
                finite("actuator gain", &[*gain])?;
                gains.push((*index, *gain));
            }
            Perturbation::JointDamping { joint, damping } => {
                finite("joint damping", &[*damping])?;
                if *damping < 0.0 {
                    return Err(invalid(format!(
                        "damping {damping} of joint `{joint}` (must be >= 0)"
                    )));
                }
                let j = spec
                    .joint_mut(checked_name(joint)?)
                    .ok_or_else(|| unknown("joint", joint))?;
                // damping[0] is the linear coefficient; the higher polynomial terms stay as authored.
                j.damping_mut()[0] = *damping;
            }
            Perturbation::LimbScale { body, size, length } => {
                finite("limb scale", &[*size, *length])?;
                if *size <= 0.0 || *length <= 0.0 {
                    return Err(invalid(format!(
                        "limb scale size {size}, length {length} of body `{body}` (must be > 0)"
                    )));
                }
                let b = spec
                    .body_mut(checked_name(body)?)
                    .ok_or_else(|| unknown("body", body))?;
                scale_limb(b, *size, *length, true);
            }
            Perturbation::BodyMass { body, scale } => {
                finite("body mass scale", &[*scale])?;
                if *scale <= 0.0 {
                    return Err(invalid(format!(
                        "mass scale {scale} of body `{body}` (must be > 0)"
                    )));
                }
                let b = spec
                    .body_mut(checked_name(body)?)
                    .ok_or_else(|| unknown("body", body))?;
                scale_mass(b, *scale);
            }
            other => {
                return Err(PhysicsError::Unsupported {
                    backend: "mujoco",
                    what: format!("{other:?}"),
                });
            }
        }
    }
    Ok(gains)
}

/// Multiplies the mass and inertia of `body` alone by `scale`, whichever way the compiler takes
/// them: an explicit inertial (the body's own mass and inertia) and its geoms' masses or
/// densities (inertia from geoms) are all scaled, so both give the scaled body.
fn scale_mass(body: &mut MjsBody, scale: f64) {
    body.set_mass(body.mass() * scale);
    for v in body.inertia_mut() {
        *v *= scale;
    }
    for v in body.fullinertia_mut() {
        if v.is_finite() {
            *v *= scale;
        }
    }
    for geom in body.geom_iter_mut(false) {
        // A geom with a mass of its own ignores its density.
        if geom.mass().is_finite() && geom.mass() > 0.0 {
            geom.set_mass(geom.mass() * scale);
        }
        geom.set_density(geom.density() * scale);
    }
}

/// Scales the geometry of `body` and its descendants.
///
/// Radii and cross-section sizes are multiplied by `size`; lengths along the limb (capsule and
/// cylinder half-lengths, `fromto` end points, geom/joint/site positions and child body offsets)
/// by `length`. The limb's root keeps its own position in its parent, so the limb stays attached
/// where it was and shrinks towards that point.
fn scale_limb(body: &mut MjsBody, size: f64, length: f64, is_root: bool) {
    if !is_root {
        for v in body.pos_mut() {
            *v *= length;
        }
    }
    for geom in body.geom_iter_mut(false) {
        let is_fromto = geom.fromto().iter().all(|v| v.is_finite());
        if is_fromto {
            // The compiler derives pos, orientation and half-length from fromto.
            for v in geom.fromto_mut() {
                *v *= length;
            }
        } else {
            for v in geom.pos_mut() {
                *v *= length;
            }
        }
        let kind = geom.type_();
        let s = geom.size_mut();
        match kind {
            MjtGeomBase::mjGEOM_CAPSULE | MjtGeomBase::mjGEOM_CYLINDER => {
                s[0] *= size;
                if !is_fromto {
                    s[1] *= length;
                }
            }
            MjtGeomBase::mjGEOM_SPHERE => s[0] *= size,
            // Boxes and ellipsoids have no preferred axis: every half-size scales with `size`.
            _ => {
                for v in s.iter_mut() {
                    *v *= size;
                }
            }
        }
    }
    for joint in body.joint_iter_mut(false) {
        for v in joint.pos_mut() {
            *v *= length;
        }
    }
    for site in body.site_iter_mut(false) {
        for v in site.pos_mut() {
            *v *= length;
        }
    }
    for child in body.body_iter_mut() {
        scale_limb(child, size, length, false);
    }
}

fn finite(what: &'static str, values: &[f64]) -> PhysicsResult<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(PhysicsError::NonFinite { what, index }),
        None => Ok(()),
    }
}

/// mujoco-rs panics on names with an interior NUL; no model element can have one.
fn checked_name(name: &str) -> PhysicsResult<&str> {
    if name.contains('\0') {
        Err(PhysicsError::UnknownName {
            kind: "element",
            name: name.escape_default().to_string(),
        })
    } else {
        Ok(name)
    }
}

fn unknown(kind: &'static str, name: &str) -> PhysicsError {
    PhysicsError::UnknownName {
        kind,
        name: name.to_string(),
    }
}

fn invalid(what: String) -> PhysicsError {
    PhysicsError::Unsupported {
        backend: BACKEND,
        what,
    }
}

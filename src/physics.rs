//! The engine-facing contract: [`Physics`], its errors and the perturbations a task applies.
//!
//! A backend (MuJoCo, Rapier, the toy point mass of [`crate::testing`]) implements [`Physics`]
//! once; every [`crate::task::Task`] is written against this trait only, so the same task runs on
//! every engine. The trait is object safe: tasks see `&dyn Physics`.

use std::any::Any;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

/// Errors raised by a physics backend.
#[derive(Debug, thiserror::Error)]
pub enum PhysicsError {
    /// The state became non-finite or left the backend's stability bounds.
    #[error("simulation diverged at t = {time:.4} s: {reason}")]
    Diverged {
        /// Simulation time when the divergence was detected.
        time: f64,
        /// What was out of bounds.
        reason: String,
    },
    /// The engine cannot apply this perturbation or answer this query.
    #[error("unsupported by the {backend} backend: {what}")]
    Unsupported {
        /// Backend name.
        backend: &'static str,
        /// What was asked.
        what: String,
    },
    /// A name (body, joint, geom, actuator) that the model does not have.
    #[error("unknown {kind} `{name}` in the model")]
    UnknownName {
        /// "body", "joint", "geom", "actuator".
        kind: &'static str,
        /// The name asked for.
        name: String,
    },
    /// A slice of the wrong length was given.
    #[error("{what}: expected length {expected}, got {got}")]
    Length {
        /// Which argument.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A non-finite value was given where a finite one is required.
    #[error("{what} contains a non-finite value at index {index}")]
    NonFinite {
        /// Which argument.
        what: &'static str,
        /// First offending index.
        index: usize,
    },
    /// The model file could not be read or compiled.
    #[error("model {path}: {message}")]
    Model {
        /// The file (or `<string>`).
        path: String,
        /// What is wrong with it.
        message: String,
    },
    /// A snapshot from another backend or model was given to `restore`.
    #[error("snapshot does not belong to this physics instance")]
    ForeignSnapshot,
}

/// Result alias for physics calls.
pub type PhysicsResult<T> = Result<T, PhysicsError>;

/// An opaque saved state of a [`Physics`], restored with [`Physics::restore`].
///
/// Backends put whatever they need inside (MuJoCo: the full `mjSTATE_INTEGRATION` vector;
/// Rapier: cloned body and joint sets). Cloning is cheap (shared pointer).
#[derive(Clone)]
pub struct Snapshot(Arc<dyn Any + Send + Sync>);

impl Snapshot {
    /// Wraps a backend-specific state.
    pub fn new<T: Any + Send + Sync>(state: T) -> Self {
        Self(Arc::new(state))
    }

    /// The backend-specific state, if it is of type `T`.
    pub fn downcast_ref<T: Any>(&self) -> Option<&T> {
        self.0.downcast_ref::<T>()
    }
}

impl std::fmt::Debug for Snapshot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Snapshot(..)")
    }
}

/// One perturbation of the nominal model that defines a meta-task.
///
/// Perturbations are absolute with respect to the nominal model: applying a new
/// [`TaskParams`] first undoes the previous one.
///
/// The enum is `#[non_exhaustive]`: a backend matches the kinds it implements and answers
/// [`PhysicsError::Unsupported`] for the rest, so new kinds do not break it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
#[non_exhaustive]
pub enum Perturbation {
    /// World gravity vector in m/s².
    Gravity {
        /// (x, y, z) in m/s², Z up.
        value: [f64; 3],
    },
    /// Multiply actuator `index`'s control by `gain` (0 blocks it, negative reverses it).
    ActuatorGain {
        /// Actuator index in the backend's actuator order.
        index: usize,
        /// Multiplier applied to the control.
        gain: f64,
    },
    /// Set the viscous damping of a named joint (N·m·s/rad or N·s/m).
    JointDamping {
        /// Joint name.
        joint: String,
        /// New damping coefficient.
        damping: f64,
    },
    /// Scale the geometry of a body and its descendants (a "limb").
    LimbScale {
        /// Root body of the limb.
        body: String,
        /// Scale of the geoms' radii and sizes.
        size: f64,
        /// Scale of the limb's lengths (geom extents along the limb and child offsets);
        /// 1.0 keeps the lengths.
        length: f64,
    },
    /// Multiply the mass (and with it the rotational inertia) of one body, not its descendants.
    BodyMass {
        /// Body name.
        body: String,
        /// Factor on the body's mass and inertia (> 0).
        scale: f64,
    },
    /// A named value only some backend understands (a friction coefficient, a motor constant):
    /// the backend that knows `name` applies it, every other one answers `Unsupported`.
    Custom {
        /// What the value sets, in the backend's own vocabulary.
        name: String,
        /// The value.
        value: f64,
    },
}

/// The parameters of one meta-task: a list of perturbations of the nominal model.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TaskParams {
    /// Perturbations, applied in order to the nominal model.
    pub perturbations: Vec<Perturbation>,
}

impl TaskParams {
    /// The nominal model (no perturbation).
    pub fn nominal() -> Self {
        Self::default()
    }

    /// Adds a perturbation (builder style).
    pub fn with(mut self, p: Perturbation) -> Self {
        self.perturbations.push(p);
        self
    }

    /// The gravity this task sets, if any (the last one wins).
    pub fn gravity(&self) -> Option<[f64; 3]> {
        self.perturbations.iter().rev().find_map(|p| match p {
            Perturbation::Gravity { value } => Some(*value),
            _ => None,
        })
    }

    /// Per-actuator gains for `n` actuators (1.0 where the task sets none; the last setting
    /// of an index wins). An index at or beyond `n` is [`PhysicsError::UnknownName`], the
    /// answer [`Physics::apply`] gives for it.
    pub fn actuator_gains(&self, n: usize) -> PhysicsResult<Vec<f64>> {
        let mut g = vec![1.0; n];
        for p in &self.perturbations {
            if let Perturbation::ActuatorGain { index, gain } = p {
                *g.get_mut(*index)
                    .ok_or_else(|| unknown_actuator(*index, n))? = *gain;
            }
        }
        Ok(g)
    }
}

/// The error for actuator `index` of a model with `n` actuators.
pub fn unknown_actuator(index: usize, n: usize) -> PhysicsError {
    PhysicsError::UnknownName {
        kind: "actuator",
        name: format!("index {index} (the model has {n} actuators)"),
    }
}

/// A physics engine instance holding one robot model and its state.
///
/// Generalised coordinates follow the backend's own convention (MuJoCo's `qpos`/`qvel`;
/// free joints as position + unit quaternion `w, x, y, z` in `qpos` and linear + angular
/// velocity in `qvel`). Tasks that should run on several backends use the same robot
/// structure on each, so the layouts agree.
///
/// # Contract
/// Every backend keeps these rules; [`crate::testing::check_physics`] checks them (one rule per
/// point, each decided once for all backends):
/// - **State.** The dynamic state is `qpos`, `qvel`, the control vector and `time`, plus
///   whatever the engine keeps between steps (actuator activations, warm-start accelerations,
///   applied forces, solver caches): its *hidden state*. Two instances of the same model and
///   [`TaskParams`] in the same state that receive the same calls give the same results.
/// - **Controls.** [`Physics::set_control`] refuses a vector of the wrong length
///   ([`PhysicsError::Length`]) or with a non-finite value ([`PhysicsError::NonFinite`]). The
///   physics applies each control clamped to the actuator's own control range when the model
///   declares one (MuJoCo's `ctrlrange`, the toy's `[-1, 1]`), *then* multiplied by its
///   [`Perturbation::ActuatorGain`]: a gain scales what the motor delivers. Clamping to a
///   task's action bounds is [`ControlEnv`](crate::env::ControlEnv)'s job, not the physics'.
/// - **Stepping.** `step(n)` is exactly `n` calls of `step(1)` (same state, same bits) and
///   advances `time` by `n · timestep`; `step(0)` changes nothing. It never returns `Ok` with a
///   non-finite `qpos` or `qvel`: that is [`PhysicsError::Diverged`]. A backend may report
///   divergence earlier, at bounds of its own that it documents (toy: any component beyond
///   1e6; Rapier: its watchdog; MuJoCo: its own bad-position/velocity/acceleration warnings).
/// - **`set_state`** sets `qpos` and `qvel`, zeroes the controls and the hidden state (nothing
///   of the earlier motion leaks: stepping afterwards equals stepping a fresh instance put in
///   the same state with zero control) and recomputes derived quantities. It keeps `time` and
///   the applied perturbation.
/// - **`reset`** returns to `qpos0`, zero velocity, zero control, cleared hidden state and
///   `time = 0`, keeping the applied perturbation.
/// - **Snapshots.** [`Physics::snapshot`] saves the whole dynamic state (hidden state and time
///   included); [`Physics::restore`] on the same instance brings it back, so the steps that
///   follow repeat bit for bit. A snapshot belongs to the model it was taken on: once an
///   [`Physics::apply`] has changed [`Physics::model_hash`], restoring it is
///   [`PhysicsError::ForeignSnapshot`] (after re-applying the same parameters it restores
///   again), as is a snapshot of another backend.
/// - **Perturbations.** [`Physics::apply`] replaces every earlier perturbation (perturbations
///   are absolute with respect to the nominal model) and then resets. A perturbation the
///   engine cannot do is [`PhysicsError::Unsupported`]; a name the model lacks, or an
///   actuator index at or beyond [`Physics::n_actuators`], is [`PhysicsError::UnknownName`]
///   (`kind` "body", "joint" or "actuator"). A refused `apply` leaves the model, its hash and
///   its state as they were. Each supported perturbation changes the dynamics.
/// - **Gravity** ([`Perturbation::Gravity`]) is the world gravity vector in the world frame,
///   Z up. A planar engine acts with its components along the axes of its plane and ignores
///   the others (the toy point mass moves in x-y: it takes x and y).
/// - **`model_hash`** is a function of the nominal model and the applied [`TaskParams`] only:
///   equal on every instance built from them, in every process and run of the same build (no
///   addresses, seeds or hash-map order), different after an `apply` that changes the
///   dynamics, and unchanged by stepping, `set_state`, `reset` and `restore`.
pub trait Physics: Send {
    /// Short backend name ("mujoco", "rapier", "toy"), used in error messages.
    fn backend(&self) -> &'static str;
    /// Physics time step in seconds.
    fn timestep(&self) -> f64;
    /// Simulation time in seconds since the last reset (kept by `set_state`, restored by
    /// `restore`).
    fn time(&self) -> f64;
    /// Number of actuators (length of the control vector).
    fn n_actuators(&self) -> usize;
    /// Sets the control vector, applied on every following substep until changed: each
    /// component clamped to the actuator's own range (if the model has one), then multiplied
    /// by its [`Perturbation::ActuatorGain`].
    fn set_control(&mut self, ctrl: &[f64]) -> PhysicsResult<()>;
    /// Advances `n_substeps` physics steps: exactly `n_substeps` calls of `step(1)`. A
    /// non-finite state, or one beyond the backend's documented bounds, is
    /// [`PhysicsError::Diverged`].
    fn step(&mut self, n_substeps: usize) -> PhysicsResult<()>;
    /// Generalised positions.
    fn qpos(&self) -> Vec<f64>;
    /// Generalised velocities.
    fn qvel(&self) -> Vec<f64>;
    /// The model's nominal generalised positions (MuJoCo's `qpos0`).
    fn qpos0(&self) -> Vec<f64>;
    /// Sets generalised positions and velocities, zeroes the controls and the hidden state
    /// (activations, warm starts, applied forces: whatever the engine carries between steps),
    /// and recomputes derived quantities; `time` and the perturbation are kept.
    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> PhysicsResult<()>;
    /// Resets to the nominal state (`qpos0`, zero velocity, zero control, time 0), keeping the
    /// perturbation.
    fn reset(&mut self) -> PhysicsResult<()>;
    /// World position of a named body's frame ([`PhysicsError::UnknownName`] for a name the
    /// model lacks).
    fn body_position(&self, name: &str) -> PhysicsResult<[f64; 3]>;
    /// World orientation of a named body as a unit quaternion `w, x, y, z`.
    fn body_orientation(&self, name: &str) -> PhysicsResult<[f64; 4]>;
    /// World linear velocity of a named body's frame.
    fn body_linear_velocity(&self, name: &str) -> PhysicsResult<[f64; 3]>;
    /// Saves the full dynamic state, hidden state and time included.
    fn snapshot(&self) -> Snapshot;
    /// Restores a state saved by [`Physics::snapshot`] on this instance under the same
    /// [`Physics::model_hash`]; anything else is [`PhysicsError::ForeignSnapshot`].
    fn restore(&mut self, snapshot: &Snapshot) -> PhysicsResult<()>;
    /// Applies a meta-task's perturbations to the nominal model (replacing earlier ones) and
    /// resets. Returns [`PhysicsError::Unsupported`] for perturbations the engine cannot do and
    /// [`PhysicsError::UnknownName`] for names or actuator indices the model lacks, leaving
    /// the model as it was.
    fn apply(&mut self, params: &TaskParams) -> PhysicsResult<()>;
    /// A stable hash of the model as compiled after the current perturbation (for provenance):
    /// see the contract above for what it is stable across.
    fn model_hash(&self) -> u64;
    /// The model's quantities as the engine compiled them after the current perturbation, for
    /// comparing one robot on two engines; `None` (the default) for an engine that does not
    /// describe its model.
    fn model_quantities(&self) -> Option<ModelQuantities> {
        None
    }
}

/// A robot's model as an engine compiled it ([`Physics::model_quantities`]): what has to agree
/// for one robot to behave alike on two engines. SI units: kg, kg·m², m or rad, N·m·s/rad or
/// N·s/m.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ModelQuantities {
    /// The physics time step, s.
    pub timestep: f64,
    /// Solver sub-steps the engine takes inside one time step (1 when it takes none).
    pub engine_substeps: usize,
    /// World gravity, m/s².
    pub gravity: [f64; 3],
    /// Every body (link) with mass, in model order.
    pub bodies: Vec<BodyQuantities>,
    /// Every hinge or slide joint, in model order.
    pub joints: Vec<JointQuantities>,
    /// Every actuator, in control order.
    pub actuators: Vec<ActuatorQuantities>,
    /// Each collision shape's sliding friction coefficient, named by its body, in model order.
    pub friction: Vec<(String, f64)>,
}

/// One body of [`ModelQuantities`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BodyQuantities {
    /// The body's (link's) name.
    pub name: String,
    /// Mass, kg.
    pub mass: f64,
    /// Principal moments of inertia about the centre of mass, ascending, kg·m².
    pub inertia: [f64; 3],
}

/// One joint of [`ModelQuantities`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointQuantities {
    /// The joint's name.
    pub name: String,
    /// Position limits (`None`: unlimited).
    pub range: Option<[f64; 2]>,
    /// Viscous damping.
    pub damping: f64,
    /// Armature (rotor inertia added to the joint's own), kg·m² or kg.
    pub armature: f64,
    /// Spring stiffness towards the joint's reference position.
    pub stiffness: f64,
}

/// One actuator of [`ModelQuantities`].
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ActuatorQuantities {
    /// The joint it drives.
    pub joint: String,
    /// Gear: torque or force per unit of control.
    pub gear: f64,
    /// Control range.
    pub ctrl_range: [f64; 2],
}

/// Checks that `values` has length `expected` and is finite.
pub fn check_vector(what: &'static str, values: &[f64], expected: usize) -> PhysicsResult<()> {
    if values.len() != expected {
        return Err(PhysicsError::Length {
            what,
            expected,
            got: values.len(),
        });
    }
    if let Some(index) = values.iter().position(|v| !v.is_finite()) {
        return Err(PhysicsError::NonFinite { what, index });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn later_gain_wins_and_out_of_range_is_refused() {
        let p = TaskParams::nominal()
            .with(Perturbation::ActuatorGain {
                index: 1,
                gain: 0.0,
            })
            .with(Perturbation::ActuatorGain {
                index: 1,
                gain: -1.0,
            });
        assert_eq!(p.actuator_gains(3).unwrap(), vec![1.0, -1.0, 1.0]);
        let far = p.with(Perturbation::ActuatorGain {
            index: 9,
            gain: 0.0,
        });
        assert!(matches!(
            far.actuator_gains(3),
            Err(PhysicsError::UnknownName {
                kind: "actuator",
                ..
            })
        ));
    }

    #[test]
    fn params_round_trip_through_toml() {
        let p = TaskParams::nominal()
            .with(Perturbation::Gravity {
                value: [0.0, 0.0, -3.0],
            })
            .with(Perturbation::LimbScale {
                body: "leg".into(),
                size: 0.5,
                length: 1.0,
            });
        let text = toml::to_string(&p).expect("serialise");
        let back: TaskParams = toml::from_str(&text).expect("parse");
        assert_eq!(p, back);
        assert_eq!(back.gravity(), Some([0.0, 0.0, -3.0]));
    }

    #[test]
    fn check_vector_reports_length_and_nan() {
        assert!(matches!(
            check_vector("ctrl", &[0.0], 2),
            Err(PhysicsError::Length {
                expected: 2,
                got: 1,
                ..
            })
        ));
        assert!(matches!(
            check_vector("ctrl", &[0.0, f64::NAN], 2),
            Err(PhysicsError::NonFinite { index: 1, .. })
        ));
        assert!(check_vector("ctrl", &[0.0, 1.0], 2).is_ok());
    }
}

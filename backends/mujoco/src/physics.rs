//! [`MujocoPhysics`]: the [`Physics`] contract over one MuJoCo model and its data.

use std::cell::{Cell, RefCell};
use std::path::{Path, PathBuf};

use mac_rl::physics::{
    ActuatorQuantities, BodyQuantities, JointQuantities, ModelQuantities, Physics, PhysicsError,
    PhysicsResult, Snapshot, TaskParams, check_vector, unknown_actuator,
};
use mujoco_rs::mujoco_c;
use mujoco_rs::prelude::*;

use crate::edit::apply_to_spec;

const BACKEND: &str = "mujoco";

/// MuJoCo's `mjSTATE_INTEGRATION`: everything `mj_step` reads, so a restored state replays
/// bit-exactly (time, qpos, qvel, act, warm start, controls, applied forces, mocap, user data).
const STATE_SPEC: u32 = MjtState::mjSTATE_INTEGRATION as u32;

/// The MuJoCo version the bindings were generated for.
pub const MUJOCO_VERSION: &str = "3.17.0";

/// The owned MuJoCo data together with its compiled model.
type Data = MjData<Box<MjModel>>;

/// Where the nominal model comes from; re-parsed on every [`Physics::apply`].
#[derive(Debug, Clone)]
enum Source {
    File(PathBuf),
    Xml { xml: String, label: String },
}

impl Source {
    fn label(&self) -> String {
        match self {
            Source::File(p) => p.display().to_string(),
            Source::Xml { label, .. } => label.clone(),
        }
    }
}

/// A saved [`MujocoPhysics`] state.
struct MujocoState {
    /// [`Physics::model_hash`] of the model the state was taken on.
    model_hash: u64,
    /// `mj_getState(mjSTATE_INTEGRATION)`.
    state: Box<[f64]>,
}

/// A MuJoCo model (MJCF) and its simulation state, implementing [`Physics`].
///
/// - [`Physics::apply`] re-parses the nominal MJCF, writes the perturbations into the model
///   specification and recompiles it (see the crate documentation), so each task is exact and
///   absolute. Actuator gains multiply the control in [`Physics::set_control`].
/// - [`Physics::step`] runs `mj_step` `n` times and reports [`PhysicsError::Diverged`] when MuJoCo
///   flags a bad position, velocity or acceleration (MuJoCo then resets the data itself, and the
///   step stops there; the error's time is the one that substep reached) or the state is not
///   finite.
/// - Body queries bring the kinematics up to date lazily: after `mj_step`, MuJoCo's body poses
///   describe the state *before* the last integration, so the first query after a step runs
///   `mj_kinematics` (and `mj_comPos`, `mj_comVel`) on the current state. Tasks that observe only
///   `qpos`/`qvel` pay nothing for this.
pub struct MujocoPhysics {
    source: Source,
    data: RefCell<Data>,
    /// The body poses and velocities in `data` lag the state (see the type docs).
    kinematics_stale: Cell<bool>,
    /// Per-actuator control multipliers of the current task.
    gains: Vec<f64>,
    params: TaskParams,
    hash: u64,
    nq: usize,
    nv: usize,
    nu: usize,
}

impl std::fmt::Debug for MujocoPhysics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MujocoPhysics")
            .field("model", &self.source.label())
            .field("nq", &self.nq)
            .field("nv", &self.nv)
            .field("nu", &self.nu)
            .field("params", &self.params)
            .finish_non_exhaustive()
    }
}

impl MujocoPhysics {
    /// Loads and compiles an MJCF file (the nominal model, no perturbation).
    ///
    /// A missing, unreadable, malformed or uncompilable file is a [`PhysicsError::Model`] naming
    /// the file. The file is parsed again on each [`Physics::apply`], so assets it references by
    /// relative path resolve as usual; it must stay in place.
    pub fn from_file(path: impl AsRef<Path>) -> PhysicsResult<Self> {
        let path = path.as_ref().to_path_buf();
        let label = path.display().to_string();
        match std::fs::metadata(&path) {
            Ok(m) if m.is_file() => {}
            Ok(_) => return Err(model_error(&label, "is not a file")),
            Err(e) => return Err(model_error(&label, format!("cannot be read: {e}"))),
        }
        if path.to_str().is_none_or(|s| s.contains('\0')) {
            return Err(model_error(
                &label,
                "path is not valid UTF-8 or contains a NUL byte",
            ));
        }
        Self::new(Source::File(path))
    }

    /// Compiles an MJCF document held in memory; `label` names it in error messages.
    ///
    /// The document may not reference other files (meshes, includes) by relative path.
    pub fn from_xml_string(
        xml: impl Into<String>,
        label: impl Into<String>,
    ) -> PhysicsResult<Self> {
        Self::new(Source::Xml {
            xml: xml.into(),
            label: label.into(),
        })
    }

    fn new(source: Source) -> PhysicsResult<Self> {
        check_library(&source.label())?;
        let params = TaskParams::nominal();
        let (data, gains, hash) = build(&source, &params)?;
        let (nq, nv, nu) = sizes(data.model());
        let mut physics = Self {
            source,
            data: RefCell::new(data),
            kinematics_stale: Cell::new(true),
            gains,
            params,
            hash,
            nq,
            nv,
            nu,
        };
        physics.reset()?;
        Ok(physics)
    }

    /// The file or label of the nominal model.
    pub fn model_label(&self) -> String {
        self.source.label()
    }

    /// The task parameters in force.
    pub fn params(&self) -> &TaskParams {
        &self.params
    }

    /// The per-actuator control multipliers in force (1 where the task sets none).
    pub fn actuator_gains(&self) -> &[f64] {
        &self.gains
    }

    /// Runs `f` on the MuJoCo data and model (read only), for queries this type does not wrap.
    /// The body poses in it may lag the state by one substep after [`Physics::step`]; call
    /// [`MujocoPhysics::refresh_kinematics`] first when that matters. `f` must not call back into
    /// this physics (the nested borrow of the data would panic).
    pub fn with_data<R>(&self, f: impl FnOnce(&MjData<Box<MjModel>>) -> R) -> R {
        f(&self.data.borrow())
    }

    /// Runs `f` on the MuJoCo data for the renderer, which needs it mutable for scene updates
    /// that write only derived quantities.
    #[cfg(feature = "render")]
    pub(crate) fn with_data_mut<R>(&self, f: impl FnOnce(&mut MjData<Box<MjModel>>) -> R) -> R {
        f(&mut self.data.borrow_mut())
    }

    /// Brings body poses and velocities up to date with the current `qpos`/`qvel`.
    pub fn refresh_kinematics(&self) {
        if self.kinematics_stale.get() {
            let mut d = self.data.borrow_mut();
            d.kinematics();
            d.com_pos();
            d.com_vel();
            self.kinematics_stale.set(false);
        }
    }

    /// The world gravity of the compiled model.
    pub fn gravity(&self) -> [f64; 3] {
        self.data.borrow().model().opt().gravity
    }

    /// Size parameters of a named geom as compiled (capsule: radius, half-length).
    pub fn geom_size(&self, name: &str) -> PhysicsResult<[f64; 3]> {
        let id = self.id(MjtObjBase::mjOBJ_GEOM, "geom", name)?;
        Ok(self.data.borrow().model().geom_size()[id])
    }

    /// Names of the geoms attached to a named body (not its descendants), in model order.
    pub fn body_geoms(&self, name: &str) -> PhysicsResult<Vec<String>> {
        let id = self.id(MjtObjBase::mjOBJ_BODY, "body", name)?;
        let d = self.data.borrow();
        let m = d.model();
        Ok((0..m.ffi().ngeom as usize)
            .filter(|&g| m.geom_bodyid()[g] as usize == id)
            .map(|g| {
                m.id_to_name(MjtObjBase::mjOBJ_GEOM, g)
                    .unwrap_or_default()
                    .to_string()
            })
            .collect())
    }

    /// Names of all geoms in model order (unnamed geoms as empty strings).
    pub fn geom_names(&self) -> Vec<String> {
        let d = self.data.borrow();
        let m = d.model();
        (0..m.ffi().ngeom as usize)
            .map(|g| {
                m.id_to_name(MjtObjBase::mjOBJ_GEOM, g)
                    .unwrap_or_default()
                    .to_string()
            })
            .collect()
    }

    /// Mass of a named body as compiled.
    pub fn body_mass(&self, name: &str) -> PhysicsResult<f64> {
        let id = self.id(MjtObjBase::mjOBJ_BODY, "body", name)?;
        Ok(self.data.borrow().model().body_mass()[id])
    }

    /// Viscous damping of a named single-dof joint (hinge or slide) as compiled.
    pub fn joint_damping(&self, name: &str) -> PhysicsResult<f64> {
        let id = self.id(MjtObjBase::mjOBJ_JOINT, "joint", name)?;
        let d = self.data.borrow();
        let m = d.model();
        let dof = m.jnt_dofadr()[id];
        if dof < 0 {
            return Err(PhysicsError::Unsupported {
                backend: BACKEND,
                what: format!("joint `{name}` has no degree of freedom"),
            });
        }
        Ok(m.dof_damping()[dof as usize])
    }

    /// Index of a named joint's first coordinate in `qpos`.
    pub fn joint_qpos_index(&self, name: &str) -> PhysicsResult<usize> {
        let id = self.id(MjtObjBase::mjOBJ_JOINT, "joint", name)?;
        Ok(self.data.borrow().model().jnt_qposadr()[id] as usize)
    }

    /// Index of a named joint's first coordinate in `qvel`.
    pub fn joint_qvel_index(&self, name: &str) -> PhysicsResult<usize> {
        let id = self.id(MjtObjBase::mjOBJ_JOINT, "joint", name)?;
        Ok(self.data.borrow().model().jnt_dofadr()[id] as usize)
    }

    /// Actuator force output of the last step (torque or force along the transmission).
    pub fn actuator_force(&self) -> Vec<f64> {
        self.data.borrow().actuator_force().to_vec()
    }

    fn id(&self, kind: MjtObjBase, label: &'static str, name: &str) -> PhysicsResult<usize> {
        let unknown = || PhysicsError::UnknownName {
            kind: label,
            name: name.to_string(),
        };
        if name.contains('\0') {
            return Err(unknown());
        }
        self.data
            .borrow()
            .model()
            .name_to_id(kind, name)
            .ok_or_else(unknown)
    }

    fn body_id(&self, name: &str) -> PhysicsResult<usize> {
        self.id(MjtObjBase::mjOBJ_BODY, "body", name)
    }

    /// Counts of the warnings that mean an unstable simulation.
    fn instability_counts(d: &Data) -> [i32; 3] {
        let w = d.warning();
        [
            w[MjtWarning::mjWARN_BADQPOS as usize].number,
            w[MjtWarning::mjWARN_BADQVEL as usize].number,
            w[MjtWarning::mjWARN_BADQACC as usize].number,
        ]
    }
}

impl Physics for MujocoPhysics {
    fn backend(&self) -> &'static str {
        BACKEND
    }

    fn timestep(&self) -> f64 {
        self.data.borrow().model().opt().timestep
    }

    fn time(&self) -> f64 {
        self.data.borrow().time()
    }

    fn n_actuators(&self) -> usize {
        self.nu
    }

    fn set_control(&mut self, ctrl: &[f64]) -> PhysicsResult<()> {
        check_vector("control", ctrl, self.nu)?;
        let d = self.data.get_mut();
        for ((c, a), g) in d.ctrl_mut().iter_mut().zip(ctrl).zip(&self.gains) {
            *c = a * g;
        }
        Ok(())
    }

    fn step(&mut self, n_substeps: usize) -> PhysicsResult<()> {
        let d = self.data.get_mut();
        self.kinematics_stale.set(true);
        const WHAT: [&str; 3] = ["position", "velocity", "acceleration"];
        for _ in 0..n_substeps {
            // Checked after every substep: MuJoCo resets the state (time included) when it
            // finds a bad one, so the time of the divergence is the one reached by this substep.
            let before = Self::instability_counts(d);
            let reached = d.time() + d.model().opt().timestep;
            d.step();
            let after = Self::instability_counts(d);
            if let Some(k) = (0..3).find(|&k| after[k] > before[k]) {
                let w = d.warning();
                let code = [
                    MjtWarning::mjWARN_BADQPOS,
                    MjtWarning::mjWARN_BADQVEL,
                    MjtWarning::mjWARN_BADQACC,
                ][k];
                let dof = w[code as usize].lastinfo;
                return Err(PhysicsError::Diverged {
                    time: reached,
                    reason: format!(
                        "MuJoCo found a NaN, infinite or huge {} at dof {dof} and reset the state",
                        WHAT[k]
                    ),
                });
            }
        }
        let bad = d.qpos().iter().chain(d.qvel()).position(|v| !v.is_finite());
        if let Some(i) = bad {
            return Err(PhysicsError::Diverged {
                time: d.time(),
                reason: format!("state component {i} is not finite"),
            });
        }
        Ok(())
    }

    fn qpos(&self) -> Vec<f64> {
        self.data.borrow().qpos().to_vec()
    }

    fn qvel(&self) -> Vec<f64> {
        self.data.borrow().qvel().to_vec()
    }

    fn qpos0(&self) -> Vec<f64> {
        self.data.borrow().model().qpos0().to_vec()
    }

    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> PhysicsResult<()> {
        check_vector("qpos", qpos, self.nq)?;
        check_vector("qvel", qvel, self.nv)?;
        let d = self.data.get_mut();
        d.qpos_mut().copy_from_slice(qpos);
        d.qvel_mut().copy_from_slice(qvel);
        // Nothing of the previous motion may leak into the new state.
        d.ctrl_mut().fill(0.0);
        d.act_mut().fill(0.0);
        d.qacc_warmstart_mut().fill(0.0);
        d.qfrc_applied_mut().fill(0.0);
        for f in d.xfrc_applied_mut() {
            *f = [0.0; 6];
        }
        d.forward();
        self.kinematics_stale.set(false);
        Ok(())
    }

    fn reset(&mut self) -> PhysicsResult<()> {
        let d = self.data.get_mut();
        d.reset();
        d.forward();
        self.kinematics_stale.set(false);
        Ok(())
    }

    fn body_position(&self, name: &str) -> PhysicsResult<[f64; 3]> {
        let id = self.body_id(name)?;
        self.refresh_kinematics();
        Ok(self.data.borrow().xpos()[id])
    }

    fn body_orientation(&self, name: &str) -> PhysicsResult<[f64; 4]> {
        let id = self.body_id(name)?;
        self.refresh_kinematics();
        Ok(self.data.borrow().xquat()[id])
    }

    fn body_linear_velocity(&self, name: &str) -> PhysicsResult<[f64; 3]> {
        let id = self.body_id(name)?;
        self.refresh_kinematics();
        // XBODY: the velocity at the body frame's origin (BODY would give the centre of mass),
        // in world orientation; the result is (angular, linear).
        let v = self
            .data
            .borrow()
            .object_velocity(MjtObjBase::mjOBJ_XBODY, id, false);
        Ok([v[3], v[4], v[5]])
    }

    fn snapshot(&self) -> Snapshot {
        Snapshot::new(MujocoState {
            model_hash: self.hash,
            state: self.data.borrow().state(STATE_SPEC),
        })
    }

    fn restore(&mut self, snapshot: &Snapshot) -> PhysicsResult<()> {
        let s = snapshot
            .downcast_ref::<MujocoState>()
            .ok_or(PhysicsError::ForeignSnapshot)?;
        let d = self.data.get_mut();
        if s.model_hash != self.hash || s.state.len() != d.model().state_size(STATE_SPEC) {
            return Err(PhysicsError::ForeignSnapshot);
        }
        d.set_state(&s.state, STATE_SPEC)
            .map_err(|e| PhysicsError::Model {
                path: self.source.label(),
                message: format!("restoring a snapshot failed: {e}"),
            })?;
        self.kinematics_stale.set(true);
        Ok(())
    }

    fn apply(&mut self, params: &TaskParams) -> PhysicsResult<()> {
        let (data, gains, hash) = build(&self.source, params)?;
        let (nq, nv, nu) = sizes(data.model());
        if (nq, nv, nu) != (self.nq, self.nv, self.nu) {
            return Err(model_error(
                &self.source.label(),
                format!(
                    "the file changed its sizes (nq, nv, nu) from {:?} to {:?}",
                    (self.nq, self.nv, self.nu),
                    (nq, nv, nu)
                ),
            ));
        }
        *self.data.get_mut() = data;
        self.gains = gains;
        self.hash = hash;
        self.params = params.clone();
        self.reset()
    }

    fn model_hash(&self) -> u64 {
        self.hash
    }

    fn model_quantities(&self) -> Option<ModelQuantities> {
        let d = self.data.borrow();
        let m = d.model();
        let f = m.ffi();
        let name =
            |kind: MjtObjBase, i: usize| m.id_to_name(kind, i).unwrap_or_default().to_string();
        let bodies = (1..f.nbody as usize)
            .filter(|&b| m.body_mass()[b] > 0.0)
            .map(|b| {
                let mut inertia = m.body_inertia()[b];
                inertia.sort_by(f64::total_cmp);
                BodyQuantities {
                    name: name(MjtObjBase::mjOBJ_BODY, b),
                    mass: m.body_mass()[b],
                    inertia,
                }
            })
            .collect();
        let joints = (0..f.njnt as usize)
            .filter(|&j| {
                matches!(
                    m.jnt_type()[j],
                    MjtJoint::mjJNT_HINGE | MjtJoint::mjJNT_SLIDE
                )
            })
            .map(|j| {
                let dof = m.jnt_dofadr()[j] as usize;
                JointQuantities {
                    name: name(MjtObjBase::mjOBJ_JOINT, j),
                    range: m.jnt_limited()[j].then(|| m.jnt_range()[j]),
                    damping: m.dof_damping()[dof],
                    armature: m.dof_armature()[dof],
                    stiffness: m.jnt_stiffness()[j],
                }
            })
            .collect();
        let actuators = (0..f.nu as usize)
            .map(|a| ActuatorQuantities {
                joint: name(
                    MjtObjBase::mjOBJ_JOINT,
                    m.actuator_trnid()[a][0].max(0) as usize,
                ),
                gear: m.actuator_gear()[a][0] * self.gains.get(a).copied().unwrap_or(1.0),
                ctrl_range: m.actuator_ctrlrange()[a],
            })
            .collect();
        let friction = (0..f.ngeom as usize)
            .map(|g| {
                let body = m.geom_bodyid()[g] as usize;
                (name(MjtObjBase::mjOBJ_BODY, body), m.geom_friction()[g][0])
            })
            .collect();
        Some(ModelQuantities {
            timestep: m.opt().timestep,
            engine_substeps: 1,
            gravity: m.opt().gravity,
            bodies,
            joints,
            actuators,
            friction,
        })
    }
}

/// Parses the nominal model, applies `params` and compiles it; returns the new data, the
/// per-actuator gains and the model hash.
fn build(source: &Source, params: &TaskParams) -> PhysicsResult<(Data, Vec<f64>, u64)> {
    let label = source.label();
    let mut spec = match source {
        Source::File(p) => MjSpec::from_xml(p),
        Source::Xml { xml, .. } => MjSpec::from_xml_string(xml),
    }
    .map_err(|e| model_error(&label, edit_message(e)))?;
    let requested = apply_to_spec(&mut spec, params)?;
    let model = spec
        .compile()
        .map_err(|e| model_error(&label, edit_message(e)))?;
    let nu = model.ffi().nu as usize;
    let mut gains = vec![1.0; nu];
    for (index, gain) in requested {
        let g = gains
            .get_mut(index)
            .ok_or_else(|| unknown_actuator(index, nu))?;
        *g = gain;
    }
    let hash = hash_model(&model, &gains);
    let data = MjData::try_new(Box::new(model)).map_err(|e| {
        model_error(
            &label,
            format!("allocating the simulation data failed: {e}"),
        )
    })?;
    Ok((data, gains, hash))
}

fn sizes(m: &MjModel) -> (usize, usize, usize) {
    let f = m.ffi();
    (f.nq as usize, f.nv as usize, f.nu as usize)
}

/// FNV-1a over the compiled model's binary (MJB) image and the actuator gains: stable across
/// runs and platforms with the same MuJoCo version, unlike `std`'s hasher.
fn hash_model(model: &MjModel, gains: &[f64]) -> u64 {
    let mut buffer = vec![0u8; model.size()];
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h = (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    if model.save_to_buffer(&mut buffer).is_ok() {
        eat(&buffer);
    }
    for g in gains {
        eat(&g.to_le_bytes());
    }
    h
}

/// Refuses to call into a MuJoCo library of another version (mujoco-rs would panic).
fn check_library(label: &str) -> PhysicsResult<()> {
    // SAFETY: mj_version only returns a constant of the loaded library.
    let linked = unsafe { mujoco_c::mj_version() };
    if linked as u32 == mujoco_c::mjVERSION_HEADER {
        Ok(())
    } else {
        Err(model_error(
            label,
            format!(
                "the loaded MuJoCo library has version code {linked}, but mac-mujoco needs \
                 MuJoCo {MUJOCO_VERSION}; run `bash scripts/setup-mujoco.sh`"
            ),
        ))
    }
}

fn edit_message(e: MjEditError) -> String {
    match e {
        MjEditError::ParseFailed(m) => format!("cannot be parsed: {m}"),
        MjEditError::CompileFailed(m) => format!("does not compile: {m}"),
        MjEditError::InvalidUtf8Path => "path is not valid UTF-8 text".to_string(),
        other => other.to_string(),
    }
}

fn model_error(path: &str, message: impl Into<String>) -> PhysicsError {
    PhysicsError::Model {
        path: path.to_string(),
        message: message.into(),
    }
}

//! [`RapierPhysics`]: the [`Physics`] implementation.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use mac_rl::physics::{
    ActuatorQuantities, BodyQuantities, JointQuantities, ModelQuantities, Perturbation, Physics,
    PhysicsError, PhysicsResult, Snapshot, TaskParams, check_vector,
};
use rapier3d::prelude::*;

use crate::geom::{quat_wxyz, to_quat};
use crate::options::{Drive, RapierOptions};
use crate::scale::scale_limb;
use crate::urdf::{self, JointKind, Model, Source, World, fnv};

const BACKEND: &str = "rapier";

/// Divergence before this simulated time (s) gets the start hints (later ones too when the
/// start is suspect).
const EARLY: f64 = 0.5;

/// Velocity gain of the [`Drive::RatedSpeed`] motors (acceleration-based, 1/s): stiff enough
/// that the motor holds the rated speed within a fraction of a percent per solver iteration, so
/// the effort bound, not the gain, decides the torque below it.
const RATED_SPEED_GAIN: Real = 1.0e4;

/// What a snapshot holds: the whole dynamic world of one build.
struct SavedState {
    build_id: u64,
    /// The model hash it was taken under: the contract refuses it after an `apply` that
    /// changed the dynamics, even where the multibody was not rebuilt (gravity, gains, damping).
    model_hash: u64,
    world: World,
}

/// A URDF robot simulated by Rapier's reduced-coordinate multibody solver.
///
/// Generalised coordinates follow MuJoCo's layout: a fixed base gives one coordinate per
/// revolute, continuous or prismatic joint in URDF order; a floating base prepends the root pose
/// `[x, y, z, qw, qx, qy, qz]` to `qpos` and `[vx, vy, vz, wx, wy, wz]` to `qvel` (linear
/// velocity of the root frame's origin in the world frame, angular velocity in the root frame,
/// as MuJoCo's free joint). Body names are URDF link names (links the loader merged away,
/// empty frames on fixed joints, have no body).
pub struct RapierPhysics {
    source: Arc<Source>,
    options: RapierOptions,
    nominal: Arc<Model>,
    pub(crate) model: Model,
    pub(crate) world: World,
    pipeline: PhysicsPipeline,
    ccd: CCDSolver,
    params: IntegrationParameters,
    gravity: [f64; 3],
    gains: Vec<f64>,
    applied: TaskParams,
    hash: u64,
}

impl Clone for RapierPhysics {
    fn clone(&self) -> Self {
        Self {
            source: self.source.clone(),
            options: self.options.clone(),
            nominal: self.nominal.clone(),
            model: self.model.clone(),
            world: self.world.clone(),
            // Pipelines hold only per-step workspaces.
            pipeline: PhysicsPipeline::new(),
            ccd: CCDSolver::new(),
            params: self.params,
            gravity: self.gravity,
            gains: self.gains.clone(),
            applied: self.applied.clone(),
            hash: self.hash,
        }
    }
}

impl std::fmt::Debug for RapierPhysics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RapierPhysics")
            .field("urdf", &self.source.label)
            .field("joints", &self.joint_names())
            .field("actuators", &self.model.actuators.len())
            .field("time", &self.world.time)
            .finish()
    }
}

impl RapierPhysics {
    /// Loads a URDF file. Meshes are looked up in `options.mesh_dir`, or beside the file.
    pub fn from_urdf_file(path: impl AsRef<Path>, options: RapierOptions) -> PhysicsResult<Self> {
        let src = Source::read(path.as_ref(), options.mesh_dir.clone())?;
        Self::from_source(src, options)
    }

    /// Loads URDF text. Errors name the robot as `<string>`.
    pub fn from_urdf_str(urdf: &str, options: RapierOptions) -> PhysicsResult<Self> {
        Self::from_urdf_str_named(urdf, "<string>", options)
    }

    /// Loads URDF text whose errors name it `label` (a file name the text came from).
    pub fn from_urdf_str_named(
        urdf: &str,
        label: &str,
        options: RapierOptions,
    ) -> PhysicsResult<Self> {
        let dir = options
            .mesh_dir
            .clone()
            .unwrap_or_else(|| PathBuf::from("."));
        let src = Source::parse(urdf, label, dir, None)?;
        Self::from_source(src, options)
    }

    fn from_source(mut src: Source, options: RapierOptions) -> PhysicsResult<Self> {
        src.mesh_paths = urdf::validate(&src, &options)?;
        // After validation, whose messages name the file's own links.
        if options.fuse_fixed_links {
            src.notes.extend(urdf::fuse_fixed_links(&mut src.robot));
        }
        let model = urdf::build(&src, &src.robot, &options)?;
        src.notes
            .extend(crate::mesh::hull_note(&src.meshes.hull_reductions()));
        let params = IntegrationParameters {
            dt: options.timestep as Real,
            num_solver_iterations: options.solver_iterations,
            num_internal_pgs_iterations: options.pgs_iterations,
            // Rapier's swept CCD off (no CCD substep; the soft CCD stays): it never moves a
            // multibody link (every corpus rollout, under two seeds, and the shipped robots'
            // random rollouts came out bit-identical without it), yet every step it integrates
            // each swept convex hull's faces for its centroid, the most expensive part of the
            // step on a robot with mesh collision shapes.
            max_ccd_substeps: 0,
            ..IntegrationParameters::default()
        };
        let nu = model.actuators.len();
        let mut p = Self {
            source: Arc::new(src),
            gravity: options.gravity,
            options,
            world: model.template.clone(),
            nominal: Arc::new(model.clone()),
            model,
            pipeline: PhysicsPipeline::new(),
            ccd: CCDSolver::new(),
            params,
            gains: vec![1.0; nu],
            applied: TaskParams::nominal(),
            hash: 0,
        };
        p.hash = p.compute_hash();
        Ok(p)
    }

    /// The file (or `<string>`) the robot came from.
    pub fn source_label(&self) -> &str {
        &self.source.label
    }

    /// The options the robot was loaded with.
    pub fn options(&self) -> &RapierOptions {
        &self.options
    }

    /// Names of the movable joints, in `qpos` order (after the root pose, if floating).
    pub fn joint_names(&self) -> Vec<&str> {
        self.model.joints.iter().map(|j| j.name.as_str()).collect()
    }

    /// Names of the actuated joints, in control order.
    pub fn actuator_joints(&self) -> Vec<&str> {
        self.model
            .actuators
            .iter()
            .map(|a| self.model.joints[a.joint].name.as_str())
            .collect()
    }

    /// Names of the bodies (URDF links) that [`Physics::body_position`] knows.
    pub fn body_names(&self) -> Vec<&str> {
        let mut v: Vec<&str> = self.model.bodies.keys().map(String::as_str).collect();
        v.sort_unstable();
        v
    }

    /// What the lenient URDF reader changed to load the file (a stray element dropped, a
    /// number such as `-1.57.` read as `-1.57`), one note each.
    pub fn loader_notes(&self) -> &[String] {
        &self.source.notes
    }

    /// Whether two or more limbs of at least two movable joints hang off the root: a legged
    /// robot (or a two-armed torso), which usually needs [`crate::Base::Floating`].
    pub fn looks_legged(&self) -> bool {
        self.model.legged
    }

    /// The world height of the robot's lowest collision point now (`None` without collision
    /// shapes).
    pub fn lowest_point(&self) -> Option<f64> {
        urdf::lowest_point(
            &self.world.bodies,
            &self.world.colliders,
            &self.model.link_bodies,
            None,
        )
    }

    /// Names of the mimic joints (in `qpos` but driven by their leaders, never actuators).
    pub fn mimic_joints(&self) -> Vec<&str> {
        self.model
            .mimics
            .iter()
            .map(|m| self.model.joints[m.follower].name.as_str())
            .collect()
    }

    /// Names of the spherical joints, each with 4 `qpos` entries (unit quaternion `w, x, y, z`
    /// of the child frame in the joint frame) and 3 `qvel` entries (angular velocity in the
    /// child frame), as MuJoCo's ball joints.
    pub fn ball_joints(&self) -> Vec<&str> {
        self.model
            .joints
            .iter()
            .filter(|j| j.kind == JointKind::Ball)
            .map(|j| j.name.as_str())
            .collect()
    }

    /// Where each movable joint's entries start in `qpos` and `qvel`, in
    /// [`RapierPhysics::joint_names`] order.
    pub fn joint_offsets(&self) -> Vec<(usize, usize)> {
        let (mut q, mut v) = if self.model.floating { (7, 6) } else { (0, 0) };
        self.model
            .joints
            .iter()
            .map(|j| {
                let at = (q, v);
                q += j.kind.nq();
                v += j.kind.nv();
                at
            })
            .collect()
    }

    /// Whether the root moves freely.
    pub fn is_floating(&self) -> bool {
        self.model.floating
    }

    /// The world gravity in force.
    pub fn gravity(&self) -> [f64; 3] {
        self.gravity
    }

    /// Total mass of the robot's links in kg.
    pub fn total_mass(&self) -> f64 {
        self.model
            .link_bodies
            .iter()
            .map(|h| f64::from(self.world.bodies[*h].mass()))
            .sum()
    }

    /// The current viscous damping of a joint.
    pub fn joint_damping(&self, joint: &str) -> PhysicsResult<f64> {
        let j = self.joint(joint)?;
        let dof = self.model.joints[j].dof;
        Ok(f64::from(
            self.world.multibody(self.model.multibody).damping()[dof],
        ))
    }

    fn joint(&self, name: &str) -> PhysicsResult<usize> {
        self.model
            .joint_index
            .get(name)
            .copied()
            .ok_or_else(|| PhysicsError::UnknownName {
                kind: "joint",
                name: name.to_string(),
            })
    }

    fn body(&self, name: &str) -> PhysicsResult<urdf::BodySlot> {
        self.model
            .bodies
            .get(name)
            .copied()
            .ok_or_else(|| PhysicsError::UnknownName {
                kind: "body",
                name: name.to_string(),
            })
    }

    fn compute_hash(&self) -> u64 {
        let text = format!("{:?}|{:?}", self.options, self.applied);
        fnv(text.as_bytes(), self.source.text_hash)
    }

    /// Puts the actuator torques (or forces) on the links for the next substep. User forces
    /// persist in Rapier between steps, so they are cleared first.
    fn apply_controls(&mut self) {
        let rated = self.options.drive == Drive::RatedSpeed;
        let multibody = self.model.multibody;
        let World {
            bodies,
            ctrl,
            multibody_joints,
            ..
        } = &mut self.world;
        for h in &self.model.link_bodies {
            if let Some(rb) = bodies.get_mut(*h) {
                rb.reset_forces(false);
                rb.reset_torques(false);
            }
        }
        for ((a, c), g) in self
            .model
            .actuators
            .iter()
            .zip(ctrl.iter())
            .zip(&self.gains)
        {
            let u = a.gear * g * c.clamp(a.range[0], a.range[1]);
            let j = &self.model.joints[a.joint];
            if let (true, Some(speed), false) = (rated, j.rated_speed, j.kind == JointKind::Ball) {
                // Implicit: the solver caps the effort where the joint would pass its rated
                // speed, which an explicit torque on a light link cannot do within one step.
                let link = multibody_joints
                    .get_multibody_mut(multibody)
                    .and_then(|mb| mb.link_mut(j.link));
                if let Some(link) = link {
                    let axis = urdf::joint_axis(j.axis);
                    let target = if u < 0.0 { -speed } else { speed };
                    link.joint
                        .data
                        .set_motor_velocity(axis, target as Real, RATED_SPEED_GAIN)
                        .set_motor_max_force(axis, u.abs() as Real);
                }
                continue;
            }
            if u == 0.0 {
                continue;
            }
            let pose = *bodies[j.child].position();
            let axis = pose.rotation * j.axis_in_child;
            let u = u as Real;
            match j.kind {
                // Equal and opposite torques on the two links: a pure joint torque, which the
                // multibody maps onto this joint's degree of freedom only.
                JointKind::Revolute => {
                    bodies[j.child].add_torque(axis * u, false);
                    bodies[j.parent].add_torque(-axis * u, false);
                }
                // Equal and opposite forces at one point: no moment on the ancestors' joints.
                JointKind::Prismatic => {
                    let p = pose * j.anchor_in_child;
                    bodies[j.child].add_force_at_point(axis * u, p, false);
                    bodies[j.parent].add_force_at_point(-axis * u, p, false);
                }
                // Ball joints are never actuated (validation refuses them).
                JointKind::Ball => {}
            }
        }
    }

    fn check_state(&self) -> PhysicsResult<()> {
        let diverged = |reason: String| PhysicsError::Diverged {
            time: self.world.time,
            reason,
        };
        let quarantine = self.pipeline.quarantine();
        if !quarantine.is_empty() {
            return Err(diverged(format!(
                "rapier disabled {} body(ies) whose state became non-finite",
                quarantine.bodies().len()
            )));
        }
        let wd = self.options.watchdog;
        let mb = self.world.multibody(self.model.multibody);
        let spinning = |dof: usize| self.model.joints.iter().any(|j| j.endless && j.dof == dof);
        for (i, v) in mb.generalized_velocity().iter().enumerate() {
            if !v.is_finite() || f64::from(v.abs()) > wd.max_velocity.min(wd.max_spin_velocity) {
                // Rarely reached, so the endless joints are looked up only then.
                let bound = if spinning(i) {
                    wd.max_spin_velocity
                } else {
                    wd.max_velocity
                };
                if !v.is_finite() || f64::from(v.abs()) > bound {
                    return Err(diverged(format!(
                        "generalised velocity {i} is {v} (bound {bound})"
                    )));
                }
            }
        }
        let root = self.world.bodies[self.model.root.handle].translation();
        for (i, v) in [root.x, root.y, root.z].iter().enumerate() {
            if !v.is_finite() || f64::from(v.abs()) > wd.max_position {
                return Err(diverged(format!("root position {i} is {v}")));
            }
        }
        for j in &self.model.joints {
            let Some(link) = mb.link(j.link) else {
                continue;
            };
            let c = match j.kind {
                JointKind::Ball => {
                    let r = link.joint.joint_rot();
                    if [r.x, r.y, r.z, r.w].iter().all(|v| v.is_finite()) {
                        0.0
                    } else {
                        Real::NAN
                    }
                }
                _ => link.joint.coords()[j.axis],
            };
            if !c.is_finite() || (!j.endless && f64::from(c.abs()) > wd.max_position) {
                return Err(diverged(format!("joint `{}` position is {c}", j.name)));
            }
        }
        Ok(())
    }
}

impl Physics for RapierPhysics {
    fn backend(&self) -> &'static str {
        BACKEND
    }

    fn timestep(&self) -> f64 {
        self.options.timestep
    }

    fn time(&self) -> f64 {
        self.world.time
    }

    fn n_actuators(&self) -> usize {
        self.model.actuators.len()
    }

    fn set_control(&mut self, ctrl: &[f64]) -> PhysicsResult<()> {
        check_vector("control", ctrl, self.model.actuators.len())?;
        self.world.ctrl.copy_from_slice(ctrl);
        Ok(())
    }

    fn step(&mut self, n_substeps: usize) -> PhysicsResult<()> {
        let g = self.gravity;
        let gravity = Vector::new(g[0] as Real, g[1] as Real, g[2] as Real);
        for _ in 0..n_substeps {
            self.apply_controls();
            urdf::update_mimics(&self.model, &mut self.world);
            let w = &mut self.world;
            let (pipeline, params, ccd) = (&mut self.pipeline, &self.params, &mut self.ccd);
            // A state that turns non-finite inside Rapier's substeps can make its solver panic
            // (a NaN joint coordinate reaches `f32::clamp` in the limit and motor code) before
            // the watchdog below sees it: reported as divergence, which `reset` recovers from.
            let stepped = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                pipeline.step(
                    gravity,
                    params,
                    &mut w.islands,
                    &mut w.broad_phase,
                    &mut w.narrow_phase,
                    &mut w.bodies,
                    &mut w.colliders,
                    &mut w.impulse_joints,
                    &mut w.multibody_joints,
                    &mut w.soft_bodies,
                    ccd,
                    &(),
                    &(),
                );
            }));
            if let Err(panic) = stepped {
                let what = panic
                    .downcast_ref::<String>()
                    .map(String::as_str)
                    .or_else(|| panic.downcast_ref::<&str>().copied())
                    .unwrap_or("no message");
                return Err(PhysicsError::Diverged {
                    time: w.time,
                    reason: format!(
                        "rapier's solver panicked ({what}): the state had become non-finite; \
                         reset before stepping again"
                    ),
                });
            }
            w.time += self.options.timestep;
            self.check_state().map_err(|e| match e {
                // Early divergence is nearly always the start pose or the setup: say what to try.
                PhysicsError::Diverged { time, reason }
                    if time <= EARLY || self.model.start_suspect =>
                {
                    let when = if time <= EARLY {
                        "it diverged in its first steps; "
                    } else {
                        ""
                    };
                    PhysicsError::Diverged {
                        time,
                        reason: format!("{reason}; {when}{}", self.model.start_hint),
                    }
                }
                e => e,
            })?;
        }
        Ok(())
    }

    fn qpos(&self) -> Vec<f64> {
        urdf::read_qpos(&self.model, &self.world)
    }

    fn qvel(&self) -> Vec<f64> {
        urdf::read_qvel(&self.model, &self.world)
    }

    fn qpos0(&self) -> Vec<f64> {
        self.model.qpos0.clone()
    }

    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> PhysicsResult<()> {
        let (nq, nv) = self.model.dims();
        check_vector("qpos", qpos, nq)?;
        check_vector("qvel", qvel, nv)?;
        let floating = self.model.floating;
        if floating && qpos[3..7].iter().map(|v| v * v).sum::<f64>() < 1e-18 {
            return Err(PhysicsError::NonFinite {
                what: "qpos root quaternion (zero norm)",
                index: 3,
            });
        }
        let offsets = self.joint_offsets();
        for (j, (qi, _)) in self.model.joints.iter().zip(&offsets) {
            if j.kind == JointKind::Ball
                && qpos[*qi..qi + 4].iter().map(|v| v * v).sum::<f64>() < 1e-18
            {
                return Err(PhysicsError::NonFinite {
                    what: "qpos ball-joint quaternion (zero norm)",
                    index: *qi,
                });
            }
        }
        // Start from the template (no stale contacts), keeping the clock.
        let time = self.world.time;
        let mut w = self.model.template.clone();
        w.time = time;
        let root = self.model.root.handle;
        if floating {
            let pose = Pose::from_parts(
                Vector::new(qpos[0] as Real, qpos[1] as Real, qpos[2] as Real),
                to_quat([qpos[3], qpos[4], qpos[5], qpos[6]]),
            );
            w.bodies[root].set_position(pose, false);
        }
        let mb_index = self.model.multibody;
        {
            let World {
                bodies,
                multibody_joints,
                ..
            } = &mut w;
            let mb = multibody_joints
                .get_multibody_mut(mb_index)
                .unwrap_or_else(|| unreachable!("the robot's multibody exists"));
            // Displacements from the template's pose (qpos0): coordinates for one-coordinate
            // joints, a rotation vector for ball joints.
            let mut disp = vec![Real::default(); mb.ndofs()];
            let mut rots = Vec::new();
            for (j, (qi, _)) in self.model.joints.iter().zip(&offsets) {
                let q0 = &self.model.qpos0[*qi..qi + j.kind.nq()];
                let q = &qpos[*qi..qi + j.kind.nq()];
                if j.kind == JointKind::Ball {
                    let target = to_quat([q[0], q[1], q[2], q[3]]);
                    let start = to_quat([q0[0], q0[1], q0[2], q0[3]]);
                    let d = (target * start.inverse()).to_scaled_axis();
                    disp[j.dof..j.dof + 3].copy_from_slice(&[d.x, d.y, d.z]);
                    rots.push(target);
                } else {
                    disp[j.dof] = (q[0] - q0[0]) as Real;
                }
            }
            mb.apply_displacements(&disp);
            mb.forward_kinematics(bodies, true);
            mb.update_rigid_bodies(bodies, true);
            let mut vel = mb.generalized_velocity_mut();
            vel.fill(0.0);
            if floating {
                let rb = &bodies[root];
                let pose = *rb.position();
                let w_world =
                    pose.rotation * Vector::new(qvel[3] as Real, qvel[4] as Real, qvel[5] as Real);
                let v_origin = Vector::new(qvel[0] as Real, qvel[1] as Real, qvel[2] as Real);
                let v_com = v_origin + w_world.cross(rb.center_of_mass() - pose.translation);
                for k in 0..3 {
                    vel[k] = v_com[k];
                    vel[3 + k] = w_world[k];
                }
            }
            let mut rots = rots.into_iter();
            for (j, (_, vi)) in self.model.joints.iter().zip(&offsets) {
                if j.kind == JointKind::Ball {
                    // MuJoCo's child-frame angular velocity into Rapier's parent joint frame.
                    let rot = rots.next().unwrap_or(Rotation::IDENTITY);
                    let v = rot
                        * Vector::new(
                            qvel[*vi] as Real,
                            qvel[vi + 1] as Real,
                            qvel[vi + 2] as Real,
                        );
                    for k in 0..3 {
                        vel[j.dof + k] = v[k];
                    }
                } else {
                    vel[j.dof] = qvel[*vi] as Real;
                }
            }
        }
        self.world = w;
        Ok(())
    }

    fn reset(&mut self) -> PhysicsResult<()> {
        self.world = self.model.template.clone();
        Ok(())
    }

    fn body_position(&self, name: &str) -> PhysicsResult<[f64; 3]> {
        let b = self.body(name)?;
        let t = self.world.bodies[b.handle].translation();
        Ok([t.x, t.y, t.z].map(f64::from))
    }

    fn body_orientation(&self, name: &str) -> PhysicsResult<[f64; 4]> {
        let b = self.body(name)?;
        Ok(quat_wxyz(*self.world.bodies[b.handle].rotation()))
    }

    fn body_linear_velocity(&self, name: &str) -> PhysicsResult<[f64; 3]> {
        let b = self.body(name)?;
        let rb = &self.world.bodies[b.handle];
        if !rb.is_dynamic() {
            return Ok([0.0; 3]);
        }
        // From the multibody's own state (rigid-body velocities lag a `set_state`).
        let mb = self.world.multibody(self.model.multibody);
        let mut jac = rapier3d::math::Jacobian::zeros(0);
        mb.forward_kinematics_single_link(&self.world.bodies, b.link, None, Some(&mut jac));
        let twist = &jac * mb.generalized_velocity();
        let v_com = Vector::new(twist[0], twist[1], twist[2]);
        let w = Vector::new(twist[3], twist[4], twist[5]);
        let v = v_com + w.cross(rb.translation() - rb.center_of_mass());
        Ok([v.x, v.y, v.z].map(f64::from))
    }

    fn snapshot(&self) -> Snapshot {
        Snapshot::new(SavedState {
            build_id: self.model.build_id,
            model_hash: self.model_hash(),
            world: self.world.clone(),
        })
    }

    fn restore(&mut self, snapshot: &Snapshot) -> PhysicsResult<()> {
        let s = snapshot
            .downcast_ref::<SavedState>()
            .filter(|s| s.build_id == self.model.build_id && s.model_hash == self.model_hash())
            .ok_or(PhysicsError::ForeignSnapshot)?;
        self.world = s.world.clone();
        Ok(())
    }

    fn apply(&mut self, params: &TaskParams) -> PhysicsResult<()> {
        // Geometry first: a limb scale needs a rebuilt multibody.
        let scales: Vec<(&str, f64, f64)> = params
            .perturbations
            .iter()
            .filter_map(|p| match p {
                Perturbation::LimbScale { body, size, length } => {
                    Some((body.as_str(), *size, *length))
                }
                _ => None,
            })
            .collect();
        let mut model = if scales.is_empty() {
            (*self.nominal).clone()
        } else {
            let mut robot = self.source.robot.clone();
            for (body, size, length) in &scales {
                scale_limb(&mut robot, body, *size, *length)?;
            }
            urdf::build(&self.source, &robot, &self.options)?
        };
        let mut gravity = self.options.gravity;
        let mut gains = vec![1.0; model.actuators.len()];
        for p in &params.perturbations {
            match p {
                Perturbation::Gravity { value } => {
                    check_vector("gravity", value, 3)?;
                    gravity = *value;
                }
                Perturbation::ActuatorGain { index, gain } => {
                    if *index >= gains.len() || !gain.is_finite() {
                        return Err(PhysicsError::UnknownName {
                            kind: "actuator",
                            name: index.to_string(),
                        });
                    }
                    gains[*index] = *gain;
                }
                Perturbation::JointDamping { joint, damping } => {
                    let j =
                        *model
                            .joint_index
                            .get(joint)
                            .ok_or_else(|| PhysicsError::UnknownName {
                                kind: "joint",
                                name: joint.clone(),
                            })?;
                    if !damping.is_finite() || *damping < 0.0 {
                        return Err(PhysicsError::NonFinite {
                            what: "joint damping (must be finite and non-negative)",
                            index: j,
                        });
                    }
                    model.joints[j].damping = *damping;
                    let (dof, nv) = (model.joints[j].dof, model.joints[j].kind.nv());
                    let mb = model.template.multibody_mut(model.multibody);
                    for d in dof..dof + nv {
                        mb.damping_mut()[d] = *damping as Real;
                    }
                }
                Perturbation::LimbScale { .. } => {}
                other => {
                    return Err(PhysicsError::Unsupported {
                        backend: "rapier",
                        what: format!("{other:?}"),
                    });
                }
            }
        }
        self.model = model;
        self.gravity = gravity;
        self.gains = gains;
        self.applied = params.clone();
        self.hash = self.compute_hash();
        self.reset()
    }

    fn model_hash(&self) -> u64 {
        self.hash
    }

    fn model_quantities(&self) -> Option<ModelQuantities> {
        let mut slots: Vec<(&String, &urdf::BodySlot)> = self.model.bodies.iter().collect();
        slots.sort_by_key(|(_, b)| b.link);
        let bodies = slots
            .into_iter()
            .filter_map(|(name, b)| {
                let rb = &self.world.bodies[b.handle];
                let mass = f64::from(rb.mass());
                let i = rb.mass_properties().local_mprops.principal_inertia();
                let mut inertia = [i.x, i.y, i.z].map(f64::from);
                inertia.sort_by(f64::total_cmp);
                (mass > 0.0).then(|| BodyQuantities {
                    name: name.clone(),
                    mass,
                    inertia,
                })
            })
            .collect();
        let mb = self.world.multibody(self.model.multibody);
        let joints = self
            .model
            .joints
            .iter()
            .filter(|j| j.kind != JointKind::Ball)
            .map(|j| {
                let axis = crate::urdf::joint_axis(j.axis);
                let range = mb.link(j.link).and_then(|l| {
                    let data = &l.joint.data;
                    data.limit_axes
                        .contains(JointAxesMask::from(axis))
                        .then(|| {
                            let lim = data.limits[j.axis];
                            [f64::from(lim.min), f64::from(lim.max)]
                        })
                });
                let extras = self.options.joints.get(&j.name);
                JointQuantities {
                    name: j.name.clone(),
                    range,
                    damping: f64::from(mb.damping()[j.dof]),
                    armature: f64::from(mb.armature()[j.dof]),
                    stiffness: extras.and_then(|e| e.stiffness).unwrap_or(0.0),
                }
            })
            .collect();
        let actuators = self
            .model
            .actuators
            .iter()
            .zip(&self.gains)
            .map(|(a, g)| ActuatorQuantities {
                joint: self.model.joints[a.joint].name.clone(),
                gear: a.gear * g,
                ctrl_range: a.range,
            })
            .collect();
        let names: std::collections::HashMap<RigidBodyHandle, &String> = self
            .model
            .bodies
            .iter()
            .map(|(n, b)| (b.handle, n))
            .collect();
        let friction = self
            .world
            .colliders
            .iter()
            .map(|(_, c)| {
                let body = c
                    .parent()
                    .and_then(|h| names.get(&h))
                    .map_or("(none)".into(), |n| (*n).clone());
                (body, f64::from(c.friction()))
            })
            .collect();
        Some(ModelQuantities {
            timestep: self.options.timestep,
            engine_substeps: self.options.solver_iterations,
            gravity: self.gravity,
            bodies,
            joints,
            actuators,
            friction,
        })
    }
}

//! # A template backend for mac-rl
//!
//! A third physics engine in about 300 lines, depending on `mac-rl` alone: copy this folder,
//! rename the crate, and replace the pendulum with your engine. It holds the three pieces a
//! backend needs, each written against the core's contracts (see `docs/backends.md` of the
//! repository for the walk-through):
//!
//! - [`PendulumPhysics`]: a [`Physics`] for a torque-limited pendulum swinging in the x-z
//!   plane about a hinge at the origin (semi-implicit Euler, 10 ms steps). It supports the
//!   perturbations [`Perturbation::Gravity`], [`Perturbation::ActuatorGain`],
//!   [`Perturbation::JointDamping`] (joint `"hinge"`) and [`Perturbation::BodyMass`] (body
//!   `"bob"`), and answers `Unsupported` for the rest.
//! - [`HoldAngle`]: a [`Task`] that holds the pendulum at an angle from the downward vertical.
//! - [`pendulum_family`]: meta-tasks that change the bob's mass and reverse the motor, and
//!   [`pd_reference`], the controller MAC follows.
//!
//! `tests/conformance.rs` runs the core's conformance suite on them; `src/main.rs`
//! (`cargo run --release -p mac-custom-backend`) meta-trains an ENN with REPTILE on the family
//! and compares MAC with the reference alone and with model-predictive control on the held-out
//! tasks ([`run`] is that program, also run by a test at a small size).
//!
//! ## Limitations
//! One rigid pendulum, no contacts, no joint limit: the template shows the contracts, not an
//! engine. Holding a posture is not MAC's strong case: at the goal the state barely changes,
//! and the cosine similarity MAC ranks candidates by ignores magnitudes, so MPC holds more
//! tightly; MAC's case here is the reversed motor, where the reference alone spins the
//! pendulum the wrong way and MAC, planning through the adapted model, does not.

use std::sync::Arc;

use mac_rl::physics::{check_vector, unknown_actuator};
use mac_rl::prelude::*;
use mac_rl::rand::Rng;

mod program;

pub use program::{Report, RunConfig, run};

/// Hinge-to-bob length in metres.
pub const LENGTH: f64 = 1.0;
/// Nominal bob mass in kilograms.
pub const MASS: f64 = 1.0;
/// Motor torque at control 1, in N·m.
pub const MAX_TORQUE: f64 = 20.0;
/// Nominal viscous damping of the hinge, N·m·s/rad.
pub const DAMPING: f64 = 0.1;
/// Physics step in seconds.
pub const TIMESTEP: f64 = 0.01;
/// Speed (rad/s) beyond which `step` reports divergence: far above anything the motor reaches.
pub const MAX_SPEED: f64 = 1e4;

/// The model quantities a [`TaskParams`] sets.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Model {
    gravity: [f64; 3],
    gain: f64,
    damping: f64,
    mass: f64,
}

impl Model {
    const NOMINAL: Self = Self {
        gravity: [0.0, 0.0, -9.81],
        gain: 1.0,
        damping: DAMPING,
        mass: MASS,
    };

    /// The model of `params`, built from the nominal one (perturbations are absolute).
    fn of(params: &TaskParams) -> PhysicsResult<Self> {
        let mut m = Self::NOMINAL;
        for p in &params.perturbations {
            match p {
                Perturbation::Gravity { value } => {
                    check_vector("gravity", value, 3)?;
                    m.gravity = *value;
                }
                Perturbation::ActuatorGain { index, gain } => {
                    if *index != 0 {
                        return Err(unknown_actuator(*index, 1));
                    }
                    check_vector("actuator gain", &[*gain], 1)?;
                    m.gain = *gain;
                }
                Perturbation::JointDamping { joint, damping } => {
                    if joint != "hinge" {
                        return Err(unknown("joint", joint));
                    }
                    positive("joint damping", *damping, true)?;
                    m.damping = *damping;
                }
                Perturbation::BodyMass { body, scale } => {
                    if body != "bob" {
                        return Err(unknown("body", body));
                    }
                    positive("body mass scale", *scale, false)?;
                    m.mass = MASS * scale;
                }
                Perturbation::LimbScale { body, .. } if body != "bob" => {
                    return Err(unknown("body", body));
                }
                other => {
                    return Err(PhysicsError::Unsupported {
                        backend: "pendulum",
                        what: format!("{other:?}"),
                    });
                }
            }
        }
        Ok(m)
    }

    /// Angular acceleration at angle `q`, speed `v`, control `u` (already clamped).
    fn acceleration(&self, q: f64, v: f64, u: f64) -> f64 {
        let inertia = self.mass * LENGTH * LENGTH;
        // τ = −∂U/∂q with U = −m g·p and the bob at p = L (sin q, −cos q) in the x-z plane.
        let gravity = self.mass * LENGTH * (self.gravity[0] * q.cos() + self.gravity[2] * q.sin());
        (MAX_TORQUE * self.gain * u + gravity - self.damping * v) / inertia
    }
}

fn unknown(kind: &'static str, name: &str) -> PhysicsError {
    PhysicsError::UnknownName {
        kind,
        name: name.to_string(),
    }
}

fn positive(what: &'static str, x: f64, zero_ok: bool) -> PhysicsResult<()> {
    if x.is_finite() && (x > 0.0 || zero_ok && x == 0.0) {
        Ok(())
    } else {
        Err(PhysicsError::NonFinite { what, index: 0 })
    }
}

/// The state a [`Snapshot`] keeps: everything, time included, and the model it belongs to.
#[derive(Debug, Clone, Copy)]
struct Saved {
    q: f64,
    v: f64,
    u: f64,
    time: f64,
    hash: u64,
}

/// A torque-limited pendulum: `qpos = [angle from the downward vertical]`, `qvel = [speed]`,
/// one actuator (control in `[-1, 1]`, clamped, then multiplied by its gain), one body `"bob"`,
/// one joint `"hinge"`.
#[derive(Debug, Clone)]
pub struct PendulumPhysics {
    model: Model,
    params: TaskParams,
    hash: u64,
    q: f64,
    v: f64,
    u: f64,
    time: f64,
}

impl Default for PendulumPhysics {
    fn default() -> Self {
        Self {
            model: Model::NOMINAL,
            params: TaskParams::nominal(),
            hash: hash_params(&TaskParams::nominal()),
            q: 0.0,
            v: 0.0,
            u: 0.0,
            time: 0.0,
        }
    }
}

/// FNV-1a of the parameters' debug text: the same in every process and run of a build, as
/// `model_hash` requires (std's hasher promises nothing across releases).
fn hash_params(params: &TaskParams) -> u64 {
    format!("{:?}", params.perturbations)
        .bytes()
        .fold(0xcbf2_9ce4_8422_2325, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
        })
}

impl Physics for PendulumPhysics {
    fn backend(&self) -> &'static str {
        "pendulum"
    }
    fn timestep(&self) -> f64 {
        TIMESTEP
    }
    fn time(&self) -> f64 {
        self.time
    }
    fn n_actuators(&self) -> usize {
        1
    }
    fn set_control(&mut self, ctrl: &[f64]) -> PhysicsResult<()> {
        check_vector("control", ctrl, 1)?;
        // The actuator's own range; the gain applies in `acceleration`.
        self.u = ctrl[0].clamp(-1.0, 1.0);
        Ok(())
    }
    fn step(&mut self, n_substeps: usize) -> PhysicsResult<()> {
        for _ in 0..n_substeps {
            self.v += TIMESTEP * self.model.acceleration(self.q, self.v, self.u);
            self.q += TIMESTEP * self.v;
            self.time += TIMESTEP;
            if !(self.q.is_finite() && self.v.abs() < MAX_SPEED) {
                return Err(PhysicsError::Diverged {
                    time: self.time,
                    reason: format!("hinge speed {} rad/s", self.v),
                });
            }
        }
        Ok(())
    }
    fn qpos(&self) -> Vec<f64> {
        vec![self.q]
    }
    fn qvel(&self) -> Vec<f64> {
        vec![self.v]
    }
    fn qpos0(&self) -> Vec<f64> {
        vec![0.0]
    }
    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> PhysicsResult<()> {
        check_vector("qpos", qpos, 1)?;
        check_vector("qvel", qvel, 1)?;
        (self.q, self.v, self.u) = (qpos[0], qvel[0], 0.0);
        Ok(())
    }
    fn reset(&mut self) -> PhysicsResult<()> {
        (self.q, self.v, self.u, self.time) = (0.0, 0.0, 0.0, 0.0);
        Ok(())
    }
    fn body_position(&self, name: &str) -> PhysicsResult<[f64; 3]> {
        self.bob(name)?;
        Ok([LENGTH * self.q.sin(), 0.0, -LENGTH * self.q.cos()])
    }
    fn body_orientation(&self, name: &str) -> PhysicsResult<[f64; 4]> {
        self.bob(name)?;
        // A turn by −q about +y takes the hanging rod (0, 0, −L) to the bob's position.
        let half = -0.5 * self.q;
        Ok([half.cos(), 0.0, half.sin(), 0.0])
    }
    fn body_linear_velocity(&self, name: &str) -> PhysicsResult<[f64; 3]> {
        self.bob(name)?;
        Ok([
            LENGTH * self.q.cos() * self.v,
            0.0,
            LENGTH * self.q.sin() * self.v,
        ])
    }
    fn snapshot(&self) -> Snapshot {
        Snapshot::new(Saved {
            q: self.q,
            v: self.v,
            u: self.u,
            time: self.time,
            hash: self.hash,
        })
    }
    fn restore(&mut self, snapshot: &Snapshot) -> PhysicsResult<()> {
        let s = snapshot
            .downcast_ref::<Saved>()
            .filter(|s| s.hash == self.hash)
            .ok_or(PhysicsError::ForeignSnapshot)?;
        (self.q, self.v, self.u, self.time) = (s.q, s.v, s.u, s.time);
        Ok(())
    }
    fn apply(&mut self, params: &TaskParams) -> PhysicsResult<()> {
        // Built before anything changes: a refused apply leaves the model as it was.
        self.model = Model::of(params)?;
        self.params = params.clone();
        self.hash = hash_params(params);
        self.reset()
    }
    fn model_hash(&self) -> u64 {
        self.hash
    }
}

impl PendulumPhysics {
    fn bob(&self, name: &str) -> PhysicsResult<()> {
        if name == "bob" {
            Ok(())
        } else {
            Err(unknown("body", name))
        }
    }

    /// Mechanical energy: kinetic plus the potential of gravity (the conformance suite checks
    /// that it does not grow without input).
    pub fn energy(&self) -> f64 {
        let m = &self.model;
        let p = self.body_position("bob").expect("the bob exists");
        let potential = -m.mass * (m.gravity[0] * p[0] + m.gravity[2] * p[2]);
        0.5 * m.mass * LENGTH * LENGTH * self.v * self.v + potential
    }

    /// The perturbation applied last.
    pub fn params(&self) -> &TaskParams {
        &self.params
    }
}

/// Hold the pendulum at `target` radians from the downward vertical: observation
/// `[cos q, sin q, q̇]`, reward `−(1 − cos(q − target)) − 0.01 q̇² − 0.01 a²`, episodes of
/// 100 control steps of 50 ms, starts within ±0.1 of hanging at rest.
#[derive(Debug, Clone)]
pub struct HoldAngle {
    /// The angle to hold, in radians.
    pub target: f64,
}

impl Default for HoldAngle {
    fn default() -> Self {
        Self { target: 1.0 }
    }
}

impl Task for HoldAngle {
    fn name(&self) -> &str {
        "pendulum_hold"
    }
    fn observation_dim(&self) -> usize {
        3
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn control_dt(&self) -> f64 {
        5.0 * TIMESTEP
    }
    fn max_episode_steps(&self) -> Option<usize> {
        Some(100)
    }
    fn initialize(&self, physics: &mut dyn Physics, rng: &mut dyn RngCore) -> PhysicsResult<()> {
        let q = rng.random_range(-0.1..=0.1);
        let v = rng.random_range(-0.1..=0.1);
        physics.set_state(&[q], &[v])
    }
    fn observe(&self, physics: &dyn Physics) -> PhysicsResult<Vec<f64>> {
        let (q, v) = (physics.qpos()[0], physics.qvel()[0]);
        Ok(vec![q.cos(), q.sin(), v])
    }
    fn reward(&self, _obs: &[f64], action: &[f64], next_obs: &[f64]) -> f64 {
        let (c, s) = (self.target.cos(), self.target.sin());
        let misalignment = 1.0 - (next_obs[0] * c + next_obs[1] * s);
        -misalignment - 0.01 * next_obs[2] * next_obs[2] - 0.01 * action[0] * action[0]
    }
}

/// Meta-tasks of the pendulum: the bob's mass times 0.6, 1 or 1.6, with the motor as built or
/// reversed (gain −1), for training; a reversed motor with mass 1.3 and a forward one with mass
/// 0.8 for testing. The reference task is the nominal pendulum.
pub fn pendulum_family() -> TaskFamily {
    let task = |gain: f64, mass: f64| {
        let name = format!("gain {gain}, mass × {mass}");
        let params = TaskParams::nominal()
            .with(Perturbation::ActuatorGain { index: 0, gain })
            .with(Perturbation::BodyMass {
                body: "bob".into(),
                scale: mass,
            });
        MetaTask::new(name, params)
    };
    let train: Vec<MetaTask> = [1.0, -1.0]
        .iter()
        .flat_map(|g| [1.0, 0.6, 1.6].map(|m| task(*g, m)))
        .collect();
    TaskFamily {
        name: "pendulum_mass_and_motor".into(),
        reference: train[0].clone(),
        train,
        test: vec![task(-1.0, 1.3), task(1.0, 0.8)],
    }
}

/// The reference controller: proportional-derivative towards `target`, computed from the
/// observation `[cos q, sin q, q̇]` and clamped to the action bounds.
pub fn pd_reference(target: f64) -> Arc<dyn Policy> {
    Arc::new(FnPolicy::new(3, 1, move |o: &[f64]| {
        let q = o[1].atan2(o[0]);
        vec![(3.0 * (target - q) - 0.5 * o[2]).clamp(-1.0, 1.0)]
    }))
}

/// The environment of `task` on the pendulum perturbed by `params`.
pub fn pendulum_env(
    task: Arc<dyn Task>,
    params: &TaskParams,
) -> Result<ControlEnv<PendulumPhysics>, EnvError> {
    ControlEnv::with_params(PendulumPhysics::default(), task, params.clone())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hangs_still_and_the_motor_lifts_it() {
        let mut p = PendulumPhysics::default();
        p.step(100).expect("step");
        assert_eq!(p.qpos(), vec![0.0], "at rest, hanging, nothing moves");
        p.set_control(&[1.0]).expect("control");
        p.step(50).expect("step");
        assert!(
            p.qpos()[0] > 0.5,
            "full torque lifts the bob: {:?}",
            p.qpos()
        );
    }
}

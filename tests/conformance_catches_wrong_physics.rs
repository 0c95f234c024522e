//! The conformance suite catches wrong physics: deliberately broken variants of the toy backend
//! (and of a toy task) each fail it with the message of the rule they break, naming the
//! backend, while the toy itself passes.

#![allow(clippy::unwrap_used)] // test helpers: a failure should panic with its message

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Arc;

use mac_rl::physics::{Perturbation, Physics, PhysicsResult, Snapshot, TaskParams};
use mac_rl::task::Task;
use mac_rl::testing::{
    ToyPhysics, ToyReach, ToyTask, check_environment, check_physics_with, check_reward_batch,
    toy_claims, toy_env,
};
use rand::RngCore;

/// One way of getting the physics wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fault {
    None,
    /// `step(n)` takes one substep whatever `n`.
    IgnoresSubsteps,
    /// `apply` drops gravity perturbations.
    IgnoresGravity,
    /// `apply` keeps the state instead of resetting.
    NoResetOnApply,
    /// `set_state` keeps the last control.
    KeepsControls,
    /// `apply` flips the gravity vector.
    FlipsGravity,
    /// `restore` brings back positions and time but keeps the current velocities.
    RestoreIgnoresVelocities,
}

/// The toy physics with one [`Fault`].
struct Faulty {
    inner: ToyPhysics,
    fault: Fault,
    ctrl: Vec<f64>,
}

impl Faulty {
    fn new(fault: Fault) -> Self {
        Self {
            inner: ToyPhysics::default(),
            fault,
            ctrl: vec![0.0; 2],
        }
    }
}

impl Physics for Faulty {
    fn backend(&self) -> &'static str {
        self.inner.backend()
    }
    fn timestep(&self) -> f64 {
        self.inner.timestep()
    }
    fn time(&self) -> f64 {
        self.inner.time()
    }
    fn n_actuators(&self) -> usize {
        self.inner.n_actuators()
    }
    fn set_control(&mut self, ctrl: &[f64]) -> PhysicsResult<()> {
        self.inner.set_control(ctrl)?;
        self.ctrl = ctrl.to_vec();
        Ok(())
    }
    fn step(&mut self, n: usize) -> PhysicsResult<()> {
        match self.fault {
            Fault::IgnoresSubsteps => self.inner.step(n.min(1)),
            _ => self.inner.step(n),
        }
    }
    fn qpos(&self) -> Vec<f64> {
        self.inner.qpos()
    }
    fn qvel(&self) -> Vec<f64> {
        self.inner.qvel()
    }
    fn qpos0(&self) -> Vec<f64> {
        self.inner.qpos0()
    }
    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> PhysicsResult<()> {
        self.inner.set_state(qpos, qvel)?;
        if self.fault == Fault::KeepsControls {
            self.inner.set_control(&self.ctrl)?;
        }
        Ok(())
    }
    fn reset(&mut self) -> PhysicsResult<()> {
        self.inner.reset()
    }
    fn body_position(&self, name: &str) -> PhysicsResult<[f64; 3]> {
        self.inner.body_position(name)
    }
    fn body_orientation(&self, name: &str) -> PhysicsResult<[f64; 4]> {
        self.inner.body_orientation(name)
    }
    fn body_linear_velocity(&self, name: &str) -> PhysicsResult<[f64; 3]> {
        self.inner.body_linear_velocity(name)
    }
    fn snapshot(&self) -> Snapshot {
        self.inner.snapshot()
    }
    fn restore(&mut self, snapshot: &Snapshot) -> PhysicsResult<()> {
        let v = self.inner.qvel();
        self.inner.restore(snapshot)?;
        if self.fault == Fault::RestoreIgnoresVelocities {
            let q = self.inner.qpos();
            self.inner.set_state(&q, &v)?;
        }
        Ok(())
    }
    fn apply(&mut self, params: &TaskParams) -> PhysicsResult<()> {
        let gravity = |value: [f64; 3]| Perturbation::Gravity { value };
        let perturbations = params
            .perturbations
            .iter()
            .filter_map(|p| match (self.fault, p) {
                (Fault::IgnoresGravity, Perturbation::Gravity { .. }) => None,
                (Fault::FlipsGravity, Perturbation::Gravity { value }) => {
                    Some(gravity(value.map(|g| -g)))
                }
                _ => Some(p.clone()),
            })
            .collect();
        let (q, v) = (self.inner.qpos(), self.inner.qvel());
        self.inner.apply(&TaskParams { perturbations })?;
        if self.fault == Fault::NoResetOnApply {
            self.inner.set_state(&q, &v)?;
        }
        Ok(())
    }
    fn model_hash(&self) -> u64 {
        self.inner.model_hash()
    }
}

/// The panic message of `f`, or `None` when it passes.
fn failure(f: impl FnOnce()) -> Option<String> {
    catch_unwind(AssertUnwindSafe(f)).err().map(|e| {
        e.downcast_ref::<String>()
            .cloned()
            .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default()
    })
}

/// The suite with the toy's claims on `fault`.
fn physics_failure(fault: Fault) -> Option<String> {
    let c = toy_claims();
    let claims = mac_rl::testing::PhysicsClaims {
        perturbations: c.perturbations,
        free_fall: c.free_fall,
        energy: Some(|p: &Faulty| 0.5 * p.qvel().iter().map(|v| v * v).sum::<f64>()),
    };
    failure(|| check_physics_with(|| Faulty::new(fault), &claims))
}

#[test]
fn the_toy_passes_and_each_wrong_variant_fails_with_its_rule() {
    assert_eq!(
        physics_failure(Fault::None),
        None,
        "the toy itself conforms"
    );
    let cases = [
        (
            Fault::IgnoresSubsteps,
            "step(3) must advance time by 3 timesteps",
        ),
        (Fault::IgnoresGravity, "must change model_hash"),
        (Fault::NoResetOnApply, "apply must reset"),
        (Fault::KeepsControls, "set_state must zero the controls"),
        (Fault::FlipsGravity, "gravity must act"),
        (
            Fault::RestoreIgnoresVelocities,
            "restore must restore qpos and qvel",
        ),
    ];
    for (fault, rule) in cases {
        let msg = physics_failure(fault).unwrap_or_else(|| panic!("{fault:?} passed the suite"));
        assert!(
            msg.starts_with("toy: ") && msg.contains(rule),
            "{fault:?} must fail with `toy: …{rule}…`, got: {msg}"
        );
    }
}

/// [`ToyReach`] with a `reward_batch` that forgets the second action component's cost.
struct ForgetfulBatch(ToyReach);

impl Task for ForgetfulBatch {
    fn name(&self) -> &str {
        "forgetful_reach"
    }
    fn observation_dim(&self) -> usize {
        self.0.observation_dim()
    }
    fn action_dim(&self) -> usize {
        self.0.action_dim()
    }
    fn control_dt(&self) -> f64 {
        self.0.control_dt()
    }
    fn max_episode_steps(&self) -> Option<usize> {
        self.0.max_episode_steps()
    }
    fn initialize(&self, physics: &mut dyn Physics, rng: &mut dyn RngCore) -> PhysicsResult<()> {
        self.0.initialize(physics, rng)
    }
    fn observe(&self, physics: &dyn Physics) -> PhysicsResult<Vec<f64>> {
        self.0.observe(physics)
    }
    fn reward(&self, obs: &[f64], action: &[f64], next_obs: &[f64]) -> f64 {
        self.0.reward(obs, action, next_obs)
    }
    fn reward_batch(&self, states: &[f32], actions: &[f32], next_states: &[f32], out: &mut [f32]) {
        let mut a = actions.to_vec();
        a.iter_mut().skip(1).step_by(2).for_each(|v| *v = 0.0);
        self.0.reward_batch(states, &a, next_states, out);
    }
}

#[test]
fn a_reward_batch_that_differs_from_the_step_reward_fails() {
    let params = TaskParams::nominal();
    let mut env = toy_env(Arc::new(ToyReach::default()), &params).unwrap();
    assert_eq!(failure(|| check_reward_batch(&mut env, 50, 1, 1e-5)), None);
    let mut env = toy_env(Arc::new(ForgetfulBatch(ToyReach::default())), &params).unwrap();
    let msg = failure(|| check_reward_batch(&mut env, 50, 1, 1e-5)).expect("caught");
    assert!(
        msg.starts_with("toy forgetful_reach: ") && msg.contains("reward_batch row"),
        "{msg}"
    );
}

#[test]
fn an_episode_that_never_ends_within_max_steps_fails() {
    let endless = || {
        let task = ToyTask::new("endless", 2, 2);
        toy_env(Arc::new(task), &TaskParams::nominal()).unwrap()
    };
    let msg = failure(|| check_environment(endless, 50)).expect("caught");
    assert!(
        msg.starts_with("toy endless: ") && msg.contains("no episode ended within max_steps = 50"),
        "{msg}"
    );
    let reach = || toy_env(Arc::new(ToyReach::default()), &TaskParams::nominal()).unwrap();
    assert_eq!(failure(|| check_environment(reach, 150)), None);
}

//! Test support: a physics-free toy robot and the conformance suite every backend runs.
//!
//! - [`ToyPhysics`]: a planar point mass with two force actuators, per-axis drag and an optional
//!   constant acceleration. Meta-tasks change actuator gains (including sign flips), drag
//!   (`JointDamping` on joints `"x"` and `"y"`) and "gravity" (its x and y components act in the
//!   plane). It steps in nanoseconds, so learning tests finish in seconds.
//! - [`ToyRun`] (run in +x, observe velocity) and [`ToyReach`] (reach a goal), plus the meta-task
//!   family [`toy_family`] and the exact batched dynamics [`ToyModel`] for planner tests.
//! - The conformance suite: [`check_physics`] and [`check_environment`] (what Gymnasium's env
//!   checker does for Python envs) and [`check_reward_batch`]. A backend's `tests/` calls them on
//!   its own engine; they panic with a message naming the broken rule.

use std::sync::Arc;

use rand::rngs::StdRng;
use rand::{Rng, RngCore, SeedableRng};

use crate::env::{ControlEnv, EnvError, Environment};
use crate::model::{Context, DynamicsModel, ModelError, Window};
use crate::physics::{
    Perturbation, Physics, PhysicsError, PhysicsResult, Snapshot, TaskParams, check_vector,
};
use crate::task::{MetaTask, Task, TaskFamily};

/// Force per unit control (N per unit mass).
pub const TOY_FORCE: f64 = 4.0;
/// Nominal drag coefficient per axis (1/s).
pub const TOY_DRAG: f64 = 1.0;

/// Parameters of the toy dynamics after a perturbation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToyParams {
    /// Per-axis actuator gain.
    pub gain: [f64; 2],
    /// Per-axis drag.
    pub drag: [f64; 2],
    /// Constant acceleration in the plane.
    pub accel: [f64; 2],
}

impl Default for ToyParams {
    fn default() -> Self {
        Self {
            gain: [1.0; 2],
            drag: [TOY_DRAG; 2],
            accel: [0.0; 2],
        }
    }
}

impl ToyParams {
    /// The toy parameters a [`TaskParams`] describes.
    pub fn from_task(params: &TaskParams) -> PhysicsResult<Self> {
        let mut p = Self::default();
        for pert in &params.perturbations {
            match pert {
                Perturbation::Gravity { value } => p.accel = [value[0], value[1]],
                Perturbation::ActuatorGain { index, gain } => {
                    if *index >= 2 {
                        return Err(PhysicsError::UnknownName {
                            kind: "actuator",
                            name: index.to_string(),
                        });
                    }
                    p.gain[*index] = *gain;
                }
                Perturbation::JointDamping { joint, damping } => match joint.as_str() {
                    "x" => p.drag[0] = *damping,
                    "y" => p.drag[1] = *damping,
                    _ => {
                        return Err(PhysicsError::UnknownName {
                            kind: "joint",
                            name: joint.clone(),
                        });
                    }
                },
                Perturbation::LimbScale { .. } => {
                    return Err(PhysicsError::Unsupported {
                        backend: "toy",
                        what: "limb scaling (a point mass has no limbs)".into(),
                    });
                }
            }
        }
        Ok(p)
    }

    /// One semi-implicit Euler substep of `(pos, vel)` under control `u`.
    #[inline]
    pub fn substep(&self, pos: &mut [f64; 2], vel: &mut [f64; 2], u: &[f64; 2], dt: f64) {
        for i in 0..2 {
            let acc = TOY_FORCE * self.gain[i] * u[i].clamp(-1.0, 1.0) - self.drag[i] * vel[i]
                + self.accel[i];
            vel[i] += dt * acc;
            pos[i] += dt * vel[i];
        }
    }
}

/// A planar point mass: `qpos = [x, y]`, `qvel = [vx, vy]`, two actuators, one body `"mass"`.
#[derive(Debug, Clone)]
pub struct ToyPhysics {
    timestep: f64,
    time: f64,
    pos: [f64; 2],
    vel: [f64; 2],
    ctrl: [f64; 2],
    params: ToyParams,
    applied: TaskParams,
}

#[derive(Debug, Clone, Copy)]
struct ToyState {
    time: f64,
    pos: [f64; 2],
    vel: [f64; 2],
    ctrl: [f64; 2],
}

impl Default for ToyPhysics {
    fn default() -> Self {
        Self::new(0.01)
    }
}

impl ToyPhysics {
    /// A point mass at rest at the origin with physics step `timestep`.
    pub fn new(timestep: f64) -> Self {
        Self {
            timestep,
            time: 0.0,
            pos: [0.0; 2],
            vel: [0.0; 2],
            ctrl: [0.0; 2],
            params: ToyParams::default(),
            applied: TaskParams::nominal(),
        }
    }

    /// The dynamics parameters in force.
    pub fn params(&self) -> ToyParams {
        self.params
    }
}

impl Physics for ToyPhysics {
    fn backend(&self) -> &'static str {
        "toy"
    }
    fn timestep(&self) -> f64 {
        self.timestep
    }
    fn time(&self) -> f64 {
        self.time
    }
    fn n_actuators(&self) -> usize {
        2
    }
    fn set_control(&mut self, ctrl: &[f64]) -> PhysicsResult<()> {
        check_vector("control", ctrl, 2)?;
        self.ctrl = [ctrl[0], ctrl[1]];
        Ok(())
    }
    fn step(&mut self, n_substeps: usize) -> PhysicsResult<()> {
        for _ in 0..n_substeps {
            self.params
                .substep(&mut self.pos, &mut self.vel, &self.ctrl, self.timestep);
            self.time += self.timestep;
        }
        let bad = self
            .pos
            .iter()
            .chain(&self.vel)
            .any(|v| !v.is_finite() || v.abs() > 1e6);
        if bad {
            return Err(PhysicsError::Diverged {
                time: self.time,
                reason: format!("state {:?} {:?}", self.pos, self.vel),
            });
        }
        Ok(())
    }
    fn qpos(&self) -> Vec<f64> {
        self.pos.to_vec()
    }
    fn qvel(&self) -> Vec<f64> {
        self.vel.to_vec()
    }
    fn qpos0(&self) -> Vec<f64> {
        vec![0.0; 2]
    }
    fn set_state(&mut self, qpos: &[f64], qvel: &[f64]) -> PhysicsResult<()> {
        check_vector("qpos", qpos, 2)?;
        check_vector("qvel", qvel, 2)?;
        self.pos = [qpos[0], qpos[1]];
        self.vel = [qvel[0], qvel[1]];
        self.ctrl = [0.0; 2];
        Ok(())
    }
    fn reset(&mut self) -> PhysicsResult<()> {
        self.time = 0.0;
        self.pos = [0.0; 2];
        self.vel = [0.0; 2];
        self.ctrl = [0.0; 2];
        Ok(())
    }
    fn body_position(&self, name: &str) -> PhysicsResult<[f64; 3]> {
        self.body(name)?;
        Ok([self.pos[0], self.pos[1], 0.0])
    }
    fn body_orientation(&self, name: &str) -> PhysicsResult<[f64; 4]> {
        self.body(name)?;
        Ok([1.0, 0.0, 0.0, 0.0])
    }
    fn body_linear_velocity(&self, name: &str) -> PhysicsResult<[f64; 3]> {
        self.body(name)?;
        Ok([self.vel[0], self.vel[1], 0.0])
    }
    fn snapshot(&self) -> Snapshot {
        Snapshot::new(ToyState {
            time: self.time,
            pos: self.pos,
            vel: self.vel,
            ctrl: self.ctrl,
        })
    }
    fn restore(&mut self, snapshot: &Snapshot) -> PhysicsResult<()> {
        let s = snapshot
            .downcast_ref::<ToyState>()
            .ok_or(PhysicsError::ForeignSnapshot)?;
        self.time = s.time;
        self.pos = s.pos;
        self.vel = s.vel;
        self.ctrl = s.ctrl;
        Ok(())
    }
    fn apply(&mut self, params: &TaskParams) -> PhysicsResult<()> {
        self.params = ToyParams::from_task(params)?;
        self.applied = params.clone();
        self.reset()
    }
    fn model_hash(&self) -> u64 {
        let p = self.params;
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for v in p.gain.iter().chain(&p.drag).chain(&p.accel) {
            h = (h ^ v.to_bits()).wrapping_mul(0x0100_0000_01b3);
        }
        h
    }
}

impl ToyPhysics {
    fn body(&self, name: &str) -> PhysicsResult<()> {
        if name == "mass" {
            Ok(())
        } else {
            Err(PhysicsError::UnknownName {
                kind: "body",
                name: name.to_string(),
            })
        }
    }
}

/// Run in +x: observation `[vx, vy]`, reward `vx − 0.05‖a‖²`, 200-step episodes.
///
/// The reward does not care about `vy`, so a reward-greedy planner runs straight along x while a
/// reference controller may prefer another gait (for example a diagonal run): the situation MAC is
/// made for.
#[derive(Debug, Clone, Default)]
pub struct ToyRun;

impl Task for ToyRun {
    fn name(&self) -> &str {
        "toy_run"
    }
    fn observation_dim(&self) -> usize {
        2
    }
    fn action_dim(&self) -> usize {
        2
    }
    fn control_dt(&self) -> f64 {
        0.05
    }
    fn max_episode_steps(&self) -> Option<usize> {
        Some(200)
    }
    fn initialize(&self, physics: &mut dyn Physics, rng: &mut dyn RngCore) -> PhysicsResult<()> {
        let v = [rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1)];
        physics.set_state(&[0.0, 0.0], &v)
    }
    fn observe(&self, physics: &dyn Physics) -> PhysicsResult<Vec<f64>> {
        Ok(physics.qvel())
    }
    fn reward(&self, _obs: &[f64], action: &[f64], next_obs: &[f64]) -> f64 {
        next_obs[0] - 0.05 * action.iter().map(|a| a * a).sum::<f64>()
    }
}

/// Reach a goal: observation `[x, y, vx, vy]`, reward `−‖p − goal‖ − 0.01‖a‖²`; it terminates
/// when the mass leaves the square `|x|, |y| ≤ 5`, and truncates after 100 steps.
#[derive(Debug, Clone)]
pub struct ToyReach {
    /// Goal position.
    pub goal: [f64; 2],
}

impl Default for ToyReach {
    fn default() -> Self {
        Self { goal: [1.0, 0.5] }
    }
}

impl Task for ToyReach {
    fn name(&self) -> &str {
        "toy_reach"
    }
    fn observation_dim(&self) -> usize {
        4
    }
    fn action_dim(&self) -> usize {
        2
    }
    fn control_dt(&self) -> f64 {
        0.05
    }
    fn max_episode_steps(&self) -> Option<usize> {
        Some(100)
    }
    fn initialize(&self, physics: &mut dyn Physics, rng: &mut dyn RngCore) -> PhysicsResult<()> {
        let p = [rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2)];
        physics.set_state(&p, &[0.0, 0.0])
    }
    fn observe(&self, physics: &dyn Physics) -> PhysicsResult<Vec<f64>> {
        let mut o = physics.qpos();
        o.extend(physics.qvel());
        Ok(o)
    }
    fn reward(&self, _obs: &[f64], action: &[f64], next_obs: &[f64]) -> f64 {
        let d =
            ((next_obs[0] - self.goal[0]).powi(2) + (next_obs[1] - self.goal[1]).powi(2)).sqrt();
        -d - 0.01 * action.iter().map(|a| a * a).sum::<f64>()
    }
    fn terminated(&self, next_obs: &[f64]) -> bool {
        next_obs[0].abs() > 5.0 || next_obs[1].abs() > 5.0
    }
}

fn gain(index: usize, gain: f64) -> Perturbation {
    Perturbation::ActuatorGain { index, gain }
}

fn drag(joint: &str, damping: f64) -> Perturbation {
    Perturbation::JointDamping {
        joint: joint.into(),
        damping,
    }
}

/// The toy meta-task family: six training tasks (nominal, weak x, reversed y, 4× x drag,
/// reversed x, weak y), two unseen test tasks, and the nominal robot as reference.
pub fn toy_family() -> TaskFamily {
    let n = TaskParams::nominal;
    let train = vec![
        MetaTask::new("nominal", n()),
        MetaTask::new("x gain 0.5", n().with(gain(0, 0.5))),
        MetaTask::new("y reversed", n().with(gain(1, -1.0))),
        MetaTask::new("x drag 4", n().with(drag("x", 4.0))),
        MetaTask::new("x reversed", n().with(gain(0, -1.0))),
        MetaTask::new("y gain 0.5", n().with(gain(1, 0.5))),
    ];
    let test = vec![
        MetaTask::new(
            "x gain 1.5, y reversed 0.7",
            n().with(gain(0, 1.5)).with(gain(1, -0.7)),
        ),
        MetaTask::new("drag 2", n().with(drag("x", 2.0)).with(drag("y", 2.0))),
    ];
    TaskFamily {
        name: "toy".into(),
        reference: train[0].clone(),
        train,
        test,
    }
}

/// A toy environment for `task` with the given meta-task parameters.
pub fn toy_env(
    task: Arc<dyn Task>,
    params: &TaskParams,
) -> Result<ControlEnv<ToyPhysics>, EnvError> {
    ControlEnv::with_params(ToyPhysics::default(), task, params.clone())
}

/// The exact toy dynamics as a [`DynamicsModel`], for testing planners without learning.
///
/// States are the observations of [`ToyRun`] (`[vx, vy]`) or [`ToyReach`] (`[x, y, vx, vy]`),
/// chosen by `state_dim`. `adapt` ignores the window.
#[derive(Debug, Clone)]
pub struct ToyModel {
    /// Dynamics parameters.
    pub params: ToyParams,
    /// 2 (velocity only) or 4 (position and velocity).
    pub state_dim: usize,
    /// Physics substeps per control step.
    pub substeps: usize,
    /// Physics step.
    pub timestep: f64,
}

impl ToyModel {
    /// The true dynamics of `params` at the toy tasks' control rate (5 × 0.01 s).
    pub fn new(params: ToyParams, state_dim: usize) -> Self {
        Self {
            params,
            state_dim,
            substeps: 5,
            timestep: 0.01,
        }
    }
}

impl DynamicsModel for ToyModel {
    fn state_dim(&self) -> usize {
        self.state_dim
    }
    fn action_dim(&self) -> usize {
        2
    }
    fn predict(
        &self,
        _ctx: &Context,
        states: &[f32],
        actions: &[f32],
        out: &mut [f32],
    ) -> Result<(), ModelError> {
        let sd = self.state_dim;
        crate::model::check_batch(sd, 2, states, actions, out)?;
        for ((s, a), o) in states
            .chunks_exact(sd)
            .zip(actions.chunks_exact(2))
            .zip(out.chunks_exact_mut(sd))
        {
            let (mut pos, mut vel) = if sd == 4 {
                ([s[0] as f64, s[1] as f64], [s[2] as f64, s[3] as f64])
            } else {
                ([0.0; 2], [s[0] as f64, s[1] as f64])
            };
            let u = [a[0] as f64, a[1] as f64];
            for _ in 0..self.substeps {
                self.params.substep(&mut pos, &mut vel, &u, self.timestep);
            }
            if sd == 4 {
                o.copy_from_slice(&[pos[0] as f32, pos[1] as f32, vel[0] as f32, vel[1] as f32]);
            } else {
                o.copy_from_slice(&[vel[0] as f32, vel[1] as f32]);
            }
        }
        Ok(())
    }
    fn adapt(&self, _window: &Window) -> Result<Context, ModelError> {
        Ok(Context::default())
    }
}

/// Two dynamics behind one [`DynamicsModel`], told apart by the context: `reference` predicts for
/// [`Switch::reference_context`] (a context tagged `likely_task = Some(0)`, the reference task's
/// index), `current` for every other context. Planner tests use it to give MAC exact reference
/// predictions and a chosen model of the current task.
#[derive(Debug, Clone)]
pub struct Switch<R, C> {
    /// Dynamics of the reference task.
    pub reference: R,
    /// Dynamics the planner believes in for the current task.
    pub current: C,
}

impl<R, C> Switch<R, C> {
    /// The context that selects `reference`.
    pub fn reference_context() -> Context {
        Context {
            likely_task: Some(0),
            ..Context::default()
        }
    }
}

impl<R: DynamicsModel, C: DynamicsModel> DynamicsModel for Switch<R, C> {
    fn state_dim(&self) -> usize {
        self.current.state_dim()
    }
    fn action_dim(&self) -> usize {
        self.current.action_dim()
    }
    fn predict(
        &self,
        ctx: &Context,
        states: &[f32],
        actions: &[f32],
        out: &mut [f32],
    ) -> Result<(), ModelError> {
        if ctx.likely_task == Some(0) {
            self.reference.predict(ctx, states, actions, out)
        } else {
            self.current.predict(ctx, states, actions, out)
        }
    }
    fn adapt(&self, window: &Window) -> Result<Context, ModelError> {
        self.current.adapt(window)
    }
}

/// Random-action datasets, one per training task of `family`, collected on the toy physics
/// (`rollouts` × `len` steps each, seeded by `seed` and the task index).
pub fn toy_datasets(
    task: Arc<dyn Task>,
    family: &TaskFamily,
    rollouts: usize,
    len: usize,
    seed: u64,
) -> Result<Vec<crate::data::Dataset>, EnvError> {
    family
        .train
        .iter()
        .enumerate()
        .map(|(i, mt)| {
            let mut env = toy_env(task.clone(), &mt.params)?;
            let cfg = crate::data::CollectConfig {
                rollouts,
                rollout_len: len,
                seed: seed.wrapping_add(i as u64 * 7919),
                ..crate::data::CollectConfig::default()
            };
            crate::data::collect_random(&mut env, &cfg, |_, _| {})
        })
        .collect()
}

/// The small ENN the learning tests (toy and pendulum) share: 2 × 64 hidden units, a 4-dimensional embedding,
/// adaptation over a 16-transition window with `adapt_steps` Adam steps at 1e-3.
pub fn small_enn_config(adapt_steps: usize) -> crate::model::ModelConfig {
    crate::model::ModelConfig {
        hidden: vec![64, 64],
        embedding_dim: 4,
        seed: 5,
        adapt: crate::model::AdaptConfig {
            window: 16,
            steps: adapt_steps,
            lr: 1e-3,
            ..crate::model::AdaptConfig::default()
        },
        ..crate::model::ModelConfig::default()
    }
}

/// The REPTILE settings the toy learning tests share (10 inner SGD steps at 0.01, outer step
/// 0.5, seed 2), with `iterations` meta-iterations.
pub fn small_reptile_config(iterations: usize) -> crate::meta::ReptileConfig {
    crate::meta::ReptileConfig {
        iterations,
        inner_steps: 10,
        inner_lr: 0.01,
        outer_lr: 0.5,
        seed: 2,
        ..crate::meta::ReptileConfig::default()
    }
}

/// An ENN ([`small_enn_config`]) meta-trained with [`small_reptile_config`] on `data`, one dataset
/// per training task of a family over a task with `state_dim` / `action_dim`.
///
/// # Panics
/// If the model cannot be built or training fails (a test helper).
pub fn trained_small_enn(
    (state_dim, action_dim): (usize, usize),
    data: &[crate::data::Dataset],
    adapt_steps: usize,
    iterations: usize,
) -> crate::model::NeuralModel {
    let cfg = small_enn_config(adapt_steps);
    let mut model =
        crate::model::NeuralModel::new(state_dim, action_dim, data.len(), cfg).expect("toy ENN");
    crate::meta::reptile_train(
        &mut model,
        data,
        &small_reptile_config(iterations),
        0,
        |_, _| true,
    )
    .expect("toy REPTILE training");
    model
}

/// The reference behaviour of the toy family for [`ToyRun`]: a proportional controller that runs
/// diagonally, towards velocity `(1.5, 1.5)` — a "gait" the reward (which only pays for `vx`)
/// does not ask for.
pub fn toy_reference_policy() -> crate::policy::FnPolicy<impl Fn(&[f64]) -> Vec<f64> + Send + Sync>
{
    crate::policy::FnPolicy::new(2, 2, |o: &[f64]| {
        vec![
            (1.5 * (1.5 - o[0])).clamp(-1.0, 1.0),
            (1.5 * (1.5 - o[1])).clamp(-1.0, 1.0),
        ]
    })
}

/// Cosine similarity of two vectors (1 when either is zero).
pub fn cosine(a: &[f64], b: &[f64]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na: f64 = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    let nb: f64 = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    if na * nb > 1e-12 {
        dot / (na * nb)
    } else {
        1.0
    }
}

// ---------------------------------------------------------------------------------------------
// Conformance suite
// ---------------------------------------------------------------------------------------------

fn assert_close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths differ");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * (1.0 + x.abs().max(y.abs())),
            "{what}: component {i} differs: {x} vs {y}"
        );
    }
}

/// Checks the [`Physics`] contract on instances made by `make`:
/// positive timestep, `reset` returns to `qpos0` at rest, control validation (length, NaN),
/// stepping keeps the state finite and advances time, snapshot → step → restore → step is
/// reproducible, and the nominal `apply` succeeds.
pub fn check_physics<P: Physics>(mut make: impl FnMut() -> P) {
    let mut p = make();
    let name = p.backend();
    assert!(p.timestep() > 0.0, "{name}: timestep must be positive");
    p.apply(&TaskParams::nominal())
        .unwrap_or_else(|e| panic!("{name}: nominal apply failed: {e}"));
    p.reset().expect("reset");
    assert_close(&p.qpos(), &p.qpos0(), 1e-9, "qpos after reset");
    assert!(
        p.qvel().iter().all(|v| *v == 0.0),
        "{name}: qvel after reset must be zero"
    );
    assert!(p.time().abs() < 1e-12, "{name}: time after reset must be 0");
    let nu = p.n_actuators();
    assert!(
        matches!(
            p.set_control(&vec![0.0; nu + 1]),
            Err(PhysicsError::Length { .. })
        ),
        "{name}: a control of the wrong length must be a Length error"
    );
    if nu > 0 {
        let mut bad = vec![0.0; nu];
        bad[nu - 1] = f64::NAN;
        assert!(
            matches!(p.set_control(&bad), Err(PhysicsError::NonFinite { .. })),
            "{name}: a NaN control must be a NonFinite error"
        );
    }
    let (nq, nv) = (p.qpos().len(), p.qvel().len());
    let mut rng = StdRng::seed_from_u64(3);
    let ctrl: Vec<f64> = (0..nu).map(|_| rng.random_range(-1.0..1.0)).collect();
    p.set_control(&ctrl).expect("set_control");
    p.step(3).expect("step");
    assert!(p.time() > 0.0, "{name}: time must advance");
    assert_eq!(p.qpos().len(), nq, "{name}: qpos length changed");
    assert_eq!(p.qvel().len(), nv, "{name}: qvel length changed");
    assert!(p.qpos().iter().chain(&p.qvel()).all(|v| v.is_finite()));
    let snap = p.snapshot();
    let t0 = p.time();
    let ctrl2: Vec<f64> = (0..nu).map(|_| rng.random_range(-1.0..1.0)).collect();
    p.set_control(&ctrl2).expect("set_control");
    p.step(10).expect("step");
    let (q1, v1) = (p.qpos(), p.qvel());
    p.restore(&snap).expect("restore");
    assert!(
        (p.time() - t0).abs() < 1e-12,
        "{name}: restore must restore time"
    );
    p.set_control(&ctrl2).expect("set_control");
    p.step(10).expect("step");
    assert_close(&p.qpos(), &q1, 1e-9, "qpos after snapshot/restore replay");
    assert_close(&p.qvel(), &v1, 1e-9, "qvel after snapshot/restore replay");
    let mut other = make();
    let foreign = Snapshot::new(0u8);
    assert!(
        matches!(other.restore(&foreign), Err(PhysicsError::ForeignSnapshot)),
        "{name}: a foreign snapshot must be refused"
    );
}

/// Checks the [`Environment`] contract (Gymnasium's env checker):
/// seeded reset determinism, observation shape and finiteness, action validation that leaves
/// the environment usable, `step` before `reset` refused, and `terminated`/`truncated`
/// behaviour (never both, time limit honoured, no step after the end without a reset).
pub fn check_environment<E: Environment>(mut make: impl FnMut() -> E, max_steps: usize) {
    let mut env = make();
    let od = env.observation_dim();
    let ad = env.action_dim();
    assert!(
        matches!(env.step(&vec![0.0; ad]), Err(EnvError::NeedsReset(_))),
        "step before reset must be refused"
    );
    let rollout = |env: &mut E, seed: u64, n: usize| -> Vec<(Vec<f64>, f64)> {
        let mut rng = StdRng::seed_from_u64(99);
        let space = env.action_space().clone();
        let mut out = vec![(env.reset(Some(seed)).expect("reset"), 0.0)];
        for _ in 0..n {
            let a: Vec<f64> = space
                .low
                .iter()
                .zip(&space.high)
                .map(|(l, h)| rng.random_range(*l..=*h))
                .collect();
            let s = env.step(&a).expect("step");
            let done = s.done();
            out.push((s.obs, s.reward));
            if done {
                break;
            }
        }
        out
    };
    let a = rollout(&mut env, 11, 20);
    let b = rollout(&mut env, 11, 20);
    assert_eq!(a, b, "same seed and actions must give the same trajectory");
    let mut fresh = make();
    let c = rollout(&mut fresh, 11, 20);
    assert_eq!(
        a, c,
        "a fresh environment with the same seed must give the same trajectory"
    );
    for (obs, r) in &a {
        assert_eq!(
            obs.len(),
            od,
            "observation length must equal observation_dim"
        );
        assert!(
            obs.iter().all(|v| v.is_finite()),
            "observations must be finite"
        );
        assert!(r.is_finite(), "rewards must be finite");
    }

    let obs = env.reset(Some(5)).expect("reset");
    assert!(
        matches!(
            env.step(&vec![0.0; ad + 1]),
            Err(EnvError::ActionLength { .. })
        ),
        "a wrong-length action must be an ActionLength error"
    );
    let mut nan = vec![0.0; ad];
    nan[0] = f64::NAN;
    assert!(
        matches!(
            env.step(&nan),
            Err(EnvError::NonFiniteAction { index: 0, .. })
        ),
        "a NaN action must be a NonFiniteAction error"
    );
    let mut inf = vec![0.0; ad];
    inf[ad - 1] = f64::INFINITY;
    assert!(matches!(
        env.step(&inf),
        Err(EnvError::NonFiniteAction { .. })
    ));
    let s = env
        .step(&vec![0.0; ad])
        .expect("a valid step after refused ones must work");
    let obs_again = env.reset(Some(5)).expect("reset");
    assert_eq!(
        obs, obs_again,
        "refused actions must not consume randomness"
    );
    let _ = s;

    env.reset(Some(1)).expect("reset");
    let mut steps = 0;
    let mut last = None;
    while steps < max_steps {
        let s = env.step(&vec![0.0; ad]).expect("step");
        steps += 1;
        assert!(
            !(s.terminated && s.truncated),
            "terminated and truncated must not both be set"
        );
        if s.done() {
            last = Some(s);
            break;
        }
    }
    if let Some(s) = last {
        let _ = s;
        assert!(
            matches!(env.step(&vec![0.0; ad]), Err(EnvError::NeedsReset(_))),
            "stepping after the episode ended must be refused until reset"
        );
        env.reset(None).expect("reset after the end");
        env.step(&vec![0.0; ad]).expect("step after reset");
    }
}

/// Checks that `Task::reward_batch` on real transitions of `env` (stored in f32, as the
/// learning core stores them) equals the environment's reward within `tol` relative to
/// `1 + |r|`, and that `terminated_batch` agrees with `terminated`.
pub fn check_reward_batch<P: Physics>(env: &mut ControlEnv<P>, steps: usize, seed: u64, tol: f64) {
    let task = env.task().clone();
    let space = env.action_space().clone();
    let mut rng = StdRng::seed_from_u64(seed);
    let mut obs = env.reset(Some(seed)).expect("reset");
    let (mut s, mut a, mut s2, mut r, mut t) = (vec![], vec![], vec![], vec![], vec![]);
    for _ in 0..steps {
        let act: Vec<f64> = space
            .low
            .iter()
            .zip(&space.high)
            .map(|(l, h)| rng.random_range(*l..=*h))
            .collect();
        let step = env.step(&act).expect("step");
        s.extend(obs.iter().map(|&v| v as f32));
        a.extend(act.iter().map(|&v| v as f32));
        s2.extend(step.obs.iter().map(|&v| v as f32));
        r.push(step.reward);
        t.push(step.terminated);
        if step.done() {
            obs = env.reset(None).expect("reset");
        } else {
            obs = step.obs;
        }
    }
    let mut rb = vec![0.0f32; r.len()];
    task.reward_batch(&s, &a, &s2, &mut rb);
    for (i, (x, y)) in r.iter().zip(&rb).enumerate() {
        let y = f64::from(*y);
        assert!(
            (x - y).abs() <= tol * (1.0 + x.abs()),
            "reward_batch row {i}: {y} vs environment {x}"
        );
    }
    let mut tb = vec![false; t.len()];
    task.terminated_batch(&s2, &mut tb);
    assert_eq!(t, tb, "terminated_batch must agree with the environment");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toy_physics_conforms() {
        check_physics(ToyPhysics::default);
    }

    #[test]
    fn toy_environments_conform() {
        let fam = toy_family();
        for mt in fam.train.iter().chain(&fam.test) {
            check_environment(|| toy_env(Arc::new(ToyRun), &mt.params).expect("env"), 500);
            check_environment(
                || toy_env(Arc::new(ToyReach::default()), &mt.params).expect("env"),
                500,
            );
        }
    }

    #[test]
    fn reward_batch_matches_environment() {
        let mut env = toy_env(Arc::new(ToyReach::default()), &TaskParams::nominal()).unwrap();
        check_reward_batch(&mut env, 300, 4, 1e-5);
        let mut env = toy_env(Arc::new(ToyRun), &toy_family().test[0].params).unwrap();
        check_reward_batch(&mut env, 300, 4, 1e-5);
    }

    #[test]
    fn toy_model_matches_toy_physics() {
        let fam = toy_family();
        let params = &fam.test[0].params;
        let mut env = toy_env(Arc::new(ToyReach::default()), params).unwrap();
        let model = ToyModel::new(ToyParams::from_task(params).unwrap(), 4);
        let mut obs = env.reset(Some(2)).unwrap();
        for k in 0..20 {
            let a = [((k as f64) * 0.3).sin(), 0.5];
            let step = env.step(&a).unwrap();
            let s: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
            let mut out = [0.0f32; 4];
            model
                .predict(
                    &Context::default(),
                    &s,
                    &[a[0] as f32, a[1] as f32],
                    &mut out,
                )
                .unwrap();
            for (p, o) in out.iter().zip(&step.obs) {
                assert!((f64::from(*p) - o).abs() < 1e-5);
            }
            obs = step.obs;
        }
    }

    #[test]
    fn toy_rejects_limb_scaling_and_unknown_joints() {
        let mut p = ToyPhysics::default();
        let scale = TaskParams::nominal().with(Perturbation::LimbScale {
            body: "mass".into(),
            size: 0.5,
            length: 1.0,
        });
        assert!(matches!(
            p.apply(&scale),
            Err(PhysicsError::Unsupported { .. })
        ));
        let bad = TaskParams::nominal().with(drag("z", 1.0));
        assert!(matches!(
            p.apply(&bad),
            Err(PhysicsError::UnknownName { .. })
        ));
    }
}
